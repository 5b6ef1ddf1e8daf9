"""Evaluation harness: run a chunking policy on an ALOHA task and report success with its uncertainty.

A policy follows :class:`Policy`: ``reset()`` at the start of an episode and
``predict_chunk(obs) -> (T, 14)`` absolute joint positions. The harness executes
``steps_per_replan`` actions of each chunk (all of it by default), then asks again, until the
task reaches its maximum reward or 400 steps pass. Evaluation seeds start at 1000 by default,
away from the demonstration seeds (0, 1, ... in ``beast record-demos``).
"""

from __future__ import annotations

import json
import math
import multiprocessing
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch
from gym_aloha.constants import DT

from beast._io import POLICY_FILE, write_json_atomic
from beast.envs.aloha import EPISODE_STEPS, GRIPPER_JOINTS, AlohaEnv

__all__ = [
    "POLICY_FILE",
    "MeanReplayPolicy",
    "Policy",
    "ScriptedPolicy",
    "evaluate",
    "load_policy",
    "make_policy",
    "run_episodes",
    "smoothness",
    "wilson_interval",
]


@runtime_checkable
class Policy(Protocol):
    def reset(self) -> None: ...

    def predict_chunk(self, obs: dict[str, Any]) -> np.ndarray: ...


class _OpenLoop:
    """Plays a fixed (400, 14) joint trajectory chunk by chunk, advancing by what the harness executes."""

    def __init__(self, chunk_size: int, steps_per_replan: int | None) -> None:
        self.chunk_size = chunk_size
        self.advance = steps_per_replan or chunk_size
        self._plan: np.ndarray | None = None
        self._t = 0

    def reset(self) -> None:
        self._plan, self._t = None, 0

    def _make_plan(self, obs: dict[str, Any]) -> np.ndarray:
        raise NotImplementedError

    def predict_chunk(self, obs: dict[str, Any]) -> np.ndarray:
        if self._plan is None:
            self._plan = self._make_plan(obs)
        chunk = self._plan[self._t : self._t + self.chunk_size]
        if len(chunk) < self.chunk_size:  # past the script's end: hold the last pose
            chunk = np.concatenate([chunk, np.repeat(self._plan[-1:], self.chunk_size - len(chunk), 0)])
        self._t += self.advance
        return chunk


class ScriptedPolicy(_OpenLoop):
    """Oracle: the scripted demonstration for the object pose seen at reset (scores like the demos)."""

    def __init__(self, task: str, chunk_size: int = 100, steps_per_replan: int | None = None) -> None:
        super().__init__(chunk_size, steps_per_replan)
        self.task = task

    def _make_plan(self, obs: dict[str, Any]) -> np.ndarray:
        from beast.envs.scripted import scripted_joint_trajectory

        return scripted_joint_trajectory(self.task, obs["env_state"])[0]


class MeanReplayPolicy(_OpenLoop):
    """Sanity check: the mean joint trajectory of the demonstrations, ignoring the scene (scores low)."""

    def __init__(self, data: str | Path, chunk_size: int = 100, steps_per_replan: int | None = None) -> None:
        from beast.data import load_episodes

        super().__init__(chunk_size, steps_per_replan)
        episodes = load_episodes(data)
        length = min(len(e) for e in episodes)
        self.mean = np.mean([e[:length] for e in episodes], axis=0)

    def _make_plan(self, obs: dict[str, Any]) -> np.ndarray:
        return self.mean


def make_policy(name: str, task: str, steps_per_replan: int | None = None, data: str | None = None) -> Policy:
    """A named built-in policy: ``scripted`` (oracle) or ``mean-replay`` (needs ``data``)."""
    if name == "scripted":
        return ScriptedPolicy(task, steps_per_replan=steps_per_replan)
    if name == "mean-replay":
        if data is None:
            raise ValueError("`data` (demonstrations file) is required for the mean-replay policy")
        return MeanReplayPolicy(data, steps_per_replan=steps_per_replan)
    raise ValueError(f"`policy` expected 'scripted' or 'mean-replay', got {name!r}")


def load_policy(checkpoint: str | Path, **overrides: Any) -> Policy:
    """Build the policy a checkpoint folder describes in ``policy.json``.

    The file holds ``{"factory": "package.module:callable", "kwargs": {...}}``; the callable is
    called with ``kwargs`` updated by the ``overrides`` that are not ``None`` (and
    ``checkpoint_dir=<folder>`` when it takes that argument) and must return an object with
    ``reset()`` and ``predict_chunk(obs)``.
    """
    import importlib
    import inspect

    folder = Path(checkpoint)
    try:
        spec = json.loads((folder / POLICY_FILE).read_text())
        if not (isinstance(spec, dict) and isinstance(spec.get("factory"), str)):
            raise ValueError(f'expected {{"factory": "module:callable", "kwargs": {{...}}}}, got {spec!r:.80}')
        if not isinstance(spec.get("kwargs", {}), dict):
            raise ValueError(f"`kwargs` expected a JSON object, got {spec['kwargs']!r:.80}")
        module_name, _, attr = spec["factory"].partition(":")
        factory = getattr(importlib.import_module(module_name), attr)
    except (OSError, json.JSONDecodeError, KeyError, ValueError, ImportError, AttributeError) as exc:
        raise ValueError(
            f"`checkpoint` {folder} expected a readable {POLICY_FILE} naming a policy factory: {exc}"
        ) from None
    kwargs = {**spec.get("kwargs", {}), **{k: v for k, v in overrides.items() if v is not None}}
    if "checkpoint_dir" in inspect.signature(factory).parameters:
        kwargs["checkpoint_dir"] = str(folder)
    policy = factory(**kwargs)
    if not isinstance(policy, Policy):
        raise TypeError(f"{spec['factory']} returned {type(policy).__name__}, which has no reset()/predict_chunk()")
    return policy


def wilson_interval(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a success rate (95% for z = 1.96)."""
    if trials == 0:
        return 0.0, 1.0
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass
class _Job:
    make: Callable[[], Policy]
    task: str
    seed: int
    steps_per_replan: int | None
    obs: str
    image_size: tuple[int, int]
    cameras: tuple[str, ...] = ("top",)
    video: Path | None = None  # write an mp4 of the top camera here
    video_size: tuple[int, int] = (240, 320)
    instruction: str | None = None  # given to the policy as obs["task"]


def _frame(env: AlohaEnv, size: tuple[int, int]) -> np.ndarray:
    return env.physics.render(height=size[0], width=size[1], camera_id="top")


def _run_episode(job: _Job) -> dict[str, Any]:
    policy = job.make()
    env = AlohaEnv(job.task, job.obs, cameras=job.cameras, image_size=job.image_size)
    obs, _ = env.reset(seed=job.seed)
    policy.reset()
    torch.manual_seed(job.seed)  # what a sampling policy (Flow) draws: the episode's seed, with any workers
    best, t, latencies, executed, starts = 0.0, 0, [], [], []
    frames = [_frame(env, job.video_size)] if job.video else []
    while t < EPISODE_STEPS and best < env.max_reward:
        start = time.perf_counter()
        seen = obs if job.instruction is None else {**obs, "task": job.instruction}
        chunk = np.asarray(policy.predict_chunk(seen), dtype=np.float64)
        latencies.append(time.perf_counter() - start)
        if chunk.ndim != 2 or chunk.shape[1] != 14 or len(chunk) == 0:
            raise ValueError(f"`predict_chunk` expected an array of shape (T, 14), got {chunk.shape}")
        starts.append(t)
        for action in chunk[: job.steps_per_replan or len(chunk)]:
            obs, reward, terminated, truncated, _ = env.step(action)
            executed.append(action)
            best, t = max(best, reward), t + 1
            if job.video:
                frames.append(_frame(env, job.video_size))
            if terminated or truncated:
                break
    env.close()
    if job.video:
        from beast.data.video import write_video

        write_video(job.video, np.stack(frames))
    return {
        "seed": job.seed,
        "max_reward": best,
        "success": bool(best >= env.max_reward),
        "steps": t,
        "latency_ms": 1e3 * float(np.mean(latencies)),
        **smoothness(np.array(executed), starts[1:]),
    }


def smoothness(actions: np.ndarray, chunk_starts: list[int]) -> dict[str, float]:
    """Smoothness of an executed joint trajectory (grippers excluded).

    ``mean_squared_jerk``: mean of the squared third finite difference of the arm joints,
    (rad/s^3)^2 at the 50 Hz control rate. ``boundary_jump``: mean absolute change of the
    arm joints from the last action of a chunk to the first of the next, rad; ``step_change``:
    the same between consecutive actions inside chunks, for scale.
    """
    arm = [d for d in range(actions.shape[1]) if d not in GRIPPER_JOINTS] if actions.ndim == 2 else []
    if len(actions) < 4:
        return {"mean_squared_jerk": float("nan"), "boundary_jump": float("nan"), "step_change": float("nan")}
    a = actions[:, arm]
    jerk = np.diff(a, n=3, axis=0) / DT**3
    change = np.abs(np.diff(a, axis=0)).mean(1)  # change[i]: from step i to i + 1
    boundary = np.zeros(len(change), dtype=bool)
    boundary[[s - 1 for s in chunk_starts if 0 < s <= len(change)]] = True
    return {
        "mean_squared_jerk": float(np.mean(jerk**2)),
        "boundary_jump": float(change[boundary].mean()) if boundary.any() else float("nan"),
        "step_change": float(change[~boundary].mean()) if (~boundary).any() else float("nan"),
    }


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
            pool = stack.enter_context(ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")))
            results = pool.map(run, jobs)
        else:
            results = map(run, jobs)
        wins = 0
        for row in results:
            rows.append(row)
            wins += bool(row["success"])
            bar.update(len(rows), f"{wins} successes")
    return rows


def evaluate(
    make: Callable[[], Policy],
    task: str,
    *,
    episodes: int = 50,
    seed: int = 1000,
    steps_per_replan: int | None = None,
    obs: str = "state",
    image_size: tuple[int, int] = (120, 160),
    cameras: tuple[str, ...] = ("top",),
    workers: int = 1,
    out_dir: str | Path | None = None,
    videos: int = 0,
    video_size: tuple[int, int] = (240, 320),
    instruction: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run ``episodes`` episodes (seeds ``seed, seed + 1, ...``); return and optionally write ``eval.json``.

    ``make`` builds a fresh policy (in each worker process when ``workers > 1``: it must be
    picklable, e.g. a ``functools.partial``). Results do not depend on ``workers``. The first
    ``videos`` episodes are also rendered (top camera, ``video_size``) to
    ``out_dir/videos/episode_<seed>.mp4``. ``instruction``: passed in every observation as
    ``obs["task"]``, for policies trained on several instructions. ``progress``: a line per
    finished episode with the successes so far (plain lines every 10 s in a log file).
    """
    for name, value, least in (("episodes", episodes, 1), ("workers", workers, 1), ("videos", videos, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise ValueError(f"`{name}` expected an int >= {least}, got {value!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"`seed` expected an int >= 0, got {seed!r}")
    if steps_per_replan is not None and (isinstance(steps_per_replan, bool) or steps_per_replan < 1):
        raise ValueError(f"`steps_per_replan` expected an int >= 1 or None, got {steps_per_replan!r}")
    if videos and out_dir is None:
        raise ValueError("`videos` needs `out_dir` to write them to")
    jobs = [
        _Job(
            make,
            task,
            seed + i,
            steps_per_replan,
            obs,
            tuple(image_size),
            tuple(cameras),
            Path(out_dir) / "videos" / f"episode_{seed + i}.mp4" if i < videos else None,
            tuple(video_size),
            instruction,
        )
        for i in range(episodes)
    ]
    start = time.perf_counter()
    rows = run_episodes(_run_episode, jobs, workers, f"eval {task}", progress)
    wall = time.perf_counter() - start
    successes = sum(r["success"] for r in rows)
    low, high = wilson_interval(successes, len(rows))
    rewards = np.array([r["max_reward"] for r in rows])
    result = {
        "task": task,
        "episodes": len(rows),
        "success_rate": successes / max(len(rows), 1),
        "success_rate_95ci": [low, high],
        "reward_stages_reached": {str(k): float(np.mean(rewards >= k)) for k in range(1, 5)},
        "mean_max_reward": float(rewards.mean()) if len(rows) else 0.0,
        "wall_seconds": wall,
        "policy_latency_ms": float(np.mean([r["latency_ms"] for r in rows])) if rows else 0.0,
        **{k: float(np.nanmean([r[k] for r in rows])) for k in ("mean_squared_jerk", "boundary_jump", "step_change")},
        "seeds": [seed, seed + episodes - 1],
        "steps_per_replan": steps_per_replan,
        "instruction": instruction,
        "per_episode": rows,
    }
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out / "eval.json", result)
    return result
