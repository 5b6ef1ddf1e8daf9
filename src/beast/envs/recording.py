"""Expert demonstrations of any registered benchmark into one ACT-layout HDF5 file that carries its action space."""

from __future__ import annotations

import importlib.metadata as md
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from beast._config import check_arg
from beast._io import exclusive_output, overwrite_hint, resolve_path
from beast.envs.benchmark import Benchmark, check_image_size, get_benchmark

__all__ = ["record_demonstrations", "render_demonstrations"]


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
    workers: int = 1,
) -> dict[str, dict[str, int]]:
    """``episodes`` successful expert episodes per task into one ACT-layout HDF5 file, each with its instruction.

    Attempt ``k`` of a task uses seed ``seed + k``; failures are discarded and counted, at most
    ``2 * episodes + 10`` attempts per task. One environment per task serves all its attempts.
    The file's attributes hold the tasks, fps, observation kind, kept seeds, attempts, package
    versions and the benchmark's action space (``action_space``, read back by
    :func:`~beast.data.read_action_space`). Written atomically, and locked while it is recorded
    (:func:`~beast._io.exclusive_output`: a second recorder of the same file is refused, naming
    the first's pid); ``overwrite=False`` refuses an existing file. Returns ``{task: {"kept": n,
    "attempts": m}}``. ``workers > 1`` records that many tasks at a time in worker processes
    (a registered benchmark): the same file as one process, episode for episode.
    """

    bench = get_benchmark(benchmark) if isinstance(benchmark, str) else benchmark
    names = [bench.check_task(t) for t in tasks]
    if not names or len(set(names)) != len(names):
        raise ValueError(f"`tasks` expected distinct {bench.name} tasks, got {list(tasks)!r}")
    check_arg("episodes", episodes, int, ge=1, le=1_000_000)  # successful episodes per task to keep
    check_arg("seed", seed, int, ge=0, lt=2**31 - 3 * episodes - 10)  # every attempt's seed below 2**31
    check_arg("noise", noise, float, ge=0)
    check_arg("workers", workers, int, ge=1)
    if noise and not bench.takes_noise:
        raise ValueError(f"`noise` applies to benchmarks with noisy scripts (ALOHA); {bench.name} takes none")
    bench.make_env(names[0], obs=obs, cameras=cameras, image_size=image_size).close()  # bad options fail here
    with exclusive_output(out, name=name):
        if not overwrite and Path(out).exists():
            raise ValueError(f"`{name}` {out} already exists; choose another file or pass {overwrite_hint(name)}")
        if not isinstance(benchmark, str):  # an object, maybe unregistered: the workers could not find it by name
            workers = 1
        job = _TaskJob(bench if workers == 1 else bench.name, episodes, obs, cameras, image_size, seed, noise)
        return _record(bench, names, job, out, progress, workers)


@dataclass(frozen=True)
class _TaskJob:
    """What recording one task needs (picklable with a registered benchmark's name, for worker processes)."""

    benchmark: Any
    episodes: int
    obs: str
    cameras: Sequence[str] | None
    image_size: tuple[int, int] | None
    seed: int
    noise: float


def _record_task(job: _TaskJob, task: str, report: Any = None) -> tuple[list[Any], list[int], int]:
    """One task's kept episodes, their seeds and the attempts it took (attempt ``k``: seed ``seed + k``)."""
    bench = get_benchmark(job.benchmark) if isinstance(job.benchmark, str) else job.benchmark
    kept: list[Any] = []
    seeds: list[int] = []
    attempts = 0
    env = bench.make_env(task, obs=job.obs, cameras=job.cameras, image_size=job.image_size)
    try:
        while len(kept) < job.episodes and attempts < 2 * job.episodes + 10:
            episode = bench.demonstration(env, task, job.seed + attempts, noise=job.noise)
            if episode is not None:
                kept.append(episode)
                seeds.append(job.seed + attempts)
                if report is not None:
                    report(task, len(kept), attempts + 1)
            attempts += 1
    finally:
        env.close()
    return kept, seeds, attempts


def _record(
    bench: Benchmark, names: list[str], job: _TaskJob, out: str | Path, progress: bool, workers: int
) -> dict[str, dict[str, int]]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from beast._progress import JobProgress
    from beast.data.hdf5 import ACTION_SPACE_ATTR, write_episodes

    kept, counts, seeds = [], {}, []
    label = names[0] if len(names) == 1 else f"{len(names)} {bench.name} tasks"
    with JobProgress(f"recording {label}", job.episodes * len(names), enabled=progress) as bar:
        if workers > 1 and len(names) > 1:  # tasks side by side; collected in their order, as one process would
            spawn = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(min(workers, len(names)), mp_context=spawn) as pool:
                futures = [pool.submit(_record_task, job, task) for task in names]
                results = []
                for task, future in zip(names, futures, strict=True):
                    results.append(future.result())
                    bar.update(sum(len(r[0]) for r in results), f"{task}: {len(results[-1][0])}/{results[-1][2]}")
        else:
            results = []
            for task in names:
                done = len(kept)
                report = lambda t, ok, tried, done=done: bar.update(done + ok, f"{t}: {ok}/{tried}")  # noqa: E731
                results.append(_record_task(job, task, report))
                kept.extend(results[-1][0])
        kept = []
        for task, (episodes, task_seeds, attempts) in zip(names, results, strict=True):
            kept.extend(episodes)
            seeds.extend(task_seeds)
            counts[task] = {"kept": len(episodes), "attempts": attempts}
    versions = {f"version_{p}": v for p, v in {**bench.versions(), "beast-tokenizer": _version()}.items()}
    attrs: dict[str, Any] = dict(task=",".join(names), fps=bench.control_hz, obs=job.obs, seeds=np.array(seeds))
    attrs.update(benchmark=bench.name, attempts=sum(c["attempts"] for c in counts.values()), **versions)
    attrs["robot_type"] = bench.robot_type or bench.name
    if job.noise:
        attrs["noise"] = job.noise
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


def _render_job(job: tuple[str, str, list[np.ndarray], Sequence[str] | None, tuple[int, int] | None]) -> list[Any]:
    """One worker's share: the frames of several episodes of one task (``(benchmark, task, states, cameras, size)``)."""
    name, task, states, cameras, image_size = job
    return get_benchmark(name).render_episodes(task, states, cameras=cameras, image_size=image_size)


def _render_jobs(episodes: list[dict[str, Any]], workers: int) -> list[tuple[str, list[int]]]:
    """``(task, episode indices)`` in file order: each task's episodes, split so every worker has a share."""
    by_task: dict[str, list[int]] = {}
    for i, ep in enumerate(episodes):
        by_task.setdefault(str(ep["task_name"]), []).append(i)
    parts = max(1, -(-workers // len(by_task))) if workers > 1 else 1
    jobs = []
    for task, rows in by_task.items():
        size = -(-len(rows) // parts)
        jobs.extend((task, rows[k : k + size]) for k in range(0, len(rows), size))
    return jobs


def render_demonstrations(
    data: str | Path,
    out: str | Path,
    *,
    cameras: Sequence[str] | None = None,
    image_size: tuple[int, int] | None = None,
    progress: bool = True,
    workers: int = 1,
) -> int:
    """A copy of a state recording with camera images rendered from its simulator states; returns the episodes.

    ``data`` is a file :func:`record_demonstrations` wrote for a benchmark whose demonstrations
    carry ``sim_state`` (LIBERO); each episode is rendered from its recorded states through
    :meth:`~beast.envs.benchmark.Benchmark.render_episodes` (one environment per task and
    worker), without running the physics again, and ``out`` (written atomically) holds the same
    episodes with ``images`` and ``obs="pixels"``. ``workers > 1`` renders that many shares at a
    time in worker processes; the file is the same for any ``workers``.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from beast._progress import JobProgress
    from beast.data.hdf5 import read_episodes, read_hdf5, write_episodes

    check_arg("workers", workers, int, ge=1)
    if image_size is not None:
        image_size = check_image_size(image_size)  # before any episode is read or rendered
    with read_hdf5(data) as f:
        attrs = dict(f.attrs)
    name = attrs.get("benchmark")
    if name is None:
        raise ValueError(f"`data` {data}: no `benchmark` attribute (not written by record-demos)")
    bench = get_benchmark(str(name))
    episodes = read_episodes(data)
    missing = [i for i, ep in enumerate(episodes) if ep.get("sim_state") is None or not ep.get("task_name")]
    if missing:
        raise ValueError(
            f"`data` {data}: episodes {missing[:5]} carry no simulator states (`sim_state`, `task_name`) to render"
        )
    if resolve_path(out, "out") == resolve_path(data, "data"):
        raise ValueError(f"`out` expected a new file, got the input {data}")
    jobs = _render_jobs(episodes, workers)
    args = [(bench.name, task, [episodes[i]["sim_state"] for i in rows], cameras, image_size) for task, rows in jobs]
    with JobProgress(f"rendering {len(episodes)} episodes", len(episodes), enabled=progress) as bar:
        if workers > 1 and len(jobs) > 1:
            spawn = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=spawn) as pool:
                results = pool.map(_render_job, args)
                done = 0
                for (task, rows), frames in zip(jobs, results, strict=True):
                    for i, images in zip(rows, frames, strict=True):
                        episodes[i]["images"] = images
                    done += len(rows)
                    bar.update(done, task)
        else:
            done = 0
            for (task, rows), job in zip(jobs, args, strict=True):
                for i, images in zip(rows, _render_job(job), strict=True):
                    episodes[i]["images"] = images
                done += len(rows)
                bar.update(done, task)
    attrs["obs"] = "pixels"
    write_episodes(out, episodes, attrs)
    return len(episodes)
