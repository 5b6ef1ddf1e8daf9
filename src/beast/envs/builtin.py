"""The policies the evaluation harness builds itself, and checkpoint folders as policies.

``beast eval --policy scripted`` (a benchmark's expert) and ``--policy mean-replay`` (the mean
demonstration, a sanity check) come from :func:`builtin_policy`; ``--checkpoint DIR`` from
:func:`load_policy`, through the registered factory its ``policy.json`` names.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from beast._config import renamed_value
from beast.envs.benchmark import Policy, get_benchmark

__all__ = ["MeanReplayPolicy", "builtin_policy", "load_policy", "same_policy"]


class _OpenLoop:
    """Plays a fixed (S, D) plan made from the first observation, a chunk at a time; past its end its last action.

    ``predict_chunk(obs)`` returns the next ``replan_every`` (default ``chunk_size``) actions of
    the plan and advances it by them; the episode loop steps it as any chunk policy, and
    ``open_loop = True`` tells it that only the first observation of an episode is read (so no
    later one is rendered).
    """

    open_loop = True

    def __init__(self, chunk_size: int, replan_every: int | None = None) -> None:
        self.chunk_size = replan_every or chunk_size
        self.reset()

    def reset(self) -> None:
        self._plan: np.ndarray | None = None
        self._t = 0

    def _make_plan(self, obs: dict[str, Any]) -> np.ndarray:
        raise NotImplementedError

    def _next(self, obs: dict[str, Any] | None, n: int) -> np.ndarray:
        if self._plan is None:
            if obs is None:
                raise ValueError("an open-loop plan is made from the episode's first observation; got None")
            self._plan = self._make_plan(obs)
        chunk = self._plan[self._t : self._t + n]
        if len(chunk) < n:  # past the plan's end: hold its last action
            chunk = np.concatenate([chunk, np.repeat(self._plan[-1:], n - len(chunk), 0)])
        self._t += n
        return chunk

    def predict_chunk(self, obs: dict[str, Any] | None) -> np.ndarray:
        return self._next(obs, self.chunk_size)


class MeanReplayPolicy(_OpenLoop):
    """Sanity check: the mean action sequence of the demonstrations, ignoring the scene (scores low)."""

    def __init__(self, data: str | Path, chunk_size: int = 100, replan_every: int | None = None) -> None:
        from beast.data import load_episodes

        super().__init__(chunk_size, replan_every)
        episodes = load_episodes(data)
        length = min(len(e) for e in episodes)
        self.mean = np.mean([e[:length] for e in episodes], axis=0)

    def _make_plan(self, obs: dict[str, Any]) -> np.ndarray:
        return self.mean


def builtin_policy(
    name: str,
    task: str,
    benchmark: str,
    data: str | None = None,
    replan_every: int | None = None,
    *,
    steps_per_replan: int | None = None,
) -> Policy:
    """A built-in policy for ``task`` of ``benchmark``: ``scripted`` (its expert) or ``mean-replay`` (of ``data``).

    ``replan_every``: how many actions of each chunk the policy's ``predict_chunk`` returns
    (an expert that replans from each observation replans that often; an open-loop plan is the same).
    ``steps_per_replan``: its old name, read for one release with a warning.
    """
    replan_every = renamed_value("steps_per_replan", steps_per_replan, "replan_every", replan_every)
    if name == "scripted":
        policy = get_benchmark(benchmark).expert(task)
    elif name == "mean-replay":
        if data is None:
            raise ValueError("`data` (demonstrations file) is required for the mean-replay policy")
        policy = MeanReplayPolicy(data)
    else:
        raise ValueError(f"`policy` expected 'scripted' or 'mean-replay', got {name!r}")
    if isinstance(policy, _OpenLoop) and replan_every is not None:
        policy.chunk_size = replan_every
    return policy


def same_policy(make: Callable[[], Policy], task: str) -> Policy:
    """``make()``, whatever the task: a trained policy that reads the task from ``obs["task"]``."""
    return make()


def load_policy(checkpoint: str | Path, **overrides: Any) -> Policy:
    """The policy a checkpoint folder's ``policy.json`` describes (:func:`beast.policies.checkpoint.load_policy`).

    The file names a registered factory, never code; see :mod:`beast.policies.checkpoint`.
    """
    from beast.policies.checkpoint import load_policy as load

    return load(checkpoint, **overrides)
