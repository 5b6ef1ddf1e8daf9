"""Many episodes of many tasks of a benchmark: success per task with its interval, groups, eval.json, eval.png."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from beast._config import ConfigMixin, bounded, check_arg, renamed, renamed_value
from beast.envs.benchmark import Benchmark, Policy, get_benchmark, resolve
from beast.envs.episode import _Episode, run_episode, run_episodes, wilson_interval
from beast.policies.executor import Strategy

__all__ = ["EvalProtocol", "evaluate", "summarise"]


@dataclass
class EvalProtocol(ConfigMixin):
    """How a trained policy's chunks are executed during an evaluation (``beast eval``'s options, typed).

    Args:
    replan_every: actions executed of each chunk (default the whole chunk).
    inference_delay: control steps an inference takes (0: instant; see
        :class:`~beast.policies.ChunkExecutor`).
    latency_ms: the delay as a measured latency, converted with the benchmark's control rate
        (``ceil(latency_ms * control_hz / 1000)`` steps); give it or ``inference_delay``.
    strategy: what happens at the switch to a new chunk: ``naive``, ``ensemble``, ``beast``, ``rtc``.
    temporal_ensemble_coeff: ACT's temporal ensembling with this coefficient (a prediction every step).
    match_velocity: BEAST policies: continuous velocity at replanning too (C1).
    """

    replan_every: int | None = bounded(None, ge=1)
    inference_delay: int = bounded(0, ge=0)
    latency_ms: float | None = bounded(None, ge=0)
    strategy: Strategy = "naive"
    temporal_ensemble_coeff: float | None = None
    match_velocity: bool = False

    # Old names read for one release (with a warning naming the new one): from_dict, protocol.<old>=...
    renamed_fields: ClassVar[dict[str, str]] = {"steps_per_replan": "replan_every",
                                                "temporal_ensemble": "temporal_ensemble_coeff"}  # fmt: skip

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str | None = None) -> EvalProtocol:
        data = dict(data) if isinstance(data, Mapping) else data
        if isinstance(data, dict):
            for old, new in cls.renamed_fields.items():
                if old in data:
                    renamed(old, new, "protocol")
                    data[new] = data.pop(old)
        return super().from_dict(data, source=source)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.latency_ms is not None and self.inference_delay:
            raise ValueError("`latency_ms` and `inference_delay` say the same: give one")
        if self.temporal_ensemble_coeff is not None and not math.isfinite(self.temporal_ensemble_coeff):
            raise ValueError(
                f"`temporal_ensemble_coeff` expected a finite coefficient, got {self.temporal_ensemble_coeff}"
            )

    @property
    def for_trained_policies(self) -> bool:
        """Whether it sets anything only a trained policy takes (all but ``replan_every``)."""
        return (self.temporal_ensemble_coeff is not None or self.match_velocity or bool(self.inference_delay)
                or self.latency_ms is not None or self.strategy != "naive")  # fmt: skip

    def delay_steps(self, control_hz: float) -> int:
        """The inference delay in control steps (``latency_ms`` converted at ``control_hz``)."""
        if self.latency_ms is None:
            return self.inference_delay
        return math.ceil(self.latency_ms * control_hz / 1000 - 1e-9)

    def policy_options(self, control_hz: float) -> dict[str, Any]:
        """The options a checkpoint's policy factory takes (``None``: the policy's own setting)."""
        delay = self.delay_steps(control_hz)
        return {
            "replan_every": self.replan_every,
            "temporal_ensemble_coeff": self.temporal_ensemble_coeff,
            "match_velocity": self.match_velocity or None,
            "inference_delay": delay or None,
            "strategy": None if self.strategy == "naive" else self.strategy,
        }

    def record(self, control_hz: float) -> dict[str, Any]:
        """What ``eval.json`` records of it (``protocol``)."""
        return {"inference_delay": self.delay_steps(control_hz), "strategy": self.strategy,
                "replan_every": self.replan_every}  # fmt: skip


MAX_EPISODES = 1_000_000  # per task: far beyond any evaluation (a LIBERO episode takes seconds)


def evaluate(
    make: Callable[[str], Policy],
    task: str | Sequence[str],
    *,
    benchmark: str | None = None,
    episodes: int = 50,
    seed: int = 1000,
    replan_every: int | None = None,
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
    steps_per_replan: int | None = None,
) -> dict[str, Any]:
    """Run ``episodes`` episodes of every task (seeds ``seed, seed + 1, ...``); return and optionally write the result.

    Parameters
    ----------
    make : callable
        ``make(task)`` builds a fresh policy for a task (in each worker process when ``workers > 1``:
        it must be picklable, e.g. a ``functools.partial``). Results do not depend on ``workers``.
    task : str or sequence of str
        A name :func:`resolve` knows (a task or a suite), or the tasks of ``benchmark``.
    replan_every : int, optional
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
    replan_every = renamed_value("steps_per_replan", steps_per_replan, "replan_every", replan_every)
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
    check_arg("episodes", episodes, int, le=MAX_EPISODES)  # a typo's 10**20 would fill memory with jobs first
    check_arg("seed", seed, int, ge=0, lt=2**31 - episodes)  # every episode's seed below 2**31, as recording's
    if replan_every is not None:
        check_arg("replan_every", replan_every, int, ge=1)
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
            jobs.append(_Episode(bench.name, make, t, seed + i, replan_every, obs, cams, size, said, video,
                                 tuple(video_size)))  # fmt: skip
    start = time.perf_counter()
    label = tasks[0] if len(tasks) == 1 else f"{len(tasks)} {bench.name} tasks"
    rows = run_episodes(run_episode, jobs, workers, f"eval {label}", progress)
    result = summarise(rows, bench, tasks, episodes, seed, replan_every)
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
    replan_every: int | None,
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
        replan_every=replan_every,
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
    errors = np.maximum([np.subtract(rates, low), np.subtract(high, rates)], 0.0)  # matplotlib refuses negatives
    ax.bar(range(len(names)), rates, yerr=errors, capsize=2)
    ax.set_xticks(range(len(names)), names, rotation=90 if len(names) > 3 else 0, fontsize=7)
    ax.set_ylim(0, 105)
    ax.set_ylabel("success (%), 95 % Wilson interval")
    title = f"{result['benchmark']}, {result['episodes_per_task']} episodes per task"
    ax.set_title(f"{title}: average {100 * result['average']:.1f} %")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True
