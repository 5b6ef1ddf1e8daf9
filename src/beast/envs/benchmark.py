"""The benchmark interface and its registry: what a family of simulated tasks is, and the names they go by.

A benchmark (ALOHA, Meta-World, or one of yours) is a :class:`Benchmark` subclass in one module,
made known with one :func:`register_benchmark` line; names are ``"<benchmark>/<task>"`` or
``"<benchmark>/<suite>"`` (``aloha/transfer_cube``, ``metaworld/mt10``) plus the aliases a
registration declares, and :func:`resolve` turns one into the benchmark and its tasks. What works
for every registered benchmark alike lives beside this module, one concern each:

* :mod:`beast.envs.episode`: one episode of a policy (:func:`~beast.envs.episode.run_episode`),
  its smoothness and the success interval;
* :mod:`beast.envs.evaluation`: many episodes of many tasks (:func:`~beast.envs.evaluation.evaluate`),
  ``eval.json`` and ``eval.png``;
* :mod:`beast.envs.recording`: expert demonstrations into one HDF5 file
  (:func:`~beast.envs.recording.record_demonstrations`);
* :mod:`beast.envs.builtin`: the policies the harness builds itself (``scripted``, ``mean-replay``)
  and :func:`~beast.envs.builtin.load_policy` (a checkpoint folder's policy).

docs/architecture.md shows a whole benchmark written in a few lines, recorded, trained and
evaluated.
"""

from __future__ import annotations

import inspect
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from beast._config import MAX_IMAGE_SIDE
from beast._registry import LazyRegistry
from beast.action_space import ActionSpace


def check_image_size(image_size: Any, name: str = "image_size") -> tuple[int, int]:
    """``image_size`` as ``(H, W)`` ints in ``[1, MAX_IMAGE_SIDE]``; else ``ValueError`` naming ``name``.

    Every benchmark's environment checks its camera size here, before any episode runs.
    """
    ok = (
        isinstance(image_size, (tuple, list))
        and len(image_size) == 2
        and all(isinstance(s, (int, np.integer)) and not isinstance(s, bool) for s in image_size)
    )
    if not ok or min(image_size) < 1:
        raise ValueError(f"`{name}` expected (H, W) with positive sides, got {image_size}")
    if max(image_size) > MAX_IMAGE_SIDE:
        raise ValueError(
            f"`{name}` expected sides of at most {MAX_IMAGE_SIDE} pixels (what the offscreen renderer holds), "
            f"got {int(image_size[0])}x{int(image_size[1])}"
        )
    return int(image_size[0]), int(image_size[1])


__all__ = [
    "MAX_IMAGE_SIDE",
    "Benchmark",
    "BenchmarkEnv",
    "Policy",
    "benchmark_names",
    "canonical_name",
    "check_image_size",
    "get_benchmark",
    "register_benchmark",
    "resolve",
]  # fmt: skip


@runtime_checkable
class Policy(Protocol):
    """What the episode loop runs: ``reset()`` per episode, ``predict_chunk(obs) -> (n, D)`` raw actions.

    A class may declare ``open_loop = True``: its chunks come from a plan made from the first
    observation of the episode, and it is given ``None`` for the later ones (not rendered).
    """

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
    robot_type : str
        LeRobot's ``robot_type`` of its datasets (``meta/info.json``); recordings store it, and
        ``beast to-lerobot`` writes it. Default: :attr:`name`.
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
    robot_type: ClassVar[str] = ""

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

    def render_states(
        self, task: str, states: np.ndarray, *, cameras: Sequence[str] | None = None,
        image_size: tuple[int, int] | None = None,
    ) -> dict[str, np.ndarray]:  # fmt: skip
        """Camera frames ``{camera: (S, H, W, 3) uint8}`` of recorded simulator states ``sim_state`` (S, N).

        For benchmarks whose demonstrations record ``sim_state`` (LIBERO): ``beast render-demos``
        adds images to a state recording without running the physics again.
        """
        raise ValueError(f"the {self.name} benchmark's recordings carry no simulator states to render")

    def render_episodes(
        self, task: str, episodes: Sequence[np.ndarray], *, cameras: Sequence[str] | None = None,
        image_size: tuple[int, int] | None = None,
    ) -> list[dict[str, np.ndarray]]:  # fmt: skip
        """:meth:`render_states` of several episodes of one task (``sim_state`` arrays), in order.

        A benchmark whose environments are slow to build overrides it to render them all in one
        (LIBERO); the frames are the same as one :meth:`render_states` per episode.
        """
        return [self.render_states(task, states, cameras=cameras, image_size=image_size) for states in episodes]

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
BENCHMARKS: LazyRegistry[Benchmark | str] = LazyRegistry("BENCHMARKS", lambda: None)  # the built-ins: below
_ALIASES: dict[str, str] = {}
_COMMANDS: dict[str, tuple[str, ...]] = {}


def register_benchmark(
    name: str,
    benchmark: Benchmark | str,
    *,
    aliases: Mapping[str, str] | None = None,
    commands: Sequence[str] = (),
) -> None:
    """Make a benchmark known by ``name``: an instance, or ``"module:attribute"`` imported on first use.

    ``aliases`` maps other names to full names (``{"transfer_cube": "aloha/transfer_cube"}``).
    ``commands``: ``"module:function"`` of the benchmark's own ``beast`` commands (typer
    functions; the command is the function's name with ``-`` for ``_``), imported when the
    command line starts, so their modules must import nothing heavy. Registering a name again
    replaces it.
    """
    if not isinstance(name, str) or not name or "/" in name:
        raise ValueError(f"`name` expected a non-empty name without '/', got {name!r}")
    if not isinstance(benchmark, (Benchmark, str)):
        raise TypeError(f"`benchmark` expected a Benchmark or 'module:attribute', got {type(benchmark).__name__}")
    BENCHMARKS.add(name, benchmark)
    _COMMANDS[name] = tuple(commands)
    for alias, full in (aliases or {}).items():
        if not full.startswith(f"{name}/"):
            raise ValueError(f"`aliases` expected full names '{name}/...', got {alias!r}: {full!r}")
        _ALIASES[alias] = full


def benchmark_commands() -> list[str]:
    """``"module:function"`` of every registered benchmark's own commands (what the command line adds)."""
    return [path for name in sorted(_COMMANDS) for path in _COMMANDS[name]]


def benchmark_names() -> list[str]:
    """The registered benchmarks, sorted."""
    return sorted(BENCHMARKS)


def get_benchmark(name: str) -> Benchmark:
    """The registered benchmark ``name`` (imported on first use)."""
    if name not in BENCHMARKS:
        raise ValueError(f"`benchmark` expected one of {benchmark_names()}, got {name!r}")
    return BENCHMARKS.resolve(name, lambda entry: entry() if inspect.isclass(entry) else entry)


def canonical_name(name: str) -> str:
    """``"<benchmark>/<task or suite>"`` for a name or an alias (``metaworld-mt10`` -> ``metaworld/mt10``)."""
    return _ALIASES.get(name, name)


def resolve(name: str) -> tuple[Benchmark, tuple[str, ...], bool]:
    """The benchmark, tasks and whether it is a suite, of ``"<benchmark>/<task or suite>"`` or an alias.

    ``resolve("aloha/transfer_cube")`` is ``(ALOHA, ("transfer_cube",), False)``;
    ``resolve("metaworld-mt10")`` is ``(Meta-World, the ten MT10 tasks, True)``.
    """
    if not isinstance(name, str):
        raise TypeError(f"`task` expected a string such as 'aloha/transfer_cube', got {type(name).__name__}")
    full = _ALIASES.get(name, name)
    prefix, _, rest = full.partition("/")
    if prefix not in BENCHMARKS or not rest:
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
register_benchmark(
    "libero",
    "beast.envs.libero:LiberoBenchmark",
    aliases={s: f"libero/{s}" for s in ("libero_spatial", "libero_object", "libero_goal", "libero_10", "libero_90")},
    commands=("beast.envs.libero_commands:libero_lerobot_config",),
)
