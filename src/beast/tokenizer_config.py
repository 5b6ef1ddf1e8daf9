"""The settings of a BEAST tokenizer (:class:`BeastConfig`): everything but the fitted statistics.

:class:`~beast.BeastTokenizer` is built from one; its fields other than ``action_dim`` and
``seq_len`` are also the settings a policy's ``tokenizer`` takes (``policy.tokenizer.num_basis``,
:mod:`beast.tokenizer_registry`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from beast._config import ConfigMixin, bounded, check_quantiles

__all__ = ["BeastConfig"]


@dataclass(frozen=True)
class BeastConfig(ConfigMixin):
    """Everything that defines a BEAST tokenizer except the fitted statistics.

    Args:
        action_dim: Number of DoF ``D`` per action.
        seq_len: Number of actions ``T`` per chunk (environment steps).
        num_basis: Control points ``N`` per DoF; ``degree + 1 <= N <= T`` (``degree <= N`` with
            ``integrate``).
        degree: B-spline degree ``P`` (4 in the paper: smooth up to the 3rd derivative).
        vocab_size: Quantisation bins per token (256 in the paper).
        gripper_dims: DoF indices (negative allowed) of binary grippers. They are not
            splines: see ``gripper_encoding``; the continuity constraint skips them.
        ridge: Ridge regularisation ``lambda`` of the closed-form fit. The default 1e-6
            shrinks control points by about 1e-7 relative for ``N <= T / 2`` (far below the
            1/255 quantisation step) and keeps configurations with ``N`` close to ``T``,
            where least squares at ``u = t / T`` is rank deficient, well posed. With 0 the
            fit is exact least squares and ``N`` must be determined by the samples.
        normalize: Normalise actions with fitted per-DoF quantiles (paper §4.1). With False
            the actions must already be in ``[-1, 1]`` and encoding works before ``fit``.
        low_quantile, high_quantile: Quantiles mapped to -1 and +1 (gripper dims use min
            and max, so both gripper states map to exactly -1 and +1).
        bounds: Quantisation range of the control points. ``"per_point"`` (default):
            min/max of each control point over the fitted chunks, as the official code.
            ``"unit"``: ``[-1, 1]`` for every point, as the paper implies. See
            docs/tokenizer.md (choices we measured) for the measurement behind the default.
        bounds_margin: With ``"per_point"``, widen each fitted range by this fraction on
            each side, so chunks unseen in ``fit`` are not clamped (docs/tokenizer.md measures
            the held-out error against the coarser step).
        gripper_encoding: ``"switches"`` (default): token 0 is the gripper state at the first
            step, tokens 1..N-1 the times of up to ``N - 1`` state switches (exact switch
            timing to 1/(vocab_size-1) of a chunk). ``"segments"``: a degree-0 spline with
            ``N`` equal segments, as the official code.
        integrate: For delta actions (displacements per step, as teleoperation and LIBERO
            record them). Fit the running sum of each chunk's normalised actions, the path the
            robot takes, instead of the actions themselves, with the path at 0 at ``u = 0``; decode
            returns the steps of the decoded path. The spline has ``N + 1`` control points, the
            first fixed at 0, so a chunk still gives ``N * D`` tokens and ``degree <= N`` is
            enough. It keeps the position the robot reaches, which a spline of the steps loses
            when it smooths a human's jitter away (docs/results/teleop.md measures both).
            Gripper DoFs are encoded as without it. ``init_action``, ``init_velocity``,
            ``init_step``, other ``times``, ``derivative`` and :meth:`~BeastTokenizer.continue_actions`
            do not apply and raise.
    """

    action_dim: int = bounded(ge=1)
    seq_len: int = bounded(ge=1)
    num_basis: int = bounded(ge=1)
    degree: int = bounded(4, ge=0)
    vocab_size: int = bounded(256, ge=2)
    gripper_dims: tuple[int, ...] = ()
    ridge: float = bounded(1e-6, ge=0)
    normalize: bool = True
    low_quantile: float = 0.01
    high_quantile: float = 0.99
    bounds: Literal["per_point", "unit"] = "per_point"
    bounds_margin: float = bounded(0.1, ge=0)
    gripper_encoding: Literal["switches", "segments"] = "switches"
    integrate: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.num_basis + self.integrate < self.degree + 1:
            bound = "degree" if self.integrate else "degree + 1"
            least = self.degree + 1 - self.integrate
            raise ValueError(f"`num_basis` expected >= {bound} = {least}, got {self.num_basis}")
        if self.num_basis > self.seq_len:
            raise ValueError(
                f"`num_basis` expected <= seq_len = {self.seq_len} (T samples cannot determine more "
                f"control points), got {self.num_basis}"
            )
        check_quantiles(self.low_quantile, self.high_quantile)
        dims = []
        for d in self.gripper_dims:
            if not -self.action_dim <= d < self.action_dim:
                raise ValueError(f"`gripper_dims` expected indices in [-{self.action_dim}, {self.action_dim}), got {d}")
            dims.append(d % self.action_dim)
        if len(set(dims)) != len(dims):
            raise ValueError(f"`gripper_dims` expected distinct DoFs, got {tuple(self.gripper_dims)}")
        object.__setattr__(self, "gripper_dims", tuple(sorted(dims)))
