"""Meta-World v3 tasks with LeRobot's conventions, their scripted experts, and the MT10 / MT50 suites.

Observations and actions follow LeRobot's Meta-World environment (``lerobot.envs.metaworld``):
``action`` (4,) in [-1, 1], an end-effector xyz delta and the gripper; ``qpos`` (4,) the first
four values of Meta-World's observation (hand position and gripper opening); ``env_state`` (39,)
the whole observation (hand, gripper, object poses, their previous values and the goal); with
``obs="pixels"`` ``images["corner2"]`` (H, W, 3) uint8, the corner2 camera moved to
(0.75, 0.075, 0.7) and the image flipped on both axes, as LeRobot does. Every task has one
instruction (LeRobot's ``TASK_DESCRIPTIONS``), episodes end at success (``info["success"]``) or
after 500 steps, at 80 Hz.

Differences from LeRobot's environment, and why: each reset draws the scene from its seed
(LeRobot's draws from NumPy's global generator), so an evaluation seed names one scene; images are
rendered without shadows, reflections or multisampling (15x faster on a CPU; the picture differs);
``obs="state"`` exists (LeRobot's raises).
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from beast.action_space import ActionSpace

__all__ = [
    "ACTION_SPACE",
    "EPISODE_STEPS",
    "GROUPS",
    "INSTRUCTIONS",
    "SUITES",
    "ExpertPolicy",
    "MetaWorldEnv",
    "evaluate_suite",
    "make_env",
    "record_demonstrations",
    "record_episode",
    "same_policy",
    "suite_tasks",
]

EPISODE_STEPS = 500  # Meta-World's max_path_length, LeRobot's rollout cap
CONTROL_HZ = 80.0  # 5 MuJoCo steps of 2.5 ms per action
ACTION_DIM, STATE_DIM, ENV_STATE_DIM = 4, 4, 39
CORNER2_POSITION = (0.75, 0.075, 0.7)
# End-effector xyz displacement and the gripper's position command (-1 open, as every reset leaves it).
ACTION_SPACE = ActionSpace(
    kind="delta", gripper_dims=(3,), gripper_start=(-1.0,), low=(-1.0,) * ACTION_DIM, high=(1.0,) * ACTION_DIM
)

_TABLE = json.loads((Path(__file__).with_name("metaworld_tasks.json")).read_text())
INSTRUCTIONS: dict[str, str] = dict(_TABLE["instructions"])
GROUPS: dict[str, tuple[str, ...]] = {k: tuple(v) for k, v in _TABLE["groups"].items()}
SUITES: dict[str, tuple[str, ...]] = {"mt10": tuple(_TABLE["mt10"]), "mt50": tuple(sorted(INSTRUCTIONS))}


def suite_tasks(suite: str) -> tuple[str, ...]:
    """The tasks of ``"mt10"``, ``"mt50"`` or a difficulty group.

    Groups: ``"easy"``, ``"medium"``, ``"hard"``, ``"very_hard"``; a ``"metaworld-"`` prefix is accepted.
    """
    name = suite.removeprefix("metaworld-")
    if name in SUITES:
        return SUITES[name]
    if name in GROUPS:
        return GROUPS[name]
    raise ValueError(f"`suite` expected one of {sorted(SUITES) + sorted(GROUPS)}, got {suite!r}")


def _check_task(task: str) -> str:
    name = task.removeprefix("metaworld/") if isinstance(task, str) else task
    if name not in INSTRUCTIONS:
        raise ValueError(f"`task` expected a Meta-World v3 task such as 'pick-place-v3' (50 known), got {task!r}")
    return name


@cache
def _benchmark(task: str) -> Any:
    import metaworld

    return metaworld.MT1(task, seed=42)  # LeRobot's; the task's goal layout, re-drawn per reset below


class MetaWorldEnv:
    """One Meta-World v3 task, gymnasium-style (``reset`` / ``step``), observations as in the module docstring.

    Parameters
    ----------
    task : str
        A v3 task name (``"pick-place-v3"``; a ``"metaworld/"`` prefix is accepted).
    obs : {"state", "pixels"}
    camera : str
        Camera rendered with ``obs="pixels"`` (``"corner2"``, as LeRobot; others as Meta-World has them).
    image_size : (H, W)
    seed : int, optional
        Seed of the first reset when ``reset`` is called without one.
    """

    def __init__(
        self,
        task: str,
        obs: str = "state",
        camera: str = "corner2",
        image_size: tuple[int, int] = (480, 480),
        seed: int | None = None,
    ) -> None:
        self.task = _check_task(task)
        if obs not in ("state", "pixels"):
            raise ValueError(f"`obs` expected 'state' or 'pixels', got {obs!r}")
        if (
            len(image_size) != 2
            or not all(isinstance(s, (int, np.integer)) and not isinstance(s, bool) for s in image_size)
            or min(image_size) < 1
        ):
            raise ValueError(f"`image_size` expected (H, W) with positive sides, got {image_size}")
        if isinstance(seed, bool) or not (seed is None or isinstance(seed, (int, np.integer))) or (seed or 0) < 0:
            raise ValueError(f"`seed` expected an int >= 0 or None, got {seed!r}")
        import metaworld.policies

        bench = _benchmark(self.task)
        self._env = bench.train_classes[self.task]()
        self._env.set_task(bench.train_tasks[0])
        self._env._freeze_rand_vec = False  # a new scene at every reset ...
        self._env.seeded_rand_vec = True  # ... drawn from the env's own generator, which reset seeds
        self._expert = metaworld.policies.ENV_POLICY_MAP[self.task]()
        self.obs_type, self.camera, self.image_size = obs, camera, tuple(int(s) for s in image_size)
        self.instruction = INSTRUCTIONS[self.task]
        self._seed, self._raw, self._steps = seed, None, 0
        self._renderer = None
        if obs == "pixels":
            model = self._env.model
            names = [model.camera(i).name for i in range(model.ncam)]
            if camera not in names:
                raise ValueError(f"`camera` expected one of {names}, got {camera!r}")
            self._camera_id = model.camera(camera).id
            if camera == "corner2":
                model.cam_pos[self._camera_id] = CORNER2_POSITION
            self._renderer = self._make_renderer()

    def _make_renderer(self) -> Any:
        import mujoco

        model = self._env.model
        model.vis.quality.offsamples = 0
        model.light_castshadow[:] = 0
        h, w = self.image_size
        model.vis.global_.offheight = max(model.vis.global_.offheight, h)
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, w)
        renderer = mujoco.Renderer(model, h, w)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        return renderer

    def render(self) -> np.ndarray:
        """The camera image (H, W, 3) uint8, upright (corner2 is flipped on both axes, as LeRobot does)."""
        if self._renderer is None:
            self._renderer = self._make_renderer()
            model = self._env.model
            self._camera_id = model.camera(self.camera).id
            if self.camera == "corner2":
                model.cam_pos[self._camera_id] = CORNER2_POSITION
        self._renderer.update_scene(self._env.data, camera=self._camera_id)
        image = self._renderer.render()
        return np.ascontiguousarray(np.flip(image, (0, 1)) if self.camera == "corner2" else image)

    def _format(self, raw: np.ndarray, render: bool = True) -> dict[str, Any]:
        self._raw = raw
        obs: dict[str, Any] = {"qpos": raw[:STATE_DIM].copy(), "env_state": raw.copy()}
        if self.obs_type == "pixels" and render:
            obs["images"] = {self.camera: self.render()}
        return obs

    def reset(self, *, seed: int | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
        """A new scene drawn from ``seed`` (the same seed, the same object and goal positions)."""
        seed = self._seed if seed is None else seed
        if seed is None:
            seed = int(np.random.default_rng().integers(2**31))
        self._env.seed(int(seed))
        raw, _ = self._env.reset()
        self._seed, self._steps = None, 0
        return self._format(np.asarray(raw, dtype=np.float64)), {"is_success": False, "instruction": self.instruction}

    def step(
        self, action: np.ndarray, *, render: bool = True
    ) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        """Apply a 4-D action (clipped to [-1, 1]); terminated at success, truncated after 500 steps.

        ``render=False`` leaves the camera image out of the returned observation (no
        ``"images"`` key), for steps whose observation nobody reads, such as those inside an
        executed chunk: rendering takes ~14 ms a frame on a CPU, the physics ~1 ms a step.
        """
        if self._raw is None:
            raise RuntimeError("call reset() before step()")
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (ACTION_DIM,):
            raise ValueError(f"`action` expected shape ({ACTION_DIM},), got {action.shape}")
        if not np.isfinite(action).all():
            raise ValueError("`action` expected finite values, got NaN or inf")
        raw, reward, _, _, info = self._env.step(np.clip(action, -1.0, 1.0).astype(np.float32))
        self._steps += 1
        success = bool(info.get("success", 0.0))
        truncated = self._steps >= EPISODE_STEPS and not success
        return (
            self._format(np.asarray(raw, dtype=np.float64), render),
            float(reward),
            success,
            truncated,
            {"is_success": success},
        )

    def expert_action(self) -> np.ndarray:
        """The scripted expert's action (4,) for the current state, clipped to [-1, 1]."""
        if self._raw is None:
            raise RuntimeError("call reset() before expert_action()")
        return np.clip(np.asarray(self._expert.get_action(self._raw), dtype=np.float64), -1.0, 1.0)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._env.close()


def make_env(
    task: str,
    obs: str = "state",
    camera: str = "corner2",
    image_size: tuple[int, int] = (480, 480),
    seed: int | None = None,
) -> MetaWorldEnv:
    """A :class:`MetaWorldEnv` (see there for the arguments)."""
    return MetaWorldEnv(task, obs, camera, image_size, seed)


# ---------------------------------------------------------------- scripted demonstrations
def record_episode(
    task: str, seed: int, *, obs: str = "state", camera: str = "corner2", image_size: tuple[int, int] = (128, 128)
) -> dict[str, Any] | None:
    """One episode of the task's scripted expert from the scene of ``seed``, up to its success; ``None`` if it fails.

    Returns ``action`` (T, 4), ``qpos`` (T, 4), ``env_state`` (T, 39) (observations before each
    action), ``images`` ({camera: (T, H, W, 3)} with ``obs="pixels"``) and ``task`` (the instruction).
    """
    env = MetaWorldEnv(task, obs, camera, image_size)
    try:
        return _expert_episode(env, seed)
    finally:
        env.close()


def _expert_episode(env: MetaWorldEnv, seed: int) -> dict[str, Any] | None:
    """``record_episode`` in an existing environment (``reset(seed=...)`` redraws the whole scene)."""
    ob, _ = env.reset(seed=seed)
    rows: dict[str, list] = {"action": [], "qpos": [], "env_state": [], "frames": []}
    for _ in range(EPISODE_STEPS):
        action = env.expert_action()
        rows["action"].append(action)
        rows["qpos"].append(ob["qpos"])
        rows["env_state"].append(ob["env_state"])
        if env.obs_type == "pixels":
            rows["frames"].append(ob["images"][env.camera])
        ob, _, success, truncated, _ = env.step(action)
        if success or truncated:
            break
    if not success:
        return None
    episode = {k: np.stack(rows[k]) for k in ("action", "qpos", "env_state")}
    episode["images"] = {env.camera: np.stack(rows["frames"])} if env.obs_type == "pixels" else {}
    episode["task"] = INSTRUCTIONS[env.task]
    return episode


def record_demonstrations(
    tasks: tuple[str, ...] | list[str],
    episodes: int,
    out: str | Path,
    *,
    obs: str = "state",
    camera: str = "corner2",
    image_size: tuple[int, int] = (128, 128),
    seed: int = 0,
    progress: bool = True,
) -> dict[str, dict[str, int]]:
    """``episodes`` successful expert episodes per task into one ACT-layout HDF5 file, each with its instruction.

    Attempt ``k`` of a task uses seed ``seed + k``; failures are discarded and counted, at most
    ``2 * episodes + 10`` attempts per task. Returns ``{task: {"kept": n, "attempts": m}}``.
    """
    import importlib.metadata as md

    from beast._progress import JobProgress
    from beast.data.hdf5 import ACTION_SPACE_ATTR, write_episodes

    names = [_check_task(t) for t in tasks]
    if not names or len(set(names)) != len(names):
        raise ValueError(f"`tasks` expected distinct Meta-World tasks, got {list(tasks)!r}")
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"`episodes` expected an int >= 1, got {episodes!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**31:
        raise ValueError(f"`seed` expected an int in [0, 2**31), got {seed!r}")
    MetaWorldEnv(names[0], obs, camera, image_size).close()  # checks obs, camera and image size before any work
    kept, counts, seeds = [], {}, []
    with JobProgress(f"recording {len(names)} Meta-World tasks", episodes * len(names), enabled=progress) as bar:
        for task in names:
            ok = attempts = 0
            env = MetaWorldEnv(task, obs, camera, image_size)  # one per task: building it costs ~0.7 s
            try:
                while ok < episodes and attempts < 2 * episodes + 10:
                    episode = _expert_episode(env, seed + attempts)
                    if episode is not None:
                        kept.append(episode)
                        seeds.append(seed + attempts)
                        ok += 1
                        bar.update(len(kept), f"{task}: {ok}/{attempts + 1}")
                    attempts += 1
            finally:
                env.close()
            counts[task] = {"kept": ok, "attempts": attempts}
    versions = {f"version_{p}": md.version(p) for p in ("metaworld", "mujoco", "beast-tokenizer")}
    attrs = dict(task=",".join(names), fps=CONTROL_HZ, obs=obs, seeds=np.array(seeds), **versions)
    attrs[ACTION_SPACE_ATTR] = ACTION_SPACE.to_json()
    if len(names) == 1:
        attrs["instruction"] = INSTRUCTIONS[names[0]]
    write_episodes(out, kept, attrs)
    return counts


# ---------------------------------------------------------------- evaluation
class ExpertPolicy:
    """The oracle: Meta-World's scripted expert of ``task``, one action per call, from ``obs["env_state"]``."""

    def __init__(self, task: str) -> None:
        import metaworld.policies

        self._expert = metaworld.policies.ENV_POLICY_MAP[_check_task(task)]()

    def reset(self) -> None:
        pass

    def predict_chunk(self, obs: dict[str, Any]) -> np.ndarray:
        return np.clip(np.asarray(self._expert.get_action(obs["env_state"]), dtype=np.float64), -1, 1)[None]


def same_policy(make: Any, task: str) -> Any:
    """``make()``, whatever the task: a policy that reads the task from ``obs["task"]`` (picklable with partial)."""
    return make()


def _run_episode(job: tuple) -> dict[str, Any]:
    import time

    import torch

    make, task, seed, steps_per_replan, obs_type, camera, image_size = job
    policy = make(task)
    env = MetaWorldEnv(task, obs_type, camera, image_size)
    try:
        obs, _ = env.reset(seed=seed)
        policy.reset()
        torch.manual_seed(seed)
        steps, success, latencies = 0, False, []
        while steps < EPISODE_STEPS and not success:
            start = time.perf_counter()
            chunk = np.asarray(policy.predict_chunk({**obs, "task": env.instruction}), dtype=np.float64)
            latencies.append(time.perf_counter() - start)
            if chunk.ndim != 2 or chunk.shape[1] != ACTION_DIM or len(chunk) == 0:
                raise ValueError(f"`predict_chunk` expected an array of shape (T, {ACTION_DIM}), got {chunk.shape}")
            executed = chunk[: steps_per_replan or len(chunk)]
            for i, action in enumerate(executed):  # only the observation the next prediction reads is rendered
                obs, _, success, truncated, _ = env.step(action, render=i == len(executed) - 1)
                steps += 1
                if success or truncated:
                    break
    finally:
        env.close()
    return {"task": task, "seed": seed, "success": bool(success), "steps": steps,
            "latency_ms": 1e3 * float(np.mean(latencies))}  # fmt: skip


def evaluate_suite(
    make: Any,
    tasks: tuple[str, ...] | list[str],
    *,
    episodes: int = 10,
    seed: int = 1000,
    steps_per_replan: int | None = None,
    obs: str = "state",
    camera: str = "corner2",
    image_size: tuple[int, int] = (128, 128),
    workers: int = 1,
    out_dir: str | Path | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """``episodes`` episodes of every task (seeds ``seed, seed + 1, ...``): success per task, group and overall.

    ``make(task)`` builds a fresh policy for a task (picklable with ``workers > 1``); every
    observation carries the task's instruction as ``obs["task"]``. Returns (and writes
    ``out_dir/eval.json`` and ``eval.png``): ``per_task`` (success rate, its 95 % Wilson interval,
    mean steps), ``groups`` (the mean success of the difficulty groups' tasks that ran),
    ``average`` (the mean over tasks) and every episode. ``progress``: a line per finished
    episode with the successes so far.
    """
    import time

    from beast._io import write_json_atomic
    from beast.envs.evaluate import run_episodes, wilson_interval

    names = [_check_task(t) for t in tasks]
    for name, value in (("episodes", episodes), ("workers", workers)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"`{name}` expected an int >= 1, got {value!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"`seed` expected an int >= 0, got {seed!r}")
    jobs = [
        (make, t, seed + i, steps_per_replan, obs, camera, tuple(image_size)) for t in names for i in range(episodes)
    ]
    start = time.perf_counter()
    rows = run_episodes(_run_episode, jobs, workers, f"eval {len(names)} Meta-World tasks", progress)
    per_task = {}
    for task in names:
        mine = [r for r in rows if r["task"] == task]
        wins = sum(r["success"] for r in mine)
        per_task[task] = {"success_rate": wins / len(mine), "success_rate_95ci": list(wilson_interval(wins, len(mine))),
                          "mean_steps": float(np.mean([r["steps"] for r in mine]))}  # fmt: skip
    groups = {
        group: float(np.mean([per_task[t]["success_rate"] for t in members if t in per_task]))
        for group, members in GROUPS.items()
        if any(t in per_task for t in members)
    }
    result = {
        "tasks": names,
        "episodes_per_task": episodes,
        "seeds": [seed, seed + episodes - 1],
        "average": float(np.mean([v["success_rate"] for v in per_task.values()])),
        "groups": groups,
        "per_task": per_task,
        "wall_seconds": time.perf_counter() - start,
        "policy_latency_ms": float(np.mean([r["latency_ms"] for r in rows])),
        "steps_per_replan": steps_per_replan,
        "per_episode": rows,
    }
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out / "eval.json", result)
        _plot_suite(result, out / "eval.png")
    return result


def _plot_suite(result: dict[str, Any], path: Path) -> None:
    from beast._plotting import pyplot

    plt = pyplot("the Meta-World plot")
    names = result["tasks"]
    rates = [100 * result["per_task"][t]["success_rate"] for t in names]
    low = [100 * result["per_task"][t]["success_rate_95ci"][0] for t in names]
    high = [100 * result["per_task"][t]["success_rate_95ci"][1] for t in names]
    fig, ax = plt.subplots(figsize=(max(6, 0.28 * len(names) + 2), 4))
    ax.bar(range(len(names)), rates, yerr=[np.subtract(rates, low), np.subtract(high, rates)], capsize=2)
    ax.set_xticks(range(len(names)), [t.removesuffix("-v3") for t in names], rotation=90, fontsize=7)
    ax.set_ylim(0, 105)
    ax.set_ylabel("success (%)")
    ax.set_title(
        f"Meta-World, {result['episodes_per_task']} episodes per task: average {100 * result['average']:.1f} %"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
