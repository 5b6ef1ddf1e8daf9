"""One interface for simulated benchmarks: tasks, environments, experts, and one episode loop, evaluation and recorder.

A benchmark (ALOHA, Meta-World, or one of yours) is a :class:`Benchmark` subclass in one module,
made known with one :func:`register_benchmark` line. Everything else here works for every
registered benchmark alike:

* names: ``"<benchmark>/<task>"`` or ``"<benchmark>/<suite>"`` (``aloha/transfer_cube``,
  ``metaworld/pick-place-v3``, ``metaworld/mt10``), plus the aliases a registration declares
  (``transfer_cube``, ``metaworld-mt10``); :func:`resolve` turns a name into the benchmark and
  its tasks;
* :func:`run_episode`: one episode of a chunking policy (:class:`Policy`), executing
  ``steps_per_replan`` actions of each chunk, until success or the episode's step limit;
* :func:`evaluate`: many episodes of many tasks, here or in worker processes, with success per
  task and its 95 % Wilson interval, the benchmark's groups, reward stages, smoothness and
  latency, ``eval.json`` and ``eval.png``, and videos of the first episodes;
* :func:`record_demonstrations`: successful expert episodes into one ACT-layout HDF5 file
  that carries the benchmark's :class:`~beast.action_space.ActionSpace`.

docs/architecture.md shows a whole benchmark written in a few lines, recorded, trained and
evaluated.
"""

from __future__ import annotations

import importlib
import importlib.metadata as md
import inspect
import math
import multiprocessing
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from beast._config import check_arg
from beast._io import exclusive_output, overwrite_hint
from beast.action_space import ActionSpace

__all__ = [
    "Benchmark",
    "BenchmarkEnv",
    "MeanReplayPolicy",
    "Policy",
    "benchmark_names",
    "builtin_policy",
    "evaluate",
    "get_benchmark",
    "load_policy",
    "record_demonstrations",
    "register_benchmark",
    "resolve",
    "run_episode",
    "run_episodes",
    "same_policy",
    "smoothness",
    "wilson_interval",
]


@runtime_checkable
class Policy(Protocol):
    """What the episode loop runs: ``reset()`` per episode, ``predict_chunk(obs) -> (n, D)`` raw actions."""

    def reset(self) -> None: ...

    def predict_chunk(self, obs: dict[str, Any]) -> np.ndarray: ...


class BenchmarkEnv(Protocol):
    """One task's environment as the episode loop drives it.

    ``reset(seed=...)`` returns the first observation (a dict with ``qpos`` and ``env_state`` or
    ``images[camera]``); ``step(action, render=...)`` returns ``(obs, reward, done)``: ``done`` at
    a termination or time limit of the environment's own; the episode is solved once ``reward``
    reaches :attr:`max_reward` (ALOHA's reward stages: 4; success-only benchmarks: 1). With
    ``render=False`` the observation may leave out camera images (nobody reads them).
    ``video_frame((H, W))`` is an RGB frame for videos.
    """

    max_reward: float

    def reset(self, *, seed: int) -> dict[str, Any]: ...

    def step(self, action: np.ndarray, *, render: bool = True) -> tuple[dict[str, Any], float, bool]: ...

    def video_frame(self, size: tuple[int, int]) -> np.ndarray: ...

    def close(self) -> None: ...


class Benchmark(ABC):
    """A family of simulated tasks with one action space, its suites, experts and recording.

    Subclasses set the class attributes and implement :meth:`make_env` and :meth:`expert`;
    :meth:`demonstration` records one expert episode (by default the expert closed loop in
    :meth:`make_env`'s environment) and :meth:`instruction` gives a task's language.

    Attributes
    ----------
    name : str
        The prefix of its names (``"aloha"``).
    action_space : ActionSpace
        What its actions are; stored with every recording.
    action_dim : int
    control_hz : float
        Actions per second.
    episode_steps : int
        The step limit of an evaluation episode.
    tasks : tuple of str
    suites : dict of str to tuple of str
        Named sets of tasks (``{"mt10": (...)}``); evaluating a suite reports each task and the mean.
    groups : dict of str to tuple of str
        Sets of tasks whose mean success :func:`evaluate` reports (difficulty groups).
    cameras : tuple of str
        Default cameras with ``obs="pixels"``.
    image_size : (int, int)
        Default (H, W) of recorded camera images.
    reward_stages : int
        The environment's reward stages (its ``max_reward``; 1 for success only).
    takes_noise : bool
        Whether :meth:`demonstration` takes a ``noise`` amplitude (ALOHA's waypoint noise).
    instructs : bool
        Whether evaluation tells every observation its task's instruction (``obs["task"]``): for
        multi-task benchmarks whose policies are language-conditioned.
    """

    name: ClassVar[str]
    action_space: ClassVar[ActionSpace]
    action_dim: ClassVar[int]
    control_hz: ClassVar[float]
    episode_steps: ClassVar[int]
    tasks: ClassVar[tuple[str, ...]]
    suites: ClassVar[Mapping[str, tuple[str, ...]]] = {}
    groups: ClassVar[Mapping[str, tuple[str, ...]]] = {}
    cameras: ClassVar[tuple[str, ...]] = ()
    image_size: ClassVar[tuple[int, int]] = (128, 128)
    instructs: ClassVar[bool] = False
    reward_stages: ClassVar[int] = 1
    takes_noise: ClassVar[bool] = False

    @abstractmethod
    def make_env(
        self,
        task: str,
        *,
        obs: str = "state",
        cameras: Sequence[str] | None = None,
        image_size: tuple[int, int] | None = None,
    ) -> BenchmarkEnv:
        """The environment of ``task`` (see :class:`BenchmarkEnv`); ``None``: the benchmark's defaults."""

    @abstractmethod
    def expert(self, task: str) -> Policy:
        """The scripted expert of ``task`` (the oracle of ``beast eval --policy scripted``)."""

    def instruction(self, task: str) -> str | None:
        """The language instruction of ``task`` (``None``: it has none)."""
        return None

    def demonstration(self, env: BenchmarkEnv, task: str, seed: int, *, noise: float = 0.0) -> dict[str, Any] | None:
        """One expert episode from the scene of ``seed``, up to its success; ``None`` when the expert fails.

        Returns ``action`` (S, D), ``qpos`` (S, J), ``env_state`` (S, E), ``images`` ({camera:
        (S, H, W, 3)}) with the observation before each action, and ``task`` (the instruction).
        The default runs :meth:`expert` closed loop in ``env``; ``noise`` is for benchmarks whose
        scripts take it.
        """
        policy = self.expert(task)
        policy.reset()
        obs = env.reset(seed=seed)
        rows: dict[str, list] = {"action": [], "qpos": [], "env_state": []}
        frames: dict[str, list] = {}
        solved = False
        for _ in range(self.episode_steps):
            action = np.asarray(policy.predict_chunk(obs), dtype=np.float64)[0]
            rows["action"].append(action)
            rows["qpos"].append(obs["qpos"])
            rows["env_state"].append(obs["env_state"])
            for camera, frame in obs.get("images", {}).items():
                frames.setdefault(camera, []).append(frame)
            obs, reward, done = env.step(action)
            solved = reward >= env.max_reward
            if solved or done:
                break
        if not solved:
            return None
        episode = {k: np.stack(v) for k, v in rows.items()}
        episode["images"] = {c: np.stack(f) for c, f in frames.items()}
        episode["task"] = self.instruction(task)
        return episode

    def versions(self) -> dict[str, str]:
        """Package versions recorded with demonstrations (``{"mujoco": "3.3.0", ...}``)."""
        return {}

    def check_task(self, task: str) -> str:
        """``task`` if it is one of :attr:`tasks`; else a ``ValueError`` listing them."""
        if task not in self.tasks:
            shown = sorted(self.tasks)
            more = f", ... ({len(shown)} tasks)" if len(shown) > 12 else ""
            raise ValueError(f"`task` expected a {self.name} task ({', '.join(shown[:12])}{more}), got {task!r}")
        return task


# ---------------------------------------------------------------- registry
_REGISTRY: dict[str, Benchmark | str] = {}
_ALIASES: dict[str, str] = {}


def register_benchmark(name: str, benchmark: Benchmark | str, *, aliases: Mapping[str, str] | None = None) -> None:
    """Make a benchmark known by ``name``: an instance, or ``"module:attribute"`` imported on first use.

    ``aliases`` maps other names to full names (``{"transfer_cube": "aloha/transfer_cube"}``).
    Registering a name again replaces it.
    """
    if not isinstance(name, str) or not name or "/" in name:
        raise ValueError(f"`name` expected a non-empty name without '/', got {name!r}")
    if not isinstance(benchmark, (Benchmark, str)):
        raise TypeError(f"`benchmark` expected a Benchmark or 'module:attribute', got {type(benchmark).__name__}")
    _REGISTRY[name] = benchmark
    for alias, full in (aliases or {}).items():
        if not full.startswith(f"{name}/"):
            raise ValueError(f"`aliases` expected full names '{name}/...', got {alias!r}: {full!r}")
        _ALIASES[alias] = full


def benchmark_names() -> list[str]:
    """The registered benchmarks, sorted."""
    return sorted(_REGISTRY)


def get_benchmark(name: str) -> Benchmark:
    """The registered benchmark ``name`` (imported on first use)."""
    if name not in _REGISTRY:
        raise ValueError(f"`benchmark` expected one of {benchmark_names()}, got {name!r}")
    entry = _REGISTRY[name]
    if isinstance(entry, str):
        module, _, attr = entry.partition(":")
        entry = getattr(importlib.import_module(module), attr)
        if inspect.isclass(entry):
            entry = entry()
        _REGISTRY[name] = entry
    return entry


def resolve(name: str) -> tuple[Benchmark, tuple[str, ...], bool]:
    """The benchmark, tasks and whether it is a suite, of ``"<benchmark>/<task or suite>"`` or an alias.

    ``resolve("aloha/transfer_cube")`` is ``(ALOHA, ("transfer_cube",), False)``;
    ``resolve("metaworld-mt10")`` is ``(Meta-World, the ten MT10 tasks, True)``.
    """
    if not isinstance(name, str):
        raise TypeError(f"`task` expected a string such as 'aloha/transfer_cube', got {type(name).__name__}")
    full = _ALIASES.get(name, name)
    prefix, _, rest = full.partition("/")
    if prefix not in _REGISTRY or not rest:
        known = ", ".join(f"{b}/..." for b in benchmark_names())
        raise ValueError(f"`task` expected '<benchmark>/<task or suite>' ({known}) or an alias, got {name!r}")
    bench = get_benchmark(prefix)
    if rest in bench.suites:
        return bench, tuple(bench.suites[rest]), True
    if rest in bench.groups:
        return bench, tuple(bench.groups[rest]), True
    if rest in bench.tasks:
        return bench, (rest,), False
    suites = sorted({*bench.suites, *bench.groups})
    raise ValueError(
        f"`task` expected a {prefix} task or suite ({', '.join(suites) or 'no suites'}; tasks: "
        f"{', '.join(sorted(bench.tasks)[:8])}{', ...' if len(bench.tasks) > 8 else ''}), got {rest!r}"
    )


# ---------------------------------------------------------------- policies the harness builds
class _OpenLoop:
    """Plays a fixed (S, D) plan made from the first observation: one action per step, past its end its last.

    ``select_action(obs)`` serves the next action (what the episode loop calls); ``predict_chunk(obs)``
    the next ``steps_per_replan`` (default ``chunk_size``) of them, for callers of the ``Policy``
    protocol. Either way the plan advances by what was returned.
    """

    def __init__(self, chunk_size: int, steps_per_replan: int | None = None) -> None:
        self.chunk_size = steps_per_replan or chunk_size
        self.reset()

    def reset(self) -> None:
        self._plan: np.ndarray | None = None
        self._t = 0
        self.request_seconds: list[float] = []
        self.switch_steps: list[int] = []

    def _make_plan(self, obs: dict[str, Any]) -> np.ndarray:
        raise NotImplementedError

    def _next(self, obs: dict[str, Any], n: int) -> np.ndarray:
        if self._plan is None:
            start = time.perf_counter()
            self._plan = self._make_plan(obs)
            self.request_seconds.append(time.perf_counter() - start)
        chunk = self._plan[self._t : self._t + n]
        if len(chunk) < n:  # past the plan's end: hold its last action
            chunk = np.concatenate([chunk, np.repeat(self._plan[-1:], n - len(chunk), 0)])
        self._t += n
        return chunk

    def predict_chunk(self, obs: dict[str, Any]) -> np.ndarray:
        return self._next(obs, self.chunk_size)

    def select_action(self, obs: dict[str, Any]) -> np.ndarray:
        return self._next(obs, 1)[0]

    def wants_observation(self) -> bool:
        """Whether the next call reads its observation: only the first of an episode (the plan is fixed then)."""
        return self._plan is None


class MeanReplayPolicy(_OpenLoop):
    """Sanity check: the mean action sequence of the demonstrations, ignoring the scene (scores low)."""

    def __init__(self, data: str | Path, chunk_size: int = 100, steps_per_replan: int | None = None) -> None:
        from beast.data import load_episodes

        super().__init__(chunk_size, steps_per_replan)
        episodes = load_episodes(data)
        length = min(len(e) for e in episodes)
        self.mean = np.mean([e[:length] for e in episodes], axis=0)

    def _make_plan(self, obs: dict[str, Any]) -> np.ndarray:
        return self.mean


def builtin_policy(
    name: str, task: str, benchmark: str, data: str | None = None, steps_per_replan: int | None = None
) -> Policy:
    """A built-in policy for ``task`` of ``benchmark``: ``scripted`` (its expert) or ``mean-replay`` (of ``data``).

    ``steps_per_replan``: how many actions of each chunk the policy's ``predict_chunk`` returns
    (an expert that replans from each observation replans that often; an open-loop plan is the same).
    """
    if name == "scripted":
        policy = get_benchmark(benchmark).expert(task)
    elif name == "mean-replay":
        if data is None:
            raise ValueError("`data` (demonstrations file) is required for the mean-replay policy")
        policy = MeanReplayPolicy(data)
    else:
        raise ValueError(f"`policy` expected 'scripted' or 'mean-replay', got {name!r}")
    if isinstance(policy, _OpenLoop) and steps_per_replan is not None:
        policy.chunk_size = steps_per_replan
    return policy


class _ChunkQueue:
    """A :class:`Policy` (chunks from ``predict_chunk``) as the episode loop steps it: one action per step.

    ``steps_per_replan`` actions of each chunk run (default all), then the next chunk is asked for,
    from the observation after them. Policies that step themselves (``select_action`` and
    ``wants_observation``: :class:`~beast.policies.ChunkExecutor`, open-loop plans) are run as they are.
    """

    def __init__(self, policy: Policy, steps_per_replan: int | None, action_dim: int) -> None:
        self.policy, self.steps, self.action_dim = policy, steps_per_replan, action_dim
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
            chunk = np.asarray(self.policy.predict_chunk(obs), dtype=np.float64)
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
        return not self._queue


def stepped(policy: Policy, steps_per_replan: int | None, action_dim: int) -> Any:
    """``policy`` as the episode loop runs it: itself when it steps itself, else in a :class:`_ChunkQueue`."""
    if callable(getattr(policy, "select_action", None)) and callable(getattr(policy, "wants_observation", None)):
        own = getattr(policy, "replan_every", None)
        if steps_per_replan is not None and own is not None and own != steps_per_replan:
            raise ValueError(f"`steps_per_replan` {steps_per_replan} differs from the policy's own replan_every = "
                             f"{own}: give it to the policy (beast eval --steps-per-replan does)")  # fmt: skip
        return policy
    return _ChunkQueue(policy, steps_per_replan, action_dim)


def same_policy(make: Callable[[], Policy], task: str) -> Policy:
    """``make()``, whatever the task: a trained policy that reads the task from ``obs["task"]``."""
    return make()


def load_policy(checkpoint: str | Path, **overrides: Any) -> Policy:
    """The policy a checkpoint folder's ``policy.json`` describes (:func:`beast.policies.checkpoint.load_policy`).

    The file names a registered factory, never code; see :mod:`beast.policies.checkpoint`.
    """
    from beast.policies.checkpoint import load_policy as load

    return load(checkpoint, **overrides)


# ---------------------------------------------------------------- the episode loop
def wilson_interval(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a success rate (95% for z = 1.96)."""
    if trials == 0:
        return 0.0, 1.0
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)
    return max(0.0, centre - half), min(1.0, centre + half)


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
    steps_per_replan: int | None
    obs: str
    cameras: tuple[str, ...] | None
    image_size: tuple[int, int] | None
    instruction: str | None
    video: Path | None = None
    video_size: tuple[int, int] = (240, 320)


def run_episode(job: _Episode) -> dict[str, Any]:
    """Run one episode; return its seed, task, success, best reward, steps, latency and smoothness."""
    import torch

    bench = get_benchmark(job.benchmark)
    policy = stepped(job.make(job.task), job.steps_per_replan, bench.action_dim)
    env = bench.make_env(job.task, obs=job.obs, cameras=job.cameras, image_size=job.image_size)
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
    finally:
        env.close()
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
    make: Callable[[str], Policy],
    task: str | Sequence[str],
    *,
    benchmark: str | None = None,
    episodes: int = 50,
    seed: int = 1000,
    steps_per_replan: int | None = None,
    obs: str = "state",
    cameras: Sequence[str] | None = None,
    image_size: tuple[int, int] | None = None,
    workers: int = 1,
    out_dir: str | Path | None = None,
    videos: int = 0,
    video_size: tuple[int, int] = (240, 320),
    instruction: str | None = None,
    progress: bool = True,
    protocol: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run ``episodes`` episodes of every task (seeds ``seed, seed + 1, ...``); return and optionally write the result.

    Parameters
    ----------
    make : callable
        ``make(task)`` builds a fresh policy for a task (in each worker process when ``workers > 1``:
        it must be picklable, e.g. a ``functools.partial``). Results do not depend on ``workers``.
    task : str or sequence of str
        A name :func:`resolve` knows (a task or a suite), or the tasks of ``benchmark``.
    steps_per_replan : int, optional
        Actions executed of each chunk (default: all of it).
    obs, cameras, image_size
        What the environment observes (``None``: the benchmark's defaults).
    out_dir : path, optional
        Writes ``eval.json``, ``eval.png`` (with matplotlib, extra ``[plot]``) and the first ``videos`` episodes as
        ``videos/<task>_<seed>.mp4`` (``episode_<seed>.mp4`` for one task).
    instruction : str, optional
        Given in every observation as ``obs["task"]`` (default: each task's own instruction where
        the benchmark :attr:`~Benchmark.instructs`, else none).
    progress : bool
        A line per finished episode with the successes so far (plain lines every 10 s in a log file).
    protocol : dict, optional
        How the policy was run (``inference_delay``, ``strategy``, ...), recorded in the result as given.

    Returns
    -------
    dict
        ``per_task`` (success rate, 95 % Wilson interval, mean steps), ``groups`` (the mean success
        of the benchmark's groups that ran), ``average`` (the mean over tasks), the success rate
        over all episodes with its interval, ``reward_stages_reached``, smoothness and latency
        means, and every episode; ``task`` when one task ran.
    """
    if isinstance(task, str):
        if benchmark is not None:
            bench, tasks = get_benchmark(benchmark), (get_benchmark(benchmark).check_task(task),)
        else:
            bench, tasks, _ = resolve(task)
    else:
        if benchmark is None:
            raise ValueError("`benchmark` is required with a list of tasks")
        bench = get_benchmark(benchmark)
        tasks = tuple(bench.check_task(t) for t in task)
        if not tasks or len(set(tasks)) != len(tasks):
            raise ValueError(f"`task` expected distinct {bench.name} tasks, got {list(task)!r}")
    for name, value, least in (("episodes", episodes, 1), ("workers", workers, 1), ("videos", videos, 0)):
        check_arg(name, value, int, ge=least)
    check_arg("seed", seed, int, ge=0)
    if steps_per_replan is not None:
        check_arg("steps_per_replan", steps_per_replan, int, ge=1)
    if videos and out_dir is None:
        raise ValueError("`videos` needs `out_dir` to write them to")
    bench.make_env(tasks[0], obs=obs, cameras=cameras, image_size=image_size).close()  # bad options fail here
    cams = None if cameras is None else tuple(cameras)
    size = None if image_size is None else tuple(image_size)
    jobs = []
    for t in tasks:
        for i in range(episodes):
            video = None
            if i < videos:  # the first `videos` episodes of every task
                name = f"episode_{seed + i}.mp4" if len(tasks) == 1 else f"{t}_{seed + i}.mp4"
                video = Path(out_dir) / "videos" / name
            said = instruction if instruction is not None or not bench.instructs else bench.instruction(t)
            jobs.append(_Episode(bench.name, make, t, seed + i, steps_per_replan, obs, cams, size, said, video,
                                 tuple(video_size)))  # fmt: skip
    start = time.perf_counter()
    label = tasks[0] if len(tasks) == 1 else f"{len(tasks)} {bench.name} tasks"
    rows = run_episodes(run_episode, jobs, workers, f"eval {label}", progress)
    result = summarise(rows, bench, tasks, episodes, seed, steps_per_replan)
    result.update(wall_seconds=time.perf_counter() - start, instruction=instruction)
    if protocol is not None:
        result["protocol"] = dict(protocol)
    if out_dir is not None:
        from beast._io import write_json_atomic

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out / "eval.json", result)
        _plot(result, out / "eval.png")
    return result


def summarise(
    rows: list[dict[str, Any]],
    bench: Benchmark,
    tasks: Sequence[str],
    episodes: int,
    seed: int,
    steps_per_replan: int | None,
) -> dict[str, Any]:
    """The result :func:`evaluate` returns, from its episodes' rows."""
    per_task = {}
    for t in tasks:
        mine = [r for r in rows if r["task"] == t]
        wins = sum(r["success"] for r in mine)
        per_task[t] = {"success_rate": wins / len(mine), "success_rate_95ci": list(wilson_interval(wins, len(mine))),
                       "mean_steps": float(np.mean([r["steps"] for r in mine]))}  # fmt: skip
    groups = {
        g: float(np.mean([per_task[t]["success_rate"] for t in members if t in per_task]))
        for g, members in bench.groups.items()
        if any(t in per_task for t in members)
    }
    wins = sum(r["success"] for r in rows)
    rewards = np.array([r["max_reward"] for r in rows])
    result: dict[str, Any] = {"benchmark": bench.name}
    if len(tasks) == 1:
        result["task"] = tasks[0]
    smooth = ("mean_squared_jerk", "boundary_jump", "step_change")
    result.update(
        tasks=list(tasks),
        episodes=len(rows),
        episodes_per_task=episodes,
        success_rate=wins / len(rows),
        success_rate_95ci=list(wilson_interval(wins, len(rows))),
        average=float(np.mean([v["success_rate"] for v in per_task.values()])),
        groups=groups,
        per_task=per_task,
        reward_stages_reached={str(k): float(np.mean(rewards >= k)) for k in range(1, bench.reward_stages + 1)},
        mean_max_reward=float(rewards.mean()),
        policy_latency_ms=float(np.mean([r["latency_ms"] for r in rows])),
        **{k: _nanmean([r[k] for r in rows]) for k in smooth},
        seeds=[seed, seed + episodes - 1],
        steps_per_replan=steps_per_replan,
        per_episode=rows,
    )
    return result


def _nanmean(values: list[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else math.nan


def _plot(result: dict[str, Any], path: Path) -> bool:
    """``eval.png``: success per task with its interval; ``False`` (nothing written) without matplotlib."""
    from beast._plotting import pyplot
    from beast.errors import MissingDependencyError

    try:
        plt = pyplot("the evaluation plot")
    except MissingDependencyError:
        return False
    names = result["tasks"]
    rates = [100 * result["per_task"][t]["success_rate"] for t in names]
    low = [100 * result["per_task"][t]["success_rate_95ci"][0] for t in names]
    high = [100 * result["per_task"][t]["success_rate_95ci"][1] for t in names]
    fig, ax = plt.subplots(figsize=(max(4, 0.28 * len(names) + 2), 4))
    ax.bar(range(len(names)), rates, yerr=[np.subtract(rates, low), np.subtract(high, rates)], capsize=2)
    ax.set_xticks(range(len(names)), names, rotation=90 if len(names) > 3 else 0, fontsize=7)
    ax.set_ylim(0, 105)
    ax.set_ylabel("success (%), 95 % Wilson interval")
    title = f"{result['benchmark']}, {result['episodes_per_task']} episodes per task"
    ax.set_title(f"{title}: average {100 * result['average']:.1f} %")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


# ---------------------------------------------------------------- recording
def record_demonstrations(
    benchmark: str | Benchmark,
    tasks: Sequence[str],
    episodes: int,
    out: str | Path,
    *,
    obs: str = "state",
    cameras: Sequence[str] | None = None,
    image_size: tuple[int, int] | None = None,
    seed: int = 0,
    noise: float = 0.0,
    progress: bool = True,
    overwrite: bool = True,
    name: str = "out",
) -> dict[str, dict[str, int]]:
    """``episodes`` successful expert episodes per task into one ACT-layout HDF5 file, each with its instruction.

    Attempt ``k`` of a task uses seed ``seed + k``; failures are discarded and counted, at most
    ``2 * episodes + 10`` attempts per task. One environment per task serves all its attempts.
    The file's attributes hold the tasks, fps, observation kind, kept seeds, attempts, package
    versions and the benchmark's action space (``action_space``, read back by
    :func:`~beast.data.read_action_space`). Written atomically, and locked while it is recorded
    (:func:`~beast._io.exclusive_output`: a second recorder of the same file is refused, naming
    the first's pid); ``overwrite=False`` refuses an existing file. Returns ``{task: {"kept": n,
    "attempts": m}}``.
    """

    bench = get_benchmark(benchmark) if isinstance(benchmark, str) else benchmark
    names = [bench.check_task(t) for t in tasks]
    if not names or len(set(names)) != len(names):
        raise ValueError(f"`tasks` expected distinct {bench.name} tasks, got {list(tasks)!r}")
    check_arg("episodes", episodes, int, ge=1)
    check_arg("seed", seed, int, ge=0, lt=2**31 - 3 * episodes - 10)  # every attempt's seed below 2**31
    check_arg("noise", noise, float, ge=0)
    if noise and not bench.takes_noise:
        raise ValueError(f"`noise` applies to benchmarks with noisy scripts (ALOHA); {bench.name} takes none")
    bench.make_env(names[0], obs=obs, cameras=cameras, image_size=image_size).close()  # bad options fail here
    with exclusive_output(out, name=name):
        if not overwrite and Path(out).exists():
            raise ValueError(f"`{name}` {out} already exists; choose another file or pass {overwrite_hint(name)}")
        return _record(bench, names, episodes, out, obs, cameras, image_size, seed, noise, progress)


def _record(
    bench: Benchmark,
    names: list[str],
    episodes: int,
    out: str | Path,
    obs: str,
    cameras: Sequence[str] | None,
    image_size: tuple[int, int] | None,
    seed: int,
    noise: float,
    progress: bool,
) -> dict[str, dict[str, int]]:
    from beast._progress import JobProgress
    from beast.data.hdf5 import ACTION_SPACE_ATTR, write_episodes

    kept, counts, seeds = [], {}, []
    label = names[0] if len(names) == 1 else f"{len(names)} {bench.name} tasks"
    with JobProgress(f"recording {label}", episodes * len(names), enabled=progress) as bar:
        for task in names:
            ok = attempts = 0
            env = bench.make_env(task, obs=obs, cameras=cameras, image_size=image_size)
            try:
                while ok < episodes and attempts < 2 * episodes + 10:
                    episode = bench.demonstration(env, task, seed + attempts, noise=noise)
                    if episode is not None:
                        kept.append(episode)
                        seeds.append(seed + attempts)
                        ok += 1
                        bar.update(len(kept), f"{task}: {ok}/{attempts + 1}")
                    attempts += 1
            finally:
                env.close()
            counts[task] = {"kept": ok, "attempts": attempts}
    versions = {f"version_{p}": v for p, v in {**bench.versions(), "beast-tokenizer": _version()}.items()}
    attrs: dict[str, Any] = dict(task=",".join(names), fps=bench.control_hz, obs=obs, seeds=np.array(seeds))
    attrs.update(benchmark=bench.name, attempts=sum(c["attempts"] for c in counts.values()), **versions)
    if noise:
        attrs["noise"] = noise
    if len(names) == 1 and bench.instruction(names[0]):
        attrs["instruction"] = bench.instruction(names[0])
    attrs[ACTION_SPACE_ATTR] = bench.action_space.to_json()
    if kept:
        write_episodes(out, kept, attrs)
    return counts


def _version() -> str:
    try:
        return md.version("beast-tokenizer")
    except md.PackageNotFoundError:
        return "unknown"


register_benchmark(
    "aloha",
    "beast.envs.aloha_benchmark:AlohaBenchmark",
    aliases={t: f"aloha/{t}" for t in ("transfer_cube", "insertion")},
)
register_benchmark(
    "metaworld",
    "beast.envs.metaworld:MetaWorldBenchmark",
    aliases={f"metaworld-{s}": f"metaworld/{s}" for s in ("mt10", "mt50", "easy", "medium", "hard", "very_hard")},
)
