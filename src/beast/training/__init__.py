"""The training stack shared by every policy: config, loop, checkpoints."""

from beast.training.config import TrainConfig
from beast.training.trainer import TrainResult, lr_factor, train

__all__ = ["TrainConfig", "TrainResult", "lr_factor", "train"]
