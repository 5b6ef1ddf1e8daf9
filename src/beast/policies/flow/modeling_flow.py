"""Flow and BEAST-Flow: one transformer that generates action chunks or BEAST control points by flow matching.

Sequence (K observation tokens, then L generated tokens of D values each)::

    [lang, proprio, obj | cam_1..cam_C] [g_1, ..., g_L]
     prefix: attends to itself           attend to the prefix and to each other

The prefix runs once per chunk and its keys and values are cached; each of the K Euler steps
runs only the L generated tokens. Flow generates the T actions (mean/std units, L = T);
BEAST-Flow the control points 1..N-1 of every DoF (the tokenizer's normalised units, L = N - 1;
the first point is the last executed action), decoded to the chunk by the fitted
:class:`~beast.BeastTokenizer`. A generated token is ``MLP([W x_i, time_embedding(t)])`` plus
its learned position, as pi0's action expert mixes action and flow time.

Batches are the dicts of :class:`beast.data.ChunkDataset` (see :mod:`beast.policies.act.modeling_act`).
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from beast.models.flow_matching import (
    euler_sample,
    flow_path,
    guided_euler_sample,
    prefix_weights,
    sample_flow_times,
    time_embedding,
)  # fmt: skip
from beast.models.transformer import KVCache, Transformer, TransformerConfig, init_weights
from beast.policies.base import ChunkPolicy, continuous_tokenizer, decoded_action_l1
from beast.policies.flow.configuration_flow import BeastFlowConfig, FlowConfig
from beast.policies.observation import ObservationTokens
from beast.tokenizer import BeastTokenizer

__all__ = ["FlowPolicy"]


class FlowPolicy(ChunkPolicy, ObservationTokens):
    """Flow (``FlowConfig``) or BEAST-Flow (``BeastFlowConfig``, needs its fitted ``tokenizer``).

    ``forward(batch) -> (loss, info)``: the flow-matching loss, the mean squared error between
    the predicted and the target velocity ``x1 - x0`` on a point of the path at a sampled time
    (masked where the chunk is padded (Flow) or the control point is fixed (BEAST-Flow));
    :meth:`predict_action_chunk` integrates the learned field from Gaussian noise.
    """

    guided_sampling = True  # predict_action_chunk(..., guide=): real-time chunking's inpainting

    def __init__(self, config: FlowConfig, tokenizer: BeastTokenizer | None = None) -> None:
        super().__init__(config)
        cfg = config
        self.is_beast = isinstance(config, BeastFlowConfig)
        self.check_tokenizer(tokenizer, continuous_tokenizer(cfg) if self.is_beast else None)
        self.tokenizer = tokenizer
        d, D = cfg.d_model, cfg.action_dim
        n_obs = self.init_observation_tokens(cfg, d)
        self.action_in = nn.Linear(D, d)
        self.action_time_mlp = nn.Sequential(nn.Linear(2 * d, d), nn.SiLU(), nn.Linear(d, d))
        self.head = nn.Linear(d, D)
        self.apply(init_weights)
        self.init_language_weights()
        tcfg = TransformerConfig(d, cfg.n_layer, cfg.n_head, cfg.mlp_ratio, cfg.dropout,
                                 max_len=n_obs + cfg.num_generated_tokens)  # fmt: skip
        self.transformer = Transformer(tcfg)  # initialises itself
        self.init_backbones()

    # ------------------------------------------------------------------ network
    def encode_observation(self, batch: dict[str, torch.Tensor]) -> KVCache:
        """The observation prefix run through the transformer: its keys and values, to continue from."""
        cache = KVCache()
        self.transformer(self._observation_tokens(batch), causal=False, cache=cache)
        return cache

    def velocity(self, prefix: KVCache, x: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """Predicted velocity (B, L, D) at the points ``x`` (B, L, D) of the path at times ``t`` (B,)."""
        L = x.shape[1]
        if L != self.config.num_generated_tokens:
            raise ValueError(f"`x` expected {self.config.num_generated_tokens} tokens, got {L}")
        times = time_embedding(t, self.config.d_model).to(x.dtype)[:, None].expand(-1, L, -1)
        tokens = self.action_time_mlp(torch.cat([self.action_in(x), times], dim=-1))
        return self.head(self.transformer(tokens, causal=False, cache=prefix.fork()))

    # ------------------------------------------------------------------ training
    def flow_targets(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """What the flow generates, ``x1`` (B, L, D), and the weight of each value in the loss (B, L, D)."""
        cfg = self.config
        if not self.is_beast:
            x1 = self.action_norm(batch["action"])
            weight = (~batch["action_is_pad"]).unsqueeze(-1).to(x1.dtype).expand_as(x1)
            return x1, weight
        with torch.no_grad():
            ctrl = self.tokenizer.encode_continuous(batch["action"], init_action=batch["prev_action"])
        ctrl = ctrl.to(batch["action"].dtype)  # (B, N, D)
        if not cfg.gripper_dims:
            return ctrl[:, 1:], torch.ones_like(ctrl[:, 1:])
        weight = torch.ones_like(ctrl)
        weight[:, 0, [d for d in range(cfg.action_dim) if d not in {g % cfg.action_dim for g in cfg.gripper_dims}]] = (
            0.0  # fixed: no loss
        )
        return ctrl, weight

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """Training loss (flow-matching MSE, plus the weighted decoded-action L1 when set) and its parts.

        In eval mode ``info`` also has ``l1``: the mean/std-unit L1 between chunks sampled from
        noise (``predict_action_chunk``, torch's generator) and the demonstrated ones, padded
        steps masked: what ``beast train``'s validation (``train.val_episodes``) reports.
        """
        cfg = self.config
        x1, weight = self.flow_targets(batch)
        x0 = torch.randn_like(x1)
        t = sample_flow_times(len(x1), cfg.flow_time_sampling, device=x1.device)
        xt, target = flow_path(x0, x1, t)
        v = self.velocity(self.encode_observation(batch), xt, t)
        mse = (F.mse_loss(v, target, reduction="none") * weight).sum() / weight.sum().clamp_min(1)
        loss, info = mse, {"mse": mse}
        if self.is_beast and cfg.action_loss_weight > 0:
            estimate = xt + (1 - t.to(xt.dtype)).view(-1, 1, 1) * v  # the one-step estimate of x1
            valid = (~batch["action_is_pad"]).unsqueeze(-1).to(v.dtype)
            info["l1_actions"] = decoded_action_l1(self.tokenizer, self._control_points(estimate), batch, valid)
            loss = loss + cfg.action_loss_weight * info["l1_actions"]
        if not self.training:  # held-out error of what the policy would execute: chunks sampled from noise
            with torch.no_grad():
                chunk = self.predict_action_chunk(batch, init_action=batch["prev_action"])
                valid = (~batch["action_is_pad"]).unsqueeze(-1).to(chunk.dtype)
                err = (self.action_norm(chunk) - self.action_norm(batch["action"])).abs()
                info["l1"] = (err * valid).sum() / (valid.sum() * chunk.shape[-1]).clamp_min(1)
        return loss, {k: float(val.detach()) for k, val in info.items()}

    def _control_points(self, generated: torch.Tensor) -> torch.Tensor:
        """(B, N, D) control points from the generated tokens; the fixed first point is a placeholder."""
        if self.config.gripper_dims:
            return generated
        return torch.cat([generated.new_zeros(generated.shape[0], 1, generated.shape[2]), generated], dim=1)

    # ------------------------------------------------------------------ inference
    @torch.no_grad()
    def predict_action_chunk(
        self,
        batch: dict[str, torch.Tensor],
        init_action: torch.Tensor | None = None,
        init_velocity: torch.Tensor | None = None,
        *,
        return_valid: bool = False,
        noise: torch.Tensor | None = None,
        num_steps: int | None = None,
        guide: tuple[torch.Tensor, int] | None = None,
    ) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        """Raw action chunks (B, T, D) float32, integrated from noise in ``num_steps`` Euler steps.

        ``init_action`` (B, D): the last executed actions, the first control point of BEAST-Flow
        (default: the episode's start action, :meth:`start_action`);
        ``init_velocity`` (B, D), raw units per second, also fixes the second (C1). Flow
        ignores both. ``noise`` (B, L, D): the starting point (default: standard normal draws
        from torch's generator); ``num_steps``: default ``config.num_flow_steps``.
        ``return_valid``: also the validity mask (B,), always true here. ``guide`` = ``(leftover, d)``:
        real-time chunking, the previous chunk's actions from this step on (B, H, D) raw, of which
        the first ``d`` are committed; sampling is guided to agree with them (weights 1 on the ``d``,
        then decaying over the rest of ``leftover``: :func:`~beast.models.flow_matching.prefix_weights`).
        """
        cfg = self.config
        qpos = batch["qpos"]
        B, L = qpos.shape[0], cfg.num_generated_tokens
        shape = (B, L, cfg.action_dim)
        if noise is None:
            noise = torch.randn(shape, device=qpos.device)
        elif tuple(noise.shape) != shape:
            raise ValueError(f"`noise` expected shape {shape}, got {tuple(noise.shape)}")
        prefix = self.encode_observation(batch)
        steps = cfg.num_flow_steps if num_steps is None else num_steps
        if self.is_beast and init_action is None:  # nothing executed yet
            init_action = self.start_action(batch)
        field = lambda x, t: self.velocity(prefix, x, t)  # noqa: E731
        if guide is None:
            x = euler_sample(field, noise.float(), steps)
        else:
            x = self._guided(field, noise.float(), steps, guide, init_action)
        if not self.is_beast:
            chunk = self.action_norm.inverse(x)
        else:
            chunk = self.tokenizer.decode_continuous(
                self._control_points(x),
                init_action=init_action,
                init_velocity=init_velocity,
                duration=cfg.chunk_size / cfg.control_hz if init_velocity is not None else None,
            )
        valid = torch.ones(len(chunk), dtype=torch.bool, device=chunk.device)
        return (chunk, valid) if return_valid else chunk

    def _guided(
        self, field: Any, noise: torch.Tensor, steps: int, guide: tuple[torch.Tensor, int], init_action: Any
    ) -> torch.Tensor:
        """Real-time chunking's guided sampling towards the previous chunk's ``leftover`` (its first ``d`` committed).

        Flow generates standardised actions: the residual is ``weights * (target - x1)``. BEAST-Flow
        generates control points: the weighted action residual is carried to them by the weighted
        least-squares fit of the spline (the first control point stays the last executed action,
        the grippers are left alone), so both are guided in the space they generate. The residual is
        clipped to +-2 normalised units per value: an untrained or far-off model is nudged, never
        thrown (an unclipped push through an untrained network sent the simulator's actions to NaN).
        """
        cfg = self.config
        leftover, hard = guide
        T, H = cfg.chunk_size, min(int(leftover.shape[1]), cfg.chunk_size)
        weights = prefix_weights(T, hard, H, device=noise.device)  # (T,)
        if not self.is_beast:
            target = torch.zeros(noise.shape[0], T, cfg.action_dim, device=noise.device)
            target[:, :H] = self.action_norm(leftover[:, :H].to(noise.device).float())
            residual = lambda x1: (weights[:, None] * (target - x1)).clamp(-2, 2)  # noqa: E731
            return guided_euler_sample(field, noise, steps, residual=residual)
        tok = self.tokenizer
        target = torch.zeros(noise.shape[0], T, cfg.action_dim, device=noise.device)
        target[:, :H] = leftover[:, :H].to(noise.device).float()  # raw units
        basis = torch.as_tensor(tok._basis_np(tok.times), dtype=torch.float32, device=noise.device)  # (T, N)
        free = basis[:, 1:]  # the first control point is the last executed action
        normal = free.T @ (weights[:, None] * free)
        fit = torch.linalg.solve(normal + 1e-3 * normal.diagonal().mean() * torch.eye(len(normal)), free.T * weights)
        low, high = (torch.as_tensor(v, dtype=torch.float32, device=noise.device) for v in
                     (tok.normalizer.low, tok.normalizer.high))  # fmt: skip
        half, centre, init = (high - low) / 2, (high + low) / 2, init_action.float().to(noise.device)
        joints = torch.ones(cfg.action_dim, device=noise.device)
        joints[list(cfg.gripper_dims)] = 0

        def residual(x1: torch.Tensor) -> torch.Tensor:
            ctrl = self._control_points(x1) * half + centre  # (B, N, D) raw
            ctrl = torch.cat([init[:, None], ctrl[:, 1:]], dim=1)
            change = fit @ (target - basis @ ctrl) / half * joints  # (B, N - 1, D): normalised control points
            if cfg.gripper_dims:  # BEAST-Flow generates all N points then; the first one is fixed
                change = torch.cat([torch.zeros_like(change[:, :1]), change], dim=1)
            return change.clamp(-2, 2)  # bounded pushes in normalised units: a model far off is not thrown further

        return guided_euler_sample(field, noise, steps, residual=residual)
