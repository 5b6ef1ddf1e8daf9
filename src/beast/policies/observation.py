"""Observation tokens shared by the policies built on a plain transformer (BEAST-D, Flow, BEAST-Flow).

A sample becomes K tokens of width ``d``: its instruction (language), its joint positions
(proprio, a two-layer MLP) and either the object pose (``obs="state"``, a two-layer MLP) or one
token per camera (``obs="pixels"``: a FiLM-ResNet-18 per camera, conditioned on the language
embedding after every residual block, then global average pooling and a linear projection).

:func:`check_language_fields` checks the config fields of the instruction; :class:`ObservationTokens` is
the module mixin that builds and runs the encoders. Its parameter names are those BEAST-D
checkpoints have always had (``task_embedding``, ``proprio``, ``env_proj``, ``image_proj``,
``backbone``).
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from beast.models.resnet import ResNet18, load_resnet_weights
from beast.models.text import TEXT_ENCODERS
from beast.policies.base import images_to_float

__all__ = ["ObservationTokens", "check_language_fields", "mlp"]


def mlp(d_in: int, d: int) -> nn.Sequential:
    """Linear, GELU, Linear: ``d_in`` features to ``d``."""
    return nn.Sequential(nn.Linear(d_in, d), nn.GELU(), nn.Linear(d, d))


def check_language_fields(config: Any) -> None:
    """Check ``language``, ``tasks`` and ``instruction`` of a config (see :class:`ObservationTokens`)."""
    if config.language not in ("task", *TEXT_ENCODERS):
        raise ValueError(f"`language` expected one of {('task', *TEXT_ENCODERS)}, got {config.language!r}")
    tasks = config.tasks
    if len(set(tasks)) != len(tasks) or not all(isinstance(t, str) and t for t in tasks):
        raise ValueError(f"`tasks` expected distinct non-empty strings, got {tasks!r}")
    if config.language != "task" and not (config.instruction or tasks):
        raise ValueError(f"`instruction` or `tasks` expected with language={config.language!r}")


class ObservationTokens:
    """Mixin of an ``nn.Module`` policy: (B, K, d) observation tokens from a batch.

    The config provides ``obs``, ``state_dim``, ``env_state_dim``, ``cameras``, ``backbone_norm``,
    ``backbone_weights`` and the language fields: ``language`` (``"task"``: a learned embedding
    per instruction of ``tasks``, one shared embedding when there are none; ``"clip"`` /
    ``"sentence"``: a frozen text encoder embeds them once, at construction), ``language_model``,
    ``tasks`` and ``instruction`` (what a batch without ``task`` strings is told). The module
    also has ``qpos_norm`` / ``env_norm`` (:class:`~beast.policies.base.ChunkPolicy`) and
    ``instructions(batch, size)``.

    Construction comes in three calls, so that subclasses keep their order of initialisation:
    :meth:`init_observation_tokens` (before the subclass's ``init_weights`` pass),
    :meth:`init_language_weights` (after it) and :meth:`init_backbones` (last).
    """

    def init_observation_tokens(self, cfg: Any, d: int) -> int:
        """Build the language table, proprio and object-pose / camera projections; returns K."""
        names = list(cfg.tasks)
        if cfg.language != "task" and cfg.instruction and cfg.instruction not in names:
            names.append(cfg.instruction)
        self.instruction_names = tuple(names)  # row i of the language table; none: one shared row
        single = len(names) <= 1  # (d,) / (E,) as single-task checkpoints have always stored them
        if cfg.language == "task":
            self.task_embedding = nn.Parameter(torch.zeros(d) if single else torch.zeros(len(names), d))
        else:
            from beast.models.text import TextEncoder

            # Embedded once; the buffer travels with the checkpoint.
            text = TextEncoder(cfg.language, cfg.language_model)(names)
            self.register_buffer("instruction_embedding", text[0] if single else text)
            self.language_proj = nn.Linear(text.shape[-1], d)
        self.proprio = mlp(cfg.state_dim, d)
        if cfg.obs == "state":
            self.env_proj = mlp(cfg.env_state_dim, d)
            self.n_obs = 3
        else:
            self.image_proj = nn.Linear(ResNet18.widths[-1], d)
            self.n_obs = 2 + len(cfg.cameras)
        self.obs_width = d
        return self.n_obs

    def init_language_weights(self) -> None:
        """Normal(0, 0.02) learned instruction embeddings."""
        if self.config.language == "task":
            nn.init.normal_(self.task_embedding, std=0.02)

    def init_backbones(self) -> None:
        """One FiLM-ResNet-18 per camera (``obs="pixels"``), conditioned on the language embedding."""
        cfg = self.config
        if cfg.obs == "pixels":
            self.backbone = nn.ModuleList(
                ResNet18(norm=cfg.backbone_norm, film_dim=self.obs_width) for _ in cfg.cameras
            )
            if cfg.backbone_weights:
                for net in self.backbone:
                    load_resnet_weights(net, cfg.backbone_weights)

    def _language(self, batch: dict[str, Any], size: int) -> torch.Tensor:
        """(B, d) embedding of each sample's instruction."""
        if self.config.language == "task":
            table = self.task_embedding.view(-1, self.obs_width)
        else:
            table = self.language_proj(self.instruction_embedding.view(len(self.instruction_names), -1))
        if not self.instruction_names or ("task" not in batch and len(self.instruction_names) == 1):
            return table[0].expand(size, -1)
        return table[self.instruction_rows(batch, size, self.instruction_names).to(table.device)]

    def _observation_tokens(self, batch: dict[str, Any]) -> torch.Tensor:
        """(B, K, d): language, proprio, then the object pose or one token per camera."""
        qpos = batch["qpos"]
        B = qpos.shape[0]
        lang = self._language(batch, B)
        tokens = [lang, self.proprio(self.qpos_norm(qpos))]
        if self.config.obs == "state":
            tokens.append(self.env_proj(self.env_norm(batch["env_state"])))
        else:
            images = images_to_float(batch["images"])
            for c, net in enumerate(self.backbone):
                feats = net(images[:, c], cond=lang).mean(dim=(-2, -1))  # (B, 512)
                tokens.append(self.image_proj(feats))
        return torch.stack(tokens, dim=1)
