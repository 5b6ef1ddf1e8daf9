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
rendered without shadows, reflections or multisampling (faster on a CPU: docs/metaworld.md; the picture differs);
``obs="state"`` exists (LeRobot's raises).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from beast._config import check_arg
from beast.action_space import ActionSpace
from beast.envs.benchmark import Benchmark, check_image_size

__all__ = [
    "ACTION_SPACE",
    "EPISODE_STEPS",
    "GROUPS",
    "INSTRUCTIONS",
    "SUITES",
    "ExpertPolicy",
    "MetaWorldBenchmark",
    "MetaWorldEnv",
    "make_env",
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
        image_size = check_image_size(image_size)
        check_arg("seed", seed, int | None, ge=0)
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
        executed chunk: on a CPU rendering a frame costs far more than a physics step.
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


# ---------------------------------------------------------------- the benchmark
class ExpertPolicy:
    """The oracle: Meta-World's scripted expert of ``task``, one action per call, from ``obs["env_state"]``."""

    def __init__(self, task: str) -> None:
        import metaworld.policies

        self._expert = metaworld.policies.ENV_POLICY_MAP[_check_task(task)]()

    def reset(self) -> None:
        pass

    def predict_chunk(self, obs: dict[str, Any]) -> np.ndarray:
        return np.clip(np.asarray(self._expert.get_action(obs["env_state"]), dtype=np.float64), -1, 1)[None]


class _TaskEnv:
    """A :class:`MetaWorldEnv` as the episode loop of :mod:`beast.envs.benchmark` drives it (reward 1 at success)."""

    max_reward = 1.0

    def __init__(self, env: MetaWorldEnv) -> None:
        self.env = env

    def reset(self, *, seed: int) -> dict[str, Any]:
        return self.env.reset(seed=seed)[0]

    def step(self, action: np.ndarray, *, render: bool = True) -> tuple[dict[str, Any], float, bool]:
        obs, _, success, truncated, _ = self.env.step(action, render=render)
        return obs, float(success), success or truncated

    def video_frame(self, size: tuple[int, int]) -> np.ndarray:
        """The environment's camera at its own image size (``size`` is not used)."""
        return self.env.render()

    def close(self) -> None:
        self.env.close()


class MetaWorldBenchmark(Benchmark):
    """Meta-World v3's 50 tasks with LeRobot's conventions (module docstring); suites mt10, mt50; LeRobot's groups."""

    name = "metaworld"
    robot_type = "sawyer"  # Meta-World's arm
    action_space = ACTION_SPACE
    action_dim = ACTION_DIM
    control_hz = CONTROL_HZ
    episode_steps = EPISODE_STEPS
    tasks = tuple(sorted(INSTRUCTIONS))
    suites = SUITES
    groups = GROUPS
    cameras = ("corner2",)
    image_size = (128, 128)
    instructs = True

    def make_env(
        self,
        task: str,
        *,
        obs: str = "state",
        cameras: Sequence[str] | None = None,
        image_size: tuple[int, int] | None = None,
    ) -> _TaskEnv:
        cams = tuple(self.cameras if cameras is None else cameras)
        if len(cams) != 1:
            raise ValueError(f"`cameras` expected one Meta-World camera, got {list(cams)}")
        return _TaskEnv(MetaWorldEnv(self.check_task(task), obs, cams[0], tuple(image_size or self.image_size)))

    def check_task(self, task: str) -> str:
        return _check_task(task)

    def expert(self, task: str) -> ExpertPolicy:
        return ExpertPolicy(task)

    def instruction(self, task: str) -> str:
        return INSTRUCTIONS[_check_task(task)]

    def versions(self) -> dict[str, str]:
        import importlib.metadata as md

        return {p: md.version(p) for p in ("metaworld", "mujoco")}
