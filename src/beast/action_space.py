"""What an action is: absolute positions or deltas, its bounds and gripper DoFs, and the action before the first.

A chunked policy conditions each chunk on the action executed just before it (BEAST fixes its
first control point there, so chunks join without a jump). Before the first action of an episode
nothing has been executed, and what stands in for it depends on what an action *is*:

* ``kind="absolute"`` (ALOHA's joint positions, most arms' joint or pose targets): the robot's
  current pose, read from the observed state (``state_index``: where in ``qpos`` each action
  value is; default the first ``D`` values, in the same units);
* ``kind="delta"`` (Meta-World's end-effector displacement, LIBERO's): zero motion, with every
  gripper DoF at its ``gripper_start`` command (the one that holds the gripper as it is at
  reset).

:func:`start_action` is the one place that decides it; training batches, the executor, every
policy and the LeRobot plugin call it. Each benchmark declares its :class:`ActionSpace`;
recording stores it with the data (HDF5 attribute ``action_space``, LeRobot
``meta/info.json`` key ``beast_action_space``) and training with the checkpoint. Data that does
not say gets :data:`DEFAULT_ACTION_SPACE` (absolute, the first ``D`` state values) and a warning.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from beast._config import ConfigMixin

__all__ = [
    "DEFAULT_ACTION_SPACE",
    "ActionSpace",
    "MissingActionSpaceWarning",
    "default_action_space",
    "hold_action",
    "start_action",
]


class MissingActionSpaceWarning(UserWarning):
    """Data without a declared action space: :data:`DEFAULT_ACTION_SPACE` is assumed."""


@dataclass(frozen=True)
class ActionSpace(ConfigMixin):
    """The kind of the actions, their bounds and their gripper DoFs.

    Parameters
    ----------
    kind : {"absolute", "delta"}
        ``"absolute"``: positions (joints, poses) the robot also reports in its state;
        ``"delta"``: displacements per step, zero meaning no motion.
    state_index : tuple of int, optional
        Absolute only: ``qpos[state_index[d]]`` is action value ``d`` in action units (default:
        the first ``D`` values of ``qpos``).
    gripper_dims : tuple of int
        Action DoFs that drive grippers (informational for absolute actions; their start value for
        delta actions is ``gripper_start``).
    gripper_start : tuple of float
        Delta only: the command of each ``gripper_dims`` entry before the first action (default 0).
    low, high : tuple of float, optional
        Bounds of every action value, raw units (``None``: unbounded).
    """

    kind: Literal["absolute", "delta"] = "absolute"
    state_index: tuple[int, ...] | None = None
    gripper_dims: tuple[int, ...] = ()
    gripper_start: tuple[float, ...] = ()
    low: tuple[float, ...] | None = None
    high: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if any(i < 0 for i in (*(self.state_index or ()), *self.gripper_dims)):
            raise ValueError(f"`state_index` and `gripper_dims` expected indices >= 0, got {self}")
        if len(set(self.gripper_dims)) != len(self.gripper_dims):
            raise ValueError(f"`gripper_dims` expected distinct DoFs, got {self.gripper_dims}")
        if self.kind == "delta" and self.state_index is not None:
            raise ValueError("`state_index` applies to absolute actions only (a delta starts from zero motion)")
        if self.gripper_start and (self.kind != "delta" or len(self.gripper_start) != len(self.gripper_dims)):
            raise ValueError(
                f"`gripper_start` expected one value per gripper DoF {self.gripper_dims} of a delta action space, "
                f"got {self.gripper_start} for kind={self.kind!r}"
            )
        low, high = self.low or (), self.high or ()
        if (
            (self.low is None) != (self.high is None)
            or len(low) != len(high)
            or any(a > b for a, b in zip(low, high, strict=True))
        ):
            raise ValueError(
                f"`low`, `high` expected bounds of one length with low <= high, got {self.low}, {self.high}"
            )

    def pose_index(self, action_dim: int) -> list[int] | None:
        """Where in the state each action value is (``state_index``, or the first ``action_dim``); deltas: ``None``."""
        if self.kind != "absolute":
            return None
        return list(self.state_index) if self.state_index is not None else list(range(action_dim))

    def check(self, action_dim: int, state_dim: int) -> ActionSpace:
        """``self``, after checking it fits actions of ``action_dim`` values and states of ``state_dim``."""
        index = tuple(self.pose_index(action_dim) or ())
        if self.kind == "absolute":
            if len(index) != action_dim or max(index) >= state_dim:
                raise ValueError(
                    f"`action_space` absolute actions of {action_dim} values read the pose at state indices "
                    f"{index if self.state_index is not None else f'0..{action_dim - 1} (the default)'}, but the state "
                    f"has {state_dim} values: declare ActionSpace(kind='delta', ...) or its `state_index`"
                )
        if any(d >= action_dim for d in self.gripper_dims):
            raise ValueError(f"`action_space.gripper_dims` expected DoFs < {action_dim}, got {self.gripper_dims}")
        if self.low is not None and len(self.low) != action_dim:
            raise ValueError(f"`action_space.low` expected {action_dim} values, got {len(self.low)}")
        return self

    def to_json(self) -> str:
        """One line of JSON (how datasets store it)."""
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_json(cls, text: str | bytes, *, source: str | None = None) -> ActionSpace:
        """The action space :meth:`to_json` wrote; a malformed value raises naming ``source``."""
        prefix = f"{source}: " if source else ""
        try:
            data = json.loads(text)
        except (json.JSONDecodeError, TypeError, UnicodeDecodeError) as exc:
            raise ValueError(f"{prefix}`action_space` expected a JSON object, got {text!r:.80} ({exc})") from None
        return cls.from_dict(data, source=source)


DEFAULT_ACTION_SPACE = ActionSpace()
"""What data without a declared action space gets: absolute actions, the pose the first ``D`` state values."""


def default_action_space(source: str) -> ActionSpace:
    """:data:`DEFAULT_ACTION_SPACE`, with a :class:`MissingActionSpaceWarning` naming ``source``."""
    warnings.warn(
        f"{source} declares no action space: assuming absolute actions whose pose is the first D values of the "
        "state (beast.action_space.DEFAULT_ACTION_SPACE); record with `beast record-demos` or pass action_space= "
        "for delta actions",
        MissingActionSpaceWarning,
        stacklevel=3,
    )
    return DEFAULT_ACTION_SPACE


def start_action(space: ActionSpace, state: Any, action_dim: int) -> Any:
    """The action that stands before the first one of an episode, from the state observed then.

    Parameters
    ----------
    space : ActionSpace
    state : array or tensor, (..., J)
        The observed state (``qpos``) at the first step, raw units.
    action_dim : int
        D.

    Returns
    -------
    array or tensor, (..., D)
        Absolute: ``state[..., state_index]``; delta: zeros with the gripper DoFs at
        ``gripper_start``. Same type, device and dtype as ``state``.
    """
    if space.kind == "absolute":
        index = space.pose_index(action_dim)
        if len(index) != action_dim or state.shape[-1] <= max(index):
            space.check(action_dim, state.shape[-1])  # raises the descriptive error
        return state[..., index]
    if hasattr(state, "new_zeros"):  # a torch tensor
        out = state.new_zeros((*state.shape[:-1], action_dim))
    else:
        out = np.zeros((*np.shape(state)[:-1], action_dim), dtype=np.asarray(state).dtype)
    for d, value in zip(space.gripper_dims, space.gripper_start or (0.0,) * len(space.gripper_dims), strict=True):
        out[..., d] = value
    return out


def hold_action(space: ActionSpace, last: Any, motionless: Any = None) -> Any:
    """The action that holds the robot still after ``last`` (..., D) was executed.

    Absolute: ``last`` itself; delta: zero motion with the gripper DoFs at their last command.
    ``motionless`` (..., D): what zero motion is in the caller's units (default zeros: raw units;
    the LeRobot plugin, whose actions are standardised, passes its standardised start action).
    """
    if space.kind == "absolute":
        return last
    out = last * 0 if motionless is None else motionless + last * 0
    for d in space.gripper_dims:
        out[..., d] = last[..., d]
    return out
