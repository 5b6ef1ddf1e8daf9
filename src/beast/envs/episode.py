"""One episode of a policy on any registered benchmark, and the measures of an episode.

:func:`run_episode` steps a policy one action at a time: a policy that steps itself
(:class:`~beast.policies.ChunkExecutor`: ``select_action`` and ``wants_observation``) as it is,
any other :class:`~beast.envs.benchmark.Policy` (a closed-loop expert, an open-loop plan)
through :class:`_ChunkQueue` (``replan_every`` actions of each chunk). Only observations that
are read are rendered.
"""

from __future__ import annotations

import math
import multiprocessing
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from beast.envs.benchmark import Policy, get_benchmark

__all__ = ["available_cores", "run_episode", "run_episodes", "smoothness", "stepped", "wilson_interval"]


class _ChunkQueue:
    """A :class:`Policy` (chunks from ``predict_chunk``) as the episode loop steps it: one action per step.

    ``replan_every`` actions of each chunk run (default all), then the next chunk is asked for,
    from the observation after them. A policy that declares ``open_loop = True`` (a plan made
    from the episode's first observation) is given ``None`` for the later ones, which are then
    not rendered. Policies that step themselves (``select_action`` and ``wants_observation``:
    :class:`~beast.policies.ChunkExecutor`) are run as they are.
    """

    def __init__(self, policy: Policy, replan_every: int | None, action_dim: int) -> None:
        self.policy, self.steps, self.action_dim = policy, replan_every, action_dim
        self.open_loop = getattr(type(policy), "open_loop", False) is True  # declared on the class
        self.reset()

    def reset(self) -> None:
        self.policy.reset()
        self._queue: list[np.ndarray] = []
        self._t = 0
        self.request_seconds: list[float] = []
        self.switch_steps: list[int] = []

    def select_action(self, obs: dict[str, Any]) -> np.ndarray:
        if not self._queue:
            start = time.perf_counter()
            chunk = np.asarray(self.policy.predict_chunk(None if self.open_loop and self._t else obs), dtype=np.float64)
            self.request_seconds.append(time.perf_counter() - start)
            if chunk.ndim != 2 or chunk.shape[1] != self.action_dim or len(chunk) == 0:
                raise ValueError(
                    f"`predict_chunk` expected an array of shape (T, {self.action_dim}), got {chunk.shape}"
                )
            if self._t:
                self.switch_steps.append(self._t)
            self._queue = list(chunk[: self.steps or len(chunk)])[::-1]
        self._t += 1
        return self._queue.pop()

    def wants_observation(self) -> bool:
        return not self._queue and not (self.open_loop and self._t)


def stepped(policy: Policy, replan_every: int | None, action_dim: int) -> Any:
    """``policy`` as the episode loop runs it: itself when it steps itself, else in a :class:`_ChunkQueue`."""
    if callable(getattr(policy, "select_action", None)) and callable(getattr(policy, "wants_observation", None)):
        own = getattr(policy, "replan_every", None)
        if replan_every is not None and own is not None and own != replan_every:
            raise ValueError(f"`replan_every` {replan_every} differs from the policy's own replan_every = "
                             f"{own}: give it to the policy (beast eval --replan-every does)")  # fmt: skip
        return policy
    return _ChunkQueue(policy, replan_every, action_dim)


def wilson_interval(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a success rate (95% for z = 1.96)."""
    if trials == 0:
        return 0.0, 1.0
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)
    # The interval contains p; rounding alone must not put an end on the wrong side of it (100 of 100: 1 - 1e-16).
    return min(p, max(0.0, centre - half)), max(p, min(1.0, centre + half))


def smoothness(
    actions: np.ndarray, chunk_starts: Sequence[int], control_hz: float, gripper_dims: Sequence[int] = ()
) -> dict[str, float]:
    """Smoothness of an executed action sequence (S, D), gripper DoFs excluded.

    ``mean_squared_jerk``: mean of the squared third finite difference, (units/s^3)^2 at
    ``control_hz``. ``boundary_jump``: mean absolute change from the last action of a chunk to the
    first of the next, raw units; ``step_change``: the same between consecutive actions inside
    chunks, for scale.
    """
    nan = {"mean_squared_jerk": math.nan, "boundary_jump": math.nan, "step_change": math.nan}
    if actions.ndim != 2 or len(actions) < 4:
        return nan
    keep = [d for d in range(actions.shape[1]) if d not in gripper_dims]
    a = actions[:, keep]
    jerk = np.diff(a, n=3, axis=0) * control_hz**3
    change = np.abs(np.diff(a, axis=0)).mean(1)  # change[i]: from step i to i + 1
    boundary = np.zeros(len(change), dtype=bool)
    boundary[[s - 1 for s in chunk_starts if 0 < s <= len(change)]] = True
    return {
        "mean_squared_jerk": float(np.mean(jerk**2)),
        "boundary_jump": float(change[boundary].mean()) if boundary.any() else math.nan,
        "step_change": float(change[~boundary].mean()) if (~boundary).any() else math.nan,
    }


@dataclass
class _Episode:
    """One episode to run (picklable, for worker processes)."""

    benchmark: str
    make: Callable[[str], Policy]
    task: str
    seed: int
    replan_every: int | None
    obs: str
    cameras: tuple[str, ...] | None
    image_size: tuple[int, int] | None
    instruction: str | None
    video: Path | None = None
    video_size: tuple[int, int] = (240, 320)


# One environment and one policy per (task, options) in each process, reused episode after episode:
# a fresh LIBERO environment costs about 3 s, a policy read from its checkpoint again each episode
# more. Every episode starts from ``env.reset(seed=...)`` and ``policy.reset()``, which set all of
# their state (tested: an evaluation's results are the same with fresh objects, reused ones and any
# number of workers).
_REUSED: dict[str, Any] = {"env_key": None, "env": None, "policy_key": None, "policy": None}


def _pickled(value: Any) -> bytes | None:
    import pickle

    try:
        return pickle.dumps(value)
    except Exception:  # an unpicklable factory (a lambda in the serial case): never reused
        return None


def _env_for(job: _Episode, bench: Any) -> Any:
    key = (job.benchmark, job.task, job.obs, job.cameras, job.image_size)
    if _REUSED["env_key"] != key or _REUSED["env"] is None:
        close_reused()
        _REUSED["env"] = bench.make_env(job.task, obs=job.obs, cameras=job.cameras, image_size=job.image_size)
        _REUSED["env_key"] = key
    return _REUSED["env"]


def _policy_for(job: _Episode, bench: Any) -> Any:
    made = _pickled(job.make)
    key = None if made is None else (made, job.task, job.replan_every)
    if key is None or _REUSED["policy_key"] != key:
        _REUSED["policy"] = stepped(job.make(job.task), job.replan_every, bench.action_dim)
        _REUSED["policy_key"] = key
    return _REUSED["policy"]


def close_reused() -> None:
    """Close the environment kept for the next episode (an evaluation calls it when it ends)."""
    env, _REUSED["env"], _REUSED["env_key"] = _REUSED["env"], None, None
    _REUSED["policy"], _REUSED["policy_key"] = None, None
    if env is not None:
        env.close()


def run_episode(job: _Episode) -> dict[str, Any]:
    """Run one episode; return its seed, task, success, best reward, steps, latency and smoothness.

    The process's environment and policy for the same task and options are reused (reset).
    """
    import torch

    bench = get_benchmark(job.benchmark)
    policy = _policy_for(job, bench)
    env = _env_for(job, bench)
    try:
        obs = env.reset(seed=job.seed)
        policy.reset()
        torch.manual_seed(job.seed)  # what a sampling policy (Flow) draws: the episode's seed, with any workers
        best, t, done, executed = -math.inf, 0, False, []
        frames = [env.video_frame(job.video_size)] if job.video else []
        while t < bench.episode_steps and best < env.max_reward and not done:
            seen = obs if job.instruction is None else {**obs, "task": job.instruction}
            action = np.asarray(policy.select_action(seen), dtype=np.float64)
            obs, reward, done = env.step(action, render=policy.wants_observation())  # only what is read is rendered
            executed.append(action)
            best, t = max(best, reward), t + 1
            if job.video:
                frames.append(env.video_frame(job.video_size))
        latencies, starts = list(policy.request_seconds), [0, *policy.switch_steps]
        max_reward = env.max_reward
    except BaseException:
        close_reused()  # an environment left in the middle of an episode is not reused
        raise
    if job.video:
        from beast.data.video import write_video

        write_video(job.video, np.stack(frames))
    return {
        "task": job.task,
        "seed": job.seed,
        "max_reward": float(max(best, 0.0)),
        "success": bool(best >= max_reward),
        "steps": t,
        "latency_ms": 1e3 * float(np.mean(latencies)) if latencies else math.nan,
        **smoothness(np.array(executed), starts[1:], bench.control_hz, bench.action_space.gripper_dims),
    }


# torch threads of every episode, serial or in a worker: the same count for any number of workers, so
# the policies' matrix products round alike and the results do not depend on ``workers`` (a product
# split over two threads sums in another order). One: the cores go to the workers.
EPISODE_THREADS = 1


def _episode_threads() -> None:
    import torch

    torch.set_num_threads(EPISODE_THREADS)


def available_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _chunksize(jobs: list[Any], workers: int) -> int:
    """Jobs handed to a worker at a time: a task's episodes split evenly, at most a few per worker."""
    per_task = max(1, len(jobs) // max(1, len({getattr(j, "task", None) for j in jobs})))
    return max(1, min(per_task, math.ceil(len(jobs) / (4 * workers))))


def run_episodes(
    run: Callable[[Any], dict[str, Any]], jobs: list[Any], workers: int, description: str, progress: bool = True
) -> list[dict[str, Any]]:
    """``run(job)`` for every job, in order, here or in ``workers`` fresh processes, showing progress.

    Every result is a dict with a ``"success"`` entry; the progress line counts them.
    """
    from beast._progress import JobProgress

    rows: list[dict[str, Any]] = []
    with JobProgress(description, len(jobs), enabled=progress) as bar, ExitStack() as stack:
        if workers > 1:
            # Fresh interpreters: forking a process whose torch/OpenMP threads have run can deadlock.
            spawn = multiprocessing.get_context("spawn")
            pool = stack.enter_context(ProcessPoolExecutor(workers, mp_context=spawn, initializer=_episode_threads))
            # Jobs in runs of one task per worker, so each worker keeps its environment between episodes.
            results = pool.map(run, jobs, chunksize=_chunksize(jobs, workers))
        else:
            import torch

            stack.callback(torch.set_num_threads, torch.get_num_threads())
            stack.callback(close_reused)
            _episode_threads()
            results = map(run, jobs)
        wins = 0
        for row in results:
            rows.append(row)
            wins += bool(row["success"])
            bar.update(len(rows), f"{wins} successes")
    return rows
