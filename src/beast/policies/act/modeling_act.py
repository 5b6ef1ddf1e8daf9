"""ACT and BEAST-ACT networks: a CVAE over action chunks with a transformer encoder-decoder.

One module serves both policies; they differ only in the decoder queries and what the head
predicts. ACT: ``chunk_size`` queries, one normalised action each (mean/std units), L1 loss on
the non-padded steps. BEAST-ACT: ``num_basis`` queries, one control point of every DoF each
(the continuous BEAST tokens), decoded to the chunk by the fitted :class:`~beast.BeastTokenizer`
with the first control point fixed to the last executed action.

Batches are dicts of tensors in raw units: ``qpos`` (B, S); ``env_state`` (B, E) with
``obs="state"``; ``images`` (B, C, 3, H, W) uint8 or float in [0, 1] with ``obs="pixels"``;
for training also ``action`` (B, T, D), ``action_is_pad`` (B, T) bool and ``prev_action``
(B, D), the action executed just before the chunk (the joint positions at an episode start).

With two or more ``tasks`` the encoder also reads the sample's task: a learned embedding chosen by
its instruction (``task``, a list of B strings, in the batch).

With ``max_delay > 0`` (training for inference delay) the encoder also reads up to ``max_delay``
committed actions, one token each (normalised action, a learned position), the unused ones masked.
"""

from __future__ import annotations

import math
from contextlib import nullcontext

import torch
import torch.nn.functional as F
from torch import nn

from beast.models.resnet import ResNet18, load_resnet_weights
from beast.models.transformer import DecoderLayer, EncoderLayer
from beast.policies.act.configuration_act import ACTConfig, BeastACTConfig
from beast.policies.base import (
    ChunkPolicy,
    continuous_tokenizer,
    decoded_action_l1,
    gripper_points_l1,
    images_to_float,
)
from beast.tokenizer import BeastTokenizer

__all__ = ["ACTPolicy"]


def sinusoid_table(length: int, dim: int) -> torch.Tensor:
    """(length, dim) sine/cosine position codes of the transformer paper."""
    pos = torch.arange(length, dtype=torch.float32)[:, None]
    freq = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32) * (-math.log(10000.0) / dim))
    table = torch.zeros(length, dim)
    table[:, 0::2] = torch.sin(pos * freq)
    table[:, 1::2] = torch.cos(pos * freq[: dim // 2])
    return table


def sinusoid_2d(h: int, w: int, dim: int) -> torch.Tensor:
    """(h * w, dim) codes of a feature map: half the channels for rows, half for columns (DETR)."""
    rows = sinusoid_table(h, dim // 2)[:, None, :].expand(h, w, dim // 2)
    cols = sinusoid_table(w, dim - dim // 2)[None, :, :].expand(h, w, dim - dim // 2)
    return torch.cat([rows, cols], dim=-1).reshape(h * w, dim)


def _encoder(cfg: ACTConfig, layers: int) -> nn.TransformerEncoder:
    layer = EncoderLayer(
        cfg.hidden_dim, cfg.n_heads, cfg.dim_feedforward, cfg.dropout, batch_first=True, norm_first=cfg.pre_norm
    )
    return nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)


class ACTPolicy(ChunkPolicy):
    """ACT (``ACTConfig``) or BEAST-ACT (``BeastACTConfig``).

    ``forward(batch) -> (loss, info)`` for training; :meth:`predict_action_chunk` for
    inference (raw joint positions, latent zero). A BEAST-ACT policy needs its fitted
    ``tokenizer``; its ``seq_len`` must be ``chunk_size``.
    """

    def __init__(self, config: ACTConfig, tokenizer: BeastTokenizer | None = None) -> None:
        super().__init__(config)
        cfg = config
        self.is_beast = isinstance(config, BeastACTConfig)
        self.check_tokenizer(tokenizer, continuous_tokenizer(cfg) if self.is_beast else None)
        self.tokenizer = tokenizer
        H, D = cfg.hidden_dim, cfg.action_dim  # action_norm: ACT's target units; BEAST-ACT uses the tokenizer's
        # Observation tokens: [latent, qpos, (task), env_state | image cells...]
        self.latent_proj = nn.Linear(cfg.latent_dim, H)
        self.qpos_proj = nn.Linear(cfg.state_dim, H)
        n_tokens = 2
        if len(cfg.tasks) > 1:  # a task id for multi-task data (ACT reads no language)
            self.task_embed = nn.Embedding(len(cfg.tasks), H)
            n_tokens += 1
        if cfg.obs == "state":
            if cfg.env_projection == "linear":
                self.env_proj = nn.Linear(cfg.env_state_dim, H)
            else:
                self.env_proj = nn.Sequential(nn.Linear(cfg.env_state_dim, H), nn.ReLU(), nn.Linear(H, H))
            n_tokens += 1
        else:
            self.backbone = ResNet18(norm=cfg.backbone_norm)
            if cfg.backbone_weights:
                load_resnet_weights(self.backbone, cfg.backbone_weights)
            self.feature_proj = nn.Conv2d(self.backbone.out_channels, H, 1)
            self.camera_embed = nn.Embedding(len(cfg.cameras), H)
            h, w = (math.ceil(s / 32) for s in cfg.image_size)
            self.register_buffer("image_pos", sinusoid_2d(h, w, H), persistent=False)
        self.token_pos = nn.Embedding(n_tokens, H)
        if cfg.max_delay:  # committed actions, one token each
            self.committed_proj = nn.Linear(D, H)
            self.committed_pos = nn.Embedding(cfg.max_delay, H)
        self.encoder = _encoder(cfg, cfg.n_encoder_layers)
        dec_layer = DecoderLayer(
            H, cfg.n_heads, cfg.dim_feedforward, cfg.dropout, batch_first=True, norm_first=cfg.pre_norm
        )
        self.decoder = nn.TransformerDecoder(dec_layer, cfg.n_decoder_layers, norm=nn.LayerNorm(H))
        self.queries = nn.Embedding(cfg.output_len, H)
        self.head = nn.Linear(H, D)
        if cfg.use_vae:  # CVAE encoder over [CLS, qpos, target sequence]
            self.vae_cls = nn.Embedding(1, H)
            self.vae_qpos = nn.Linear(cfg.state_dim, H)
            self.vae_target = nn.Linear(D, H)
            self.register_buffer("vae_pos", sinusoid_table(cfg.output_len + 2, H), persistent=False)
            self.vae_encoder = _encoder(cfg, cfg.n_vae_encoder_layers)
            self.vae_out = nn.Linear(H, 2 * cfg.latent_dim)

    # ------------------------------------------------------------------ network
    def _observation_tokens(self, batch: dict[str, torch.Tensor], z: torch.Tensor) -> torch.Tensor:
        cfg = self.config
        qpos = self.qpos_norm(batch["qpos"])
        tokens = [self.latent_proj(z), self.qpos_proj(qpos)]
        if len(cfg.tasks) > 1:
            tokens.append(self.task_embed(self._task_index(batch, len(qpos)).to(qpos.device)))
        if cfg.obs == "state":
            tokens.append(self.env_proj(self.env_norm(batch["env_state"])))
        x = torch.stack(tokens, dim=1) + self.token_pos.weight  # (B, 2 to 4, H)
        if cfg.obs == "pixels":
            images = images_to_float(batch["images"])
            B, C = images.shape[:2]
            feats = self.feature_proj(self.backbone(images.flatten(0, 1)))  # (B*C, H, h, w)
            feats = feats.flatten(2).transpose(1, 2)  # (B*C, h*w, H)
            feats = feats + self.image_pos[: feats.shape[1]]
            feats = feats.view(B, C, -1, feats.shape[-1]) + self.camera_embed.weight[:, None, :]
            x = torch.cat([x, feats.flatten(1, 2)], dim=1)  # (B, 2 + C*h*w, H)
        return x

    def _task_index(self, batch: dict[str, torch.Tensor], size: int) -> torch.Tensor:
        """(B,) row of each sample's instruction in ``config.tasks``."""
        tasks = self.config.tasks
        if "task" not in batch:
            raise ValueError(f"`batch['task']` expected (this policy was trained on {len(tasks)} tasks), got none")
        return self.instruction_rows(batch, size, tasks)

    def _decode(
        self,
        batch: dict[str, torch.Tensor],
        z: torch.Tensor,
        committed: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> torch.Tensor:
        """(B, Q, D) head outputs; ``committed``: (actions (B, max_delay, D) raw, steps (B,)) with ``max_delay``."""
        x = self._observation_tokens(batch, z)
        mask = None
        if self.config.max_delay:
            M, B = self.config.max_delay, len(x)
            if committed is None:  # nothing committed (no delay)
                committed = (x.new_zeros(B, 0, self.config.action_dim), torch.zeros(B, dtype=torch.long))
            actions, steps = committed
            actions = F.pad(actions, (0, 0, 0, M - actions.shape[1]))
            tokens = self.committed_proj(self.action_norm(actions)) + self.committed_pos.weight  # (B, M, H)
            unused = torch.arange(M, device=x.device) >= steps.to(x.device)[:, None]  # (B, M)
            x = torch.cat([x, tokens], dim=1)
            mask = torch.cat([unused.new_zeros(B, x.shape[1] - M), unused], dim=1)
        memory = self.encoder(x, src_key_padding_mask=mask)
        queries = self.queries.weight.unsqueeze(0).expand(z.shape[0], -1, -1)  # (B, Q, H)
        return self.head(self.decoder(queries, memory, memory_key_padding_mask=mask))  # (B, Q, D)

    def _posterior(
        self, qpos: torch.Tensor, target: torch.Tensor, pad: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        B = qpos.shape[0]
        x = torch.cat(
            [
                self.vae_cls.weight.expand(B, 1, -1),
                self.vae_qpos(self.qpos_norm(qpos)).unsqueeze(1),
                self.vae_target(target),
            ],
            dim=1,
        )  # (B, 2 + Q, H)
        x = x + self.vae_pos[: x.shape[1]]
        mask = None
        if pad is not None:
            mask = torch.cat([torch.zeros(B, 2, dtype=torch.bool, device=pad.device), pad], dim=1)
        h = self.vae_encoder(x, src_key_padding_mask=mask)[:, 0]
        mu, logvar = self.vae_out(h).chunk(2, dim=-1)  # (B, latent) each
        return mu, logvar

    # ------------------------------------------------------------------ training
    def _targets(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor | None]:
        """What the head predicts, (B, Q, D), and the padding mask of the CVAE encoder."""
        if not self.is_beast:
            return self.action_norm(batch["action"]), batch["action_is_pad"]
        with torch.no_grad():
            ctrl = self.tokenizer.encode_continuous(batch["action"], init_action=batch["prev_action"])
        return ctrl.to(batch["action"].dtype), None

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """Training loss (reconstruction L1 + kl_weight * KL) and its parts as floats."""
        cfg = self.config
        target, vae_pad = self._targets(batch)
        B = target.shape[0]
        if cfg.use_vae:
            mu, logvar = self._posterior(batch["qpos"], target, vae_pad)
            z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar)
            kl = (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp())).sum(-1).mean()
        else:
            z = target.new_zeros(B, cfg.latent_dim)
            kl = target.new_zeros(())
        committed = None
        if cfg.max_delay:  # a delay per sample; padding steps (past the episode's end) are never committed
            steps = torch.randint(0, cfg.max_delay + 1, (B,), device=target.device)
            real = (~batch["action_is_pad"][:, : cfg.max_delay]).long().cumprod(1).sum(1)
            committed = (batch["action"][:, : cfg.max_delay], torch.minimum(steps, real))
        pred = self._decode(batch, z, committed)  # (B, Q, D)
        valid = (~batch["action_is_pad"]).unsqueeze(-1).to(pred.dtype)  # (B, T, 1)
        info: dict[str, torch.Tensor] = {}
        if not self.is_beast:
            recon = (F.l1_loss(pred, target, reduction="none") * valid).sum() / (valid.sum() * pred.shape[-1])
        else:
            recon = pred.new_zeros(())
            # Per-DoF divisor of the errors: the tokenizer's half range, or ACT's action std.
            scale = self.action_norm.std.to(pred.dtype) if cfg.beast_loss_units == "std" else None
            grippers = sorted({d % cfg.action_dim for d in cfg.gripper_dims})
            if cfg.beast_loss in ("control_points", "both"):
                # The first point of every non-gripper DoF is fixed by init_action: no loss there.
                weight = torch.ones_like(pred)
                joints = [d for d in range(cfg.action_dim) if d not in grippers]
                weight[:, 0, joints] = 0.0
                err = F.l1_loss(pred, target, reduction="none")
                if scale is not None:  # joint points are in half-range units; decoding is linear in them
                    factor = self.tokenizer.normalizer.scale_like(pred) / scale
                    err = err * factor.index_fill(0, torch.tensor(grippers, dtype=torch.long,
                                                                  device=factor.device), 1.0)  # fmt: skip
                info["l1_control_points"] = (err * weight).sum() / weight.sum()
                recon = recon + info["l1_control_points"]
            if cfg.tail_weight != 1.0:  # a weight rising linearly along the chunk
                valid = valid * torch.linspace(1.0, cfg.tail_weight, valid.shape[1], dtype=valid.dtype,
                                               device=valid.device)[:, None]  # fmt: skip
            uses_actions = cfg.beast_loss in ("actions", "both")
            with nullcontext() if uses_actions else torch.no_grad():  # always reported, for comparisons
                info["l1_actions"] = decoded_action_l1(self.tokenizer, pred, batch, valid, scale)
            if uses_actions:
                recon = recon + info["l1_actions"]
            gripper_loss = gripper_points_l1(pred, target, grippers, cfg.action_dim)
            if gripper_loss is not None and cfg.beast_loss == "actions":  # no gradient through decoding
                info["l1_gripper_points"] = gripper_loss
                recon = recon + gripper_loss
        loss = recon + cfg.kl_weight * kl
        info.update(l1=recon, kl=kl)
        return loss, {k: float(v.detach()) for k, v in info.items()}

    # ------------------------------------------------------------------ inference
    @torch.no_grad()
    def predict_action_chunk(
        self,
        batch: dict[str, torch.Tensor],
        init_action: torch.Tensor | None = None,
        init_velocity: torch.Tensor | None = None,
        *,
        committed: torch.Tensor | None = None,
        return_valid: bool = False,
    ) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        """Raw joint-position chunks (B, T, D) for a batch of observations, latent zero.

        ``init_action`` (B, D): the last executed actions (BEAST-ACT fixes the first control
        point to them; default: the episode's start action, :meth:`start_action`).
        ``init_velocity`` (B, D), raw units per second: BEAST-ACT also fixes the second control
        point so the velocity is continuous (C1).
        ACT ignores both. ``committed`` (B, d, D) raw, ``d <= max_delay``: the actions that will
        run before this chunk takes over (its first ``d`` steps), read by a network trained for
        delay (``max_delay > 0``; default none committed). ``return_valid``: also the validity
        mask (B,), always true here.
        """
        cfg = self.config
        qpos = batch["qpos"]
        B = qpos.shape[0]
        z = qpos.new_zeros(B, cfg.latent_dim)
        prefix = None
        if committed is not None:
            if committed.ndim != 3 or committed.shape[0] != B or committed.shape[2] != cfg.action_dim:
                raise ValueError(f"`committed` expected shape ({B}, d, {cfg.action_dim}), got {tuple(committed.shape)}")
            if committed.shape[1] > cfg.max_delay:
                raise ValueError(f"`committed` expected at most max_delay = {cfg.max_delay} actions (the delay the "
                                 f"network was trained for), got {committed.shape[1]}")  # fmt: skip
            steps = torch.full((B,), committed.shape[1], dtype=torch.long, device=qpos.device)
            prefix = (committed.to(qpos.device, qpos.dtype), steps)
        pred = self._decode(batch, z, prefix)
        if not self.is_beast:
            chunk = self.action_norm.inverse(pred)
        else:
            if init_action is None:  # nothing executed yet
                init_action = self.start_action(batch)
            chunk = self.tokenizer.decode_continuous(
                pred,
                init_action=init_action,
                init_velocity=init_velocity,
                duration=cfg.chunk_size / cfg.control_hz if init_velocity is not None else None,
            )
        valid = torch.ones(len(chunk), dtype=torch.bool, device=chunk.device)
        return (chunk, valid) if return_valid else chunk
