"""``BeastACTPolicy``: LeRobot's policy interface around this repository's BEAST-ACT module.

LeRobot's processors standardise ``observation.state`` and ``action`` with the dataset's mean and
std before they reach the policy (and unstandardise the actions it returns), so the module's own
standardisers stay at identity and the BEAST tokenizer is fitted on standardised actions: every
action of the dataset, read once from its parquet files when the policy is first built, then
kept in ``config.tokenizer_json``. A batch's ``action`` holds ``chunk_size + 1`` steps (delta
indices -1 .. T-1): the one before the chunk is the last executed action, which fixes the first
control point, as in ``beast train``.
"""

from __future__ import annotations

import json
from collections import deque
from typing import Any

import numpy as np
import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor

from beast import BeastTokenizer
from beast.data.lerobot import read_lerobot_v3
from beast.policies.act import BeastACTConfig as BeastACTModelConfig
from beast.policies.registry import build_policy
from lerobot_policy_beast.configuration_beast_act import BeastACTConfig

__all__ = ["BeastACTPolicy", "fit_tokenizer"]

STATE, ENV_STATE, ACTION = "observation.state", "observation.environment_state", "action"


def _standardize(x: np.ndarray, stats: dict[str, Any]) -> np.ndarray:
    mean = np.asarray(stats["mean"], dtype=np.float64).reshape(-1)
    std = np.asarray(stats["std"], dtype=np.float64).reshape(-1)
    return (x - mean) / np.maximum(std, 1e-8)  # LeRobot's MEAN_STD normaliser adds a tiny eps likewise


def fit_tokenizer(config: BeastACTConfig, dataset_root: Any, action_stats: dict[str, Any]) -> BeastTokenizer:
    """The BEAST tokenizer of ``config`` fitted on every action of the dataset, standardised as LeRobot does."""
    episodes = read_lerobot_v3(dataset_root, videos=False)
    actions = np.concatenate([_standardize(ep["action"], action_stats) for ep in episodes])
    D = actions.shape[1]
    return BeastTokenizer(
        D, config.chunk_size, num_basis=config.num_basis, degree=config.degree, gripper_dims=config.gripper_dims
    ).fit(actions)


class BeastACTPolicy(PreTrainedPolicy):
    """BEAST-ACT under LeRobot: ``forward`` (training loss), ``predict_action_chunk``, ``select_action``."""

    config_class = BeastACTConfig
    name = "beast_act"

    def __init__(
        self,
        config: BeastACTConfig,
        dataset_stats: dict[str, dict[str, Any]] | None = None,
        dataset_meta: Any = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(config)
        config.validate_features()
        self.config = config
        if config.tokenizer_json is None:
            if dataset_meta is None or dataset_stats is None or ACTION not in dataset_stats:
                raise ValueError(
                    "beast_act fits its tokenizer on the training dataset: build it from a dataset "
                    "(lerobot-train) or load a trained one (--policy.path)"
                )
            tokenizer = fit_tokenizer(config, dataset_meta.root, dataset_stats[ACTION])
            config.tokenizer_json = json.dumps(tokenizer.to_dict())
        tokenizer = BeastTokenizer.from_dict(json.loads(config.tokenizer_json))
        self.image_keys = sorted(config.image_features)
        state_dim = config.robot_state_feature.shape[0]
        action_dim = config.action_feature.shape[0]
        fields = {k: getattr(config, k) for k in _SHARED_FIELDS}
        if self.image_keys:
            shape = config.image_features[self.image_keys[0]].shape  # (3, H, W)
            fields.update(obs="pixels", cameras=tuple(k.removeprefix("observation.images.") for k in self.image_keys),
                          image_size=(int(shape[1]), int(shape[2])))  # fmt: skip
        else:
            fields.update(obs="state", env_state_dim=int(config.env_state_feature.shape[0]))
        model_config = BeastACTModelConfig(state_dim=state_dim, action_dim=action_dim, **fields)
        self.model = build_policy(model_config, tokenizer)  # its standardisers stay at identity (see above)
        # state -> action units, for the first chunk of an episode (nothing executed yet)
        self.register_buffer("state_to_action", torch.zeros(2, state_dim))  # (scale, offset)
        if dataset_stats is not None and STATE in dataset_stats and state_dim == action_dim:
            s, a = dataset_stats[STATE], dataset_stats[ACTION]
            s_mean, s_std = (torch.as_tensor(np.asarray(s[k], dtype=np.float32)).reshape(-1) for k in ("mean", "std"))
            a_mean, a_std = (torch.as_tensor(np.asarray(a[k], dtype=np.float32)).reshape(-1) for k in ("mean", "std"))
            self.state_to_action.copy_(torch.stack([s_std / a_std.clamp_min(1e-8), (s_mean - a_mean) / a_std]))
        self.reset()

    def get_optim_params(self) -> list[dict[str, Any]]:
        backbone = [p for n, p in self.named_parameters() if ".backbone." in n and p.requires_grad]
        rest = [p for n, p in self.named_parameters() if ".backbone." not in n and p.requires_grad]
        groups = [{"params": rest}]
        if backbone:
            groups.append({"params": backbone, "lr": self.config.optimizer_lr_backbone})
        return groups

    def reset(self) -> None:
        """Call at the start of every episode."""
        self._queue: deque[Tensor] = deque(maxlen=self.config.n_action_steps)
        self._last_action: Tensor | None = None

    def _batch(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """LeRobot's keys as the module's: ``qpos``, ``images`` (B, C, 3, H, W) or ``env_state``."""
        ours = {"qpos": batch[STATE]}
        if self.image_keys:
            ours["images"] = torch.stack([batch[k] for k in self.image_keys], dim=1)
        else:
            ours["env_state"] = batch[ENV_STATE]
        return ours

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        """Training loss on a batch whose ``action`` (B, T + 1, D) starts with the action before the chunk."""
        ours = self._batch(batch)
        ours.update(
            prev_action=batch[ACTION][:, 0],
            action=batch[ACTION][:, 1:],
            action_is_pad=batch["action_is_pad"][:, 1:],
        )
        return self.model(ours)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor]) -> Tensor:
        """Standardised action chunks (B, T, D), continuing from the last executed action."""
        self.eval()
        ours = self._batch(batch)
        init = self._last_action
        if init is None and self.model.config.state_dim == self.model.config.action_dim:
            init = ours["qpos"] * self.state_to_action[0] + self.state_to_action[1]
        elif init is not None and init.shape[0] != ours["qpos"].shape[0]:
            init = None
        return self.model.predict_action_chunk(ours, init_action=init)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor]) -> Tensor:
        """One action (B, D) per call; a new chunk every ``n_action_steps`` calls."""
        self.eval()
        if not self._queue:
            chunk = self.predict_action_chunk(batch)[:, : self.config.n_action_steps]
            self._queue.extend(chunk.transpose(0, 1))
        action = self._queue.popleft()
        self._last_action = action
        return action


_SHARED_FIELDS = (
    "chunk_size", "num_basis", "degree", "gripper_dims", "beast_loss", "hidden_dim", "n_heads", "dim_feedforward",
    "n_encoder_layers", "n_decoder_layers", "n_vae_encoder_layers", "pre_norm", "use_vae", "latent_dim",
    "kl_weight", "dropout", "backbone_norm", "control_hz",
)  # fmt: skip
