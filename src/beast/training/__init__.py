"""The training stack shared by every policy: config, presets, loop, checkpoints."""

from beast.training.config import TrainConfig
from beast.training.presets import PRESETS, make_configs, override_field
from beast.training.step import lr_factor
from beast.training.trainer import TrainResult, train

__all__ = ["PRESETS", "TrainConfig", "TrainResult", "lr_factor", "make_configs", "override_field", "train"]
