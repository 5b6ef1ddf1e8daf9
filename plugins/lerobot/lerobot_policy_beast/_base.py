"""What every BEAST policy type of the plugin shares: config fields, the policy wrapper, the processors.

LeRobot's processors standardise ``observation.state`` and ``action`` with the dataset's mean and
std before they reach the policy (and unstandardise the actions it returns), so the module's own
standardisers stay at identity and the tokenizer is fitted on standardised actions: every action
of the dataset, read once from its parquet files when the policy is first built, then kept in
``config.tokenizer_json``. A batch's ``action`` holds ``chunk_size + 1`` steps (delta indices
-1 .. T-1): the one before the chunk is the last executed action, which fixes the first control
point, as in ``beast train``; at an episode's first frame (where LeRobot pads that index) it is
the action space's start action (:func:`beast.action_space.start_action`: the pose for absolute
actions, zero motion for deltas), standardised, as at the first chunk of an episode. The action
space comes from the dataset's ``meta/info.json`` (``beast_action_space``; absolute with a
warning when it has none) and is kept in ``config.action_space_json``. Inference runs through
the core :class:`~beast.policies.ChunkExecutor`.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import torch
from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import NormalizationMode
from lerobot.optim.optimizers import AdamWConfig
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.processor import (
    AddBatchDimensionProcessorStep,
    DeviceProcessorStep,
    NormalizerProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    RenameObservationsProcessorStep,
    UnnormalizerProcessorStep,
)
from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action
from lerobot.utils.constants import POLICY_POSTPROCESSOR_DEFAULT_NAME, POLICY_PREPROCESSOR_DEFAULT_NAME
from torch import Tensor

from beast import BeastTokenizer
from beast.action_space import ActionSpace, default_action_space, start_action
from beast.data import read_action_space
from beast.data.lerobot import read_lerobot_v3
from beast.policies import ChunkExecutor
from beast.policies.base import backbone_split
from beast.policies.executor import request_chunk
from beast.policies.plugin_fields import core_values, mirrored_fields
from beast.policies.registry import build_policy, policy_spec

STATE, ENV_STATE, ACTION = "observation.state", "observation.environment_state", "action"


def mirror_core_fields(policy: str) -> Any:
    """Class decorator (under ``@dataclass``): every field of the core ``policy`` config that LeRobot carries.

    The fields, their defaults and their order come from :func:`beast.policies.plugin_fields.mirrored_fields`;
    a field the class (or :class:`BeastLeRobotConfig`) declares itself keeps its declaration. Sets
    ``MODEL_FIELDS`` (what :meth:`BeastLeRobotConfig.model_fields` passes on) and ``MODEL_TYPE``.
    """

    def mirror(cls: type) -> type:
        own = dict(inspect.get_annotations(cls))  # this class's own annotations (not its bases')
        declared = set(own) | {f.name for f in dataclasses.fields(BeastLeRobotConfig)}
        names = []
        for m in mirrored_fields(policy):
            names.append(m.name)
            if m.name in declared:
                continue
            own[m.name] = m.annotation
            default = m.default
            setattr(
                cls, m.name, field(default_factory=lambda v=default: list(v)) if isinstance(default, list) else default
            )
        cls.__annotations__ = own  # what @dataclass reads next
        cls.MODEL_FIELDS, cls.MODEL_TYPE = tuple(names), policy
        return cls

    return mirror


@dataclass
class BeastLeRobotConfig(PreTrainedConfig):
    """Fields of every BEAST policy type (see the registered subclasses)."""

    n_obs_steps: int = 1
    chunk_size: int = 100
    n_action_steps: int = 100
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,  # the backbone takes [0, 1] images, as in beast train
            "STATE": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.MEAN_STD,
        }
    )
    optimizer_lr: float = 1e-4
    optimizer_lr_backbone: float = 1e-4
    optimizer_weight_decay: float = 1e-4
    tokenizer_json: str | None = None  # the fitted tokenizer; set when the policy is first built
    action_space_json: str | None = None  # the dataset's ActionSpace; set when the policy is first built

    # The core config's fields each subclass carries, set by mirror_core_fields (never listed by hand).
    MODEL_FIELDS: ClassVar[tuple[str, ...]] = ()
    MODEL_TYPE: ClassVar[str] = ""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.n_obs_steps != 1:
            raise ValueError(f"`n_obs_steps` expected 1 (one observation per chunk), got {self.n_obs_steps}")
        if not 1 <= self.n_action_steps <= self.chunk_size:
            raise ValueError(
                f"`n_action_steps` expected in [1, chunk_size={self.chunk_size}], got {self.n_action_steps}"
            )

    def model_fields(self) -> dict[str, Any]:
        """The fields of the core policy config that this config sets (BEAST's settings under ``tokenizer``)."""
        return core_values(self.MODEL_TYPE, {k: getattr(self, k) for k in self.MODEL_FIELDS})

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(lr=self.optimizer_lr, weight_decay=self.optimizer_weight_decay)

    def get_scheduler_preset(self) -> None:
        return None

    def validate_features(self) -> None:
        if self.robot_state_feature is None:
            raise ValueError(f"{self.type} expected an `observation.state` feature (the joint positions)")
        if not self.image_features and self.env_state_feature is None:
            raise ValueError(
                f"{self.type} expected camera features (`observation.images.<name>`) or an "
                "`observation.environment_state` feature; the dataset has neither"
            )
        if self.action_feature is None:
            raise ValueError(f"{self.type} expected an `action` feature")

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> list[int]:
        # the action before the chunk (the last executed one, the first control point) and the chunk
        return list(range(-1, self.chunk_size))

    @property
    def reward_delta_indices(self) -> None:
        return None


def _standardize(x: np.ndarray, stats: dict[str, Any]) -> np.ndarray:
    mean = np.asarray(stats["mean"], dtype=np.float64).reshape(-1)
    std = np.asarray(stats["std"], dtype=np.float64).reshape(-1)
    return (x - mean) / np.maximum(std, 1e-8)  # as LeRobot's MEAN_STD normaliser, which adds a tiny eps


def fit_on_dataset(tokenizer: Any, policy_type: str, dataset_meta: Any, dataset_stats: dict[str, Any] | None) -> str:
    """``tokenizer`` fitted on every standardised action of the training dataset, as JSON (``tokenizer_json``)."""
    if dataset_meta is None or dataset_stats is None or ACTION not in dataset_stats:
        raise ValueError(
            f"{policy_type} fits its tokenizer on the training dataset: build it from a dataset "
            "(lerobot-train) or load a trained one (--policy.path)"
        )
    episodes = read_lerobot_v3(dataset_meta.root, videos=False)
    actions = np.concatenate([_standardize(ep["action"], dataset_stats[ACTION]) for ep in episodes])
    return json.dumps(tokenizer.fit(actions).to_dict())


def dataset_action_space(config: Any, dataset_meta: Any) -> ActionSpace:
    """``config.action_space_json``; when unset, read from the dataset's ``meta/info.json`` and kept there."""
    if config.action_space_json is None:  # read from the dataset's own meta/info.json, whatever LeRobot's version
        root = getattr(dataset_meta, "root", None)
        space = read_action_space(root) if root is not None else default_action_space("the LeRobot dataset")
        config.action_space_json = space.to_json()
    return ActionSpace.from_json(config.action_space_json, source="config `action_space_json`")


def start_action_map(space: ActionSpace, dataset_stats: dict[str, Any], state_dim: int, action_dim: int) -> Tensor:
    """(2, D) (scale, offset): the start action in standardised action units from the standardised state.

    Absolute actions read ``qpos[state_index]`` (standardised state -> raw -> standardised action);
    for deltas the scale is zero and the offset is zero motion (grippers at ``gripper_start``).
    """
    s, a = dataset_stats[STATE], dataset_stats[ACTION]
    s_mean, s_std = (np.asarray(s[k], dtype=np.float64).reshape(-1) for k in ("mean", "std"))
    a_mean, a_std = (np.asarray(a[k], dtype=np.float64).reshape(-1) for k in ("mean", "std"))
    a_std = np.maximum(a_std, 1e-8)
    if space.kind == "absolute":
        i = space.pose_index(action_dim)
        scale, offset = s_std[i] / a_std, (s_mean[i] - a_mean) / a_std
    else:
        raw = start_action(space, np.zeros(state_dim), action_dim)
        scale, offset = np.zeros(action_dim), (raw - a_mean) / a_std
    return torch.as_tensor(np.stack([scale, offset]), dtype=torch.float32)


def leftover_batch(
    leftover: Tensor, inference_delay: int, batch_size: int, chunk_size: int, device: torch.device
) -> Tensor:
    """LeRobot's ``prev_chunk_left_over`` (H, D) or (B, H, D) as (B, H, D) float64 on ``device``, ``inference_delay``
    checked."""
    out = leftover.to(device, torch.float64)
    out = out.expand(batch_size, -1, -1) if out.dim() == 2 else out
    if not 0 <= int(inference_delay) < min(out.shape[1], chunk_size):
        raise ValueError(f"`inference_delay` expected in [0, {min(out.shape[1], chunk_size)}) (the leftover has "
                         f"{out.shape[1]} actions), got {inference_delay}")  # fmt: skip
    return out


def start_from_state(state_to_action: Tensor, pose_index: list[int] | None, qpos: Tensor) -> Tensor:
    """(B, D) the standardised start action from the standardised ``qpos`` (B, J) (:func:`start_action_map`)."""
    scale, offset = state_to_action.to(qpos.device, qpos.dtype)
    if pose_index is None:  # delta actions: zero motion, whatever the state
        return offset.expand(len(qpos), -1).clone()
    return qpos[:, pose_index] * scale + offset


class BeastLeRobotPolicy(PreTrainedPolicy):
    """LeRobot's policy interface around one of this repository's policy modules (``MODEL_TYPE``)."""

    config_class = BeastLeRobotConfig  # each policy type sets its own (LeRobot requires both on every subclass)
    name = "beast"
    MODEL_TYPE = ""

    def __init__(
        self,
        config: BeastLeRobotConfig,
        dataset_stats: dict[str, dict[str, Any]] | None = None,
        dataset_meta: Any = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.image_keys = sorted(config.image_features)
        fields = config.model_fields()
        if dataset_meta is not None and "tasks" in fields and not fields["tasks"]:
            config.tasks = fields["tasks"] = tuple(str(t) for t in dataset_meta.tasks.index)
        state_dim = config.robot_state_feature.shape[0]
        fields.update(state_dim=state_dim, action_dim=config.action_feature.shape[0])
        if self.image_keys:
            shape = config.image_features[self.image_keys[0]].shape  # (3, H, W)
            cameras = tuple(k.removeprefix("observation.images.") for k in self.image_keys)
            fields.update(obs="pixels", cameras=cameras, image_size=(int(shape[1]), int(shape[2])))
        else:
            fields.update(obs="state", env_state_dim=int(config.env_state_feature.shape[0]))
        self.action_space = dataset_action_space(config, dataset_meta)
        fields["action_space"] = self.action_space
        spec = policy_spec(self.MODEL_TYPE)
        model_config = spec.config_class.from_dict(fields)  # BEAST's flat settings go to `tokenizer` there
        if config.tokenizer_json is None:
            tokenizer = spec.tokenizer(model_config)
            if not isinstance(tokenizer, BeastTokenizer):
                raise ValueError(f"{config.type} in LeRobot supports BEAST tokens, got {type(tokenizer).__name__}")
            config.tokenizer_json = fit_on_dataset(tokenizer, config.type, dataset_meta, dataset_stats)
        tokenizer = BeastTokenizer.from_dict(json.loads(config.tokenizer_json))
        self.model = build_policy(model_config, tokenizer)  # its standardisers stay at identity (see above)
        D = model_config.action_dim
        self._pose_index = self.action_space.pose_index(D)
        self.register_buffer("state_to_action", torch.zeros(2, D))
        if dataset_stats is not None and STATE in dataset_stats and ACTION in dataset_stats:
            self.state_to_action.copy_(start_action_map(self.action_space, dataset_stats, state_dim, D))
        self.reset()

    def _save_pretrained(self, save_directory: Any) -> None:
        """LeRobot's files, and a ``policy.json`` that lets ``beast eval --checkpoint`` run the folder."""
        super()._save_pretrained(save_directory)
        from pathlib import Path

        from beast._io import POLICY_FILE, write_json_atomic

        cfg = self.model.config
        observations = {"obs": cfg.obs}
        if cfg.obs == "pixels":
            observations.update(cameras=list(cfg.cameras), image_size=list(cfg.image_size))
        spec = {"factory": "lerobot", "kwargs": {}, "observations": observations}  # the entry point
        write_json_atomic(Path(save_directory) / POLICY_FILE, spec)

    def get_optim_params(self) -> list[dict[str, Any]]:
        """LeRobot's optimiser groups: ``optimizer_lr_backbone`` for the backbones, by the core's one rule."""
        backbone, rest = backbone_split(self.named_parameters(), trainable_only=True)
        groups = [{"params": rest}]
        if backbone:
            groups.append({"params": backbone, "lr": self.config.optimizer_lr_backbone})
        return groups

    def reset(self) -> None:
        """Call at the start of every episode."""
        self.executor = ChunkExecutor(
            self.model, replan_every=self.config.n_action_steps, start_action=self.start_action
        )

    @property
    def _action_queue(self) -> Any:
        """The actions computed and not yet served, where LeRobot 0.7's ``drop_queued_actions`` and
        ``count_queued_actions`` look (``_action_queue_attrs``). Dropping them keeps the chunk chain: the next chunk
        still starts at the last executed action."""
        return self.executor.queued_actions

    def supports_rtc(self) -> bool:
        """True: ``predict_action_chunk`` takes real-time chunking's ``inference_delay`` and ``prev_chunk_left_over``.

        BEAST's correction, not guided sampling: the decoded chunk is made to continue the committed
        part of the leftover exactly (position and velocity at its step ``inference_delay``) by the
        least change to its control points (:meth:`beast.BeastTokenizer.continue_actions`).
        """
        return True

    def _check_kwargs(self, kwargs: dict[str, Any]) -> None:
        """LeRobot 0.7 passes keyword arguments: ``noise`` (unused here) and real-time chunking's."""
        unknown = sorted(set(kwargs) - {"noise", "inference_delay", "prev_chunk_left_over", "execution_horizon"})
        if unknown:
            raise TypeError(f"{self.config.type} got unexpected keyword arguments {unknown}")

    def module_batch(self, batch: dict[str, Any]) -> dict[str, Any]:
        """LeRobot's keys as the module's: ``qpos``, ``images`` (B, C, 3, H, W) or ``env_state``, ``task``."""
        ours: dict[str, Any] = {"qpos": batch[STATE]}
        if self.image_keys:
            ours["images"] = torch.stack([batch[k] for k in self.image_keys], dim=1)
        else:
            ours["env_state"] = batch[ENV_STATE]
        if batch.get("task") is not None:
            task = batch["task"]
            ours["task"] = [task] * len(ours["qpos"]) if isinstance(task, str) else list(task)
        return ours

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        """Training loss on a batch whose ``action`` (B, T + 1, D) starts with the action before the chunk."""
        ours = self.module_batch(batch)
        # at an episode's first frame LeRobot pads index -1 with the first action; nothing has been
        # executed yet, so the chunk starts at the action space's start action, as at inference and in beast train
        first = batch["action_is_pad"][:, 0]
        prev = torch.where(first[:, None], self.start_action(ours), batch[ACTION][:, 0])
        ours.update(prev_action=prev, action=batch[ACTION][:, 1:], action_is_pad=batch["action_is_pad"][:, 1:])
        return self.model(ours)

    def start_action(self, batch: dict[str, Tensor]) -> Tensor:
        """(B, D) the standardised action before an episode's first, from the standardised ``qpos`` of ``batch``."""
        return start_from_state(self.state_to_action, self._pose_index, batch["qpos"])

    @torch.no_grad()
    def predict_action_chunk(
        self,
        batch: dict[str, Tensor],
        inference_delay: int = 0,
        prev_chunk_left_over: Tensor | None = None,
        **kwargs: Any,
    ) -> Tensor:
        """Standardised action chunks (B, T, D) for LeRobot's chunk runners, each continuing the previous one.

        A chunk runner (``lerobot-rollout --inference.type=rtc`` with RTC off, ``lerobot-policy-server``)
        calls this directly and executes the first ``n_action_steps`` actions of what it returns;
        so the next chunk starts from the last of those (the first control point), and the first
        chunk after :meth:`reset` from the action space's start action. With real-time chunking
        (``prev_chunk_left_over`` (H, D) or (B, H, D): the previous chunk's actions from this
        observation on, of which the first ``inference_delay`` run while this one is computed) the
        chunk starts from the leftover's first action and is corrected to pass through its
        ``inference_delay``-th with its velocity (C0 and C1 at the switch); a network trained for
        delay (BEAST-ACT's ``max_delay``) also reads those committed actions. ``kwargs``: ``noise``
        (unused), ``execution_horizon`` (LeRobot's; the leftover is used as given).
        """
        self._check_kwargs(kwargs)
        self.eval()
        ours = self.module_batch(batch)
        if prev_chunk_left_over is None or prev_chunk_left_over.numel() == 0:
            chunks = self.executor.predict_chunks(ours)
            self.executor.commit(chunks[:, : self.config.n_action_steps])
            return chunks.to(torch.float32)
        leftover = leftover_batch(
            prev_chunk_left_over, inference_delay, len(ours["qpos"]), self.config.chunk_size, ours["qpos"].device
        )
        chunks, _ = request_chunk(
            self.model, ours, leftover[:, 0], committed=leftover[:, : int(inference_delay)], strategy="beast",
            motionless=self.start_action(ours),
        )  # fmt: skip
        return chunks.to(torch.float32)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs: Any) -> Tensor:
        """One action (B, D) per call; a new chunk every ``n_action_steps`` calls (the core ChunkExecutor)."""
        self._check_kwargs(kwargs)
        self.eval()
        return self.executor.select_action_batch(self.module_batch(batch)).to(torch.float32)


Pre = PolicyProcessorPipeline[dict[str, Any], dict[str, Any]]
Post = PolicyProcessorPipeline[PolicyAction, PolicyAction]


def make_processors(
    config: BeastLeRobotConfig, dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None
) -> tuple[Pre, Post]:
    """Inputs renamed, batched, on ``config.device``, state and action standardised; outputs back, on the CPU."""
    features = {**config.input_features, **config.output_features}
    pre = [
        RenameObservationsProcessorStep(rename_map={}),
        AddBatchDimensionProcessorStep(),
        DeviceProcessorStep(device=config.device),
        NormalizerProcessorStep(
            features=features, norm_map=config.normalization_mapping, stats=dataset_stats, device=config.device
        ),
    ]
    post = [
        UnnormalizerProcessorStep(
            features=config.output_features, norm_map=config.normalization_mapping, stats=dataset_stats
        ),
        DeviceProcessorStep(device="cpu"),
    ]
    return (
        Pre(steps=pre, name=POLICY_PREPROCESSOR_DEFAULT_NAME),
        Post(
            steps=post,
            name=POLICY_POSTPROCESSOR_DEFAULT_NAME,
            to_transition=policy_action_to_transition,
            to_output=transition_to_policy_action,
        ),
    )
