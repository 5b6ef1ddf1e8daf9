"""Expert demonstrations of any registered benchmark into one ACT-layout HDF5 file that carries its action space."""

from __future__ import annotations

import importlib.metadata as md
from collections.abc import Sequence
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
    check_arg("episodes", episodes, int, ge=1, le=1_000_000)  # successful episodes per task to keep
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
    attrs["robot_type"] = bench.robot_type or bench.name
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


def render_demonstrations(
    data: str | Path,
    out: str | Path,
    *,
    cameras: Sequence[str] | None = None,
    image_size: tuple[int, int] | None = None,
    progress: bool = True,
) -> int:
    """A copy of a state recording with camera images rendered from its simulator states; returns the episodes.

    ``data`` is a file :func:`record_demonstrations` wrote for a benchmark whose demonstrations
    carry ``sim_state`` (LIBERO); each episode is rendered from its recorded states through
    :meth:`~beast.envs.benchmark.Benchmark.render_states`, without running the physics again, and
    ``out`` (written atomically) holds the same episodes with ``images`` and ``obs="pixels"``.
    """
    from beast._progress import JobProgress
    from beast.data.hdf5 import read_episodes, read_hdf5, write_episodes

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
    with JobProgress(f"rendering {len(episodes)} episodes", len(episodes), enabled=progress) as bar:
        for i, ep in enumerate(episodes):
            ep["images"] = bench.render_states(ep["task_name"], ep["sim_state"], cameras=cameras, image_size=image_size)
            bar.update(i + 1, ep["task_name"])
    attrs["obs"] = "pixels"
    write_episodes(out, episodes, attrs)
    return len(episodes)
