"""ResNet-18 image backbone written here (no torchvision), with torchvision-compatible names.

Module and parameter names match ``torchvision.models.resnet18`` so a state dict saved from it
(``torch.save(resnet18(weights=...).state_dict(), path)`` on a machine that has torchvision)
loads with :func:`load_resnet_weights`. ``norm="batch"`` is what those weights expect (ACT
freezes it); ``norm="group"`` trains better from scratch with the small batches of imitation
learning. An optional FiLM modulation after every block conditions the features on a vector
(RT-1, BEAST-D).
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

__all__ = ["ResNet18", "load_resnet_weights"]


def _norm(kind: str, channels: int) -> nn.Module:
    if kind == "batch":
        return nn.BatchNorm2d(channels)
    if kind == "group":
        return nn.GroupNorm(min(32, channels // 4), channels)
    raise ValueError(f"`norm` expected 'batch' or 'group', got {kind!r}")


class BasicBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int, norm: str) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False)
        self.bn1 = _norm(norm, c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False)
        self.bn2 = _norm(norm, c_out)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = None
        if stride != 1 or c_in != c_out:
            self.downsample = nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride, bias=False), _norm(norm, c_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        return self.relu(self.bn2(self.conv2(out)) + identity)


class ResNet18(nn.Module):
    """Images (B, 3, H, W), float in [0, 1], to a feature map (B, 512, H/32, W/32).

    Inputs are normalised with the ImageNet mean and std inside, as torchvision's weights
    expect. ``film_dim > 0`` adds one FiLM layer (a linear map of the conditioning vector
    to a per-channel scale and shift, initialised to the identity) after each of the 8 blocks;
    pass the vector as ``cond`` (B, film_dim).
    """

    widths = (64, 128, 256, 512)

    def __init__(self, *, norm: str = "group", film_dim: int = 0) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(3, 64, 7, 2, 3, bias=False)
        self.bn1 = _norm(norm, 64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        c_in = 64
        for i, width in enumerate(self.widths):
            stride = 1 if i == 0 else 2
            layer = nn.Sequential(BasicBlock(c_in, width, stride, norm), BasicBlock(width, width, 1, norm))
            setattr(self, f"layer{i + 1}", layer)
            c_in = width
        self.film = None
        if film_dim > 0:
            self.film = nn.ModuleList(nn.Linear(film_dim, 2 * w) for w in self.widths for _ in range(2))
            for lin in self.film:  # identity at initialisation: scale 1 + 0, shift 0
                nn.init.zeros_(lin.weight)
                nn.init.zeros_(lin.bias)
        self.register_buffer("mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1), persistent=False)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    @property
    def out_channels(self) -> int:
        return self.widths[-1]

    def forward(self, images: torch.Tensor, cond: torch.Tensor | None = None) -> torch.Tensor:
        if (cond is None) != (self.film is None):
            raise ValueError("`cond` expected exactly when the backbone was built with film_dim > 0")
        x = self.maxpool(self.relu(self.bn1(self.conv1((images - self.mean) / self.std))))
        k = 0
        for i in range(len(self.widths)):
            for block in getattr(self, f"layer{i + 1}"):
                x = block(x)
                if self.film is not None:
                    scale, shift = self.film[k](cond).chunk(2, dim=-1)  # (B, C) each
                    x = x * (1 + scale[..., None, None]) + shift[..., None, None]
                    k += 1
        return x  # (B, 512, H/32, W/32)


def load_resnet_weights(backbone: ResNet18, path: str | Path) -> None:
    """Load a torchvision ResNet-18 state dict (``.pt``/``.pth`` or ``.safetensors``); ``fc.*`` is ignored.

    Raises ``ValueError`` naming the missing or unexpected keys when the file does not fit.
    """
    path = Path(path)
    if path.suffix == ".safetensors":
        from safetensors.torch import load_file

        state = load_file(path)
    else:
        state = torch.load(path, map_location="cpu", weights_only=True)
    state = {k: v for k, v in state.items() if not k.startswith("fc.")}
    missing, unexpected = backbone.load_state_dict(state, strict=False)
    missing = [k for k in missing if not k.startswith("film.")]
    if missing or unexpected:
        raise ValueError(
            f"`path` {path} expected a torchvision ResNet-18 state dict; missing {missing[:5]}, "
            f"unexpected {unexpected[:5]}"
        )
