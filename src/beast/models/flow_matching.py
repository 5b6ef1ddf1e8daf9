"""Conditional flow matching on a linear (rectified) path: training times, the loss target, Euler sampling.

Convention: ``x0`` is Gaussian noise, ``x1`` the data, ``x_t = (1 - t) x0 + t x1`` for ``t`` in
[0, 1], and the network learns the velocity ``dx_t / dt = x1 - x0``. Sampling integrates
``dx / dt = v(x, t)`` from ``t = 0`` (noise) to ``t = 1`` with ``K`` Euler steps.

pi0 (Black et al. 2024; LeRobot's ``pi0``) writes the path the other way round (time 1 is
noise) and draws that time from Beta(1.5, 1) scaled into [0.001, 1]; :func:`sample_flow_times`
with ``"beta"`` draws the same distribution in this convention (``t = 1 - tau``), which puts
more training weight on noisy inputs. ``"uniform"`` is rectified flow's (Liu et al. 2022) and
``"logit_normal"`` Stable Diffusion 3's (sigmoid of a standard normal).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch

__all__ = [
    "FLOW_TIME_SAMPLINGS", "euler_sample", "flow_path", "guided_euler_sample", "prefix_weights", "sample_flow_times",
    "time_embedding",
]  # fmt: skip

FLOW_TIME_SAMPLINGS = ("beta", "uniform", "logit_normal")


def sample_flow_times(
    size: int,
    sampling: str = "beta",
    *,
    device: torch.device | str | None = None,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """Training times (size,) float32 in [0, 1) (``t = 0`` is noise).

    ``"beta"``: ``t = 1 - (0.001 + 0.999 u)``, ``u ~ Beta(1.5, 1)`` (pi0's recipe);
    ``"uniform"``: ``U[0, 1)``; ``"logit_normal"``: ``sigmoid(n)``, ``n ~ N(0, 1)``.
    """
    if sampling == "uniform":
        return torch.rand(size, device=device, generator=generator)
    if sampling == "logit_normal":
        return torch.sigmoid(torch.randn(size, device=device, generator=generator))
    if sampling == "beta":
        # Beta(1.5, 1) by inversion: its CDF is u ** 1.5, so u = r ** (1 / 1.5) for r ~ U[0, 1)
        u = torch.rand(size, device=device, generator=generator) ** (1 / 1.5)
        return 1.0 - (0.001 + 0.999 * u)
    raise ValueError(f"`sampling` expected one of {FLOW_TIME_SAMPLINGS}, got {sampling!r}")


def flow_path(x0: torch.Tensor, x1: torch.Tensor, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The point ``x_t = (1 - t) x0 + t x1`` and the velocity target ``x1 - x0``.

    ``x0``, ``x1``: (B, ...); ``t``: (B,), broadcast over the trailing dimensions.
    """
    tt = t.to(x1.dtype).view(-1, *([1] * (x1.dim() - 1)))
    return (1 - tt) * x0 + tt * x1, x1 - x0


def euler_sample(
    velocity: Callable[[torch.Tensor, torch.Tensor], torch.Tensor], x0: torch.Tensor, num_steps: int
) -> torch.Tensor:
    """Integrate ``dx / dt = velocity(x, t)`` from ``x0`` at ``t = 0`` to ``t = 1`` in ``num_steps`` Euler steps.

    ``velocity(x, t)`` takes ``x`` (B, ...) and ``t`` (B,) and returns (B, ...).
    """
    if not isinstance(num_steps, int) or isinstance(num_steps, bool) or num_steps < 1:
        raise ValueError(f"`num_steps` expected an integer >= 1, got {num_steps!r}")
    x, dt = x0, 1.0 / num_steps
    for k in range(num_steps):
        t = torch.full((x.shape[0],), k * dt, device=x.device, dtype=x.dtype)
        x = x + dt * velocity(x, t)
    return x


def prefix_weights(length: int, hard: int, horizon: int, *, device: torch.device | str | None = None) -> torch.Tensor:
    """(length,) real-time chunking's guidance weights: 1 on ``hard`` committed steps, decaying to 0 at ``horizon``.

    Steps ``hard <= i < horizon`` (where the previous chunk still has actions) get
    ``c (e^c - 1) / (e - 1)`` with ``c = (horizon - i) / (horizon - hard + 1)``; later ones 0 (Black et al. 2025).
    """
    i = torch.arange(length, dtype=torch.float32, device=device)
    c = (horizon - i) / max(horizon - hard + 1, 1)
    soft = c * torch.expm1(c) / math.expm1(1.0)
    return torch.where(i < hard, torch.ones_like(i), torch.where(i < horizon, soft, torch.zeros_like(i)))


def guided_euler_sample(
    velocity: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    x0: torch.Tensor,
    num_steps: int,
    *,
    residual: Callable[[torch.Tensor], torch.Tensor],
    max_guidance: float = 5.0,
) -> torch.Tensor:
    """:func:`euler_sample` with real-time chunking's inpainting guidance (Black et al. 2025).

    At each step the clean sample is estimated as ``x1 = x + (1 - t) v(x, t)``; ``residual(x1)``
    (shaped like ``x``) is the weighted change of ``x1`` that would make it agree with the
    committed actions (for generated actions: ``weights * (target - x1)``). The velocity is pushed
    along its vector-Jacobian product through ``x1``, with weight ``min(max_guidance, (1 - t) / (t r2))``,
    ``r2 = (1 - t)^2 / (t^2 + (1 - t)^2)``. It costs a backward pass through the network per step.
    """
    if not isinstance(num_steps, int) or isinstance(num_steps, bool) or num_steps < 1:
        raise ValueError(f"`num_steps` expected an integer >= 1, got {num_steps!r}")
    x, dt = x0, 1.0 / num_steps
    for k in range(num_steps):
        tau = k * dt
        t = torch.full((x.shape[0],), tau, device=x.device, dtype=x.dtype)
        with torch.enable_grad():
            xg = x.detach().requires_grad_(True)
            v = velocity(xg, t)
            x1 = xg + (1 - tau) * v
            (push,) = torch.autograd.grad(x1, xg, grad_outputs=residual(x1.detach()))
        r2 = (1 - tau) ** 2 / (tau**2 + (1 - tau) ** 2)
        beta = max_guidance if tau == 0 else min(max_guidance, (1 - tau) / (tau * r2))
        x = x + dt * (v.detach() + beta * push)
    return x


def time_embedding(t: torch.Tensor, dim: int, *, min_period: float = 4e-3, max_period: float = 4.0) -> torch.Tensor:
    """(B, dim) sine/cosine features of times ``t`` (B,) in [0, 1], periods geometric in [min_period, max_period].

    pi0's choice of periods: the finest resolves steps of 1/1000, the coarsest spans the path.
    """
    if dim % 2:
        raise ValueError(f"`dim` expected an even number, got {dim}")
    fraction = torch.linspace(0.0, 1.0, dim // 2, device=t.device, dtype=torch.float32)
    period = min_period * (max_period / min_period) ** fraction
    angle = t.float()[:, None] * (2 * math.pi / period)
    return torch.cat([torch.sin(angle), torch.cos(angle)], dim=-1)
