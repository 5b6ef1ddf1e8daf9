"""ALOHA simulation (gym-aloha's MuJoCo models) in joint space, for demonstrations and evaluation.

Tasks: ``transfer_cube`` and ``insertion``, 14-D absolute joint-position actions (grippers
normalised to [0, 1] as gym-aloha does), 50 Hz, 400 steps, success when the task's reward
reaches its maximum (4).

What differs from ``gym_aloha.AlohaEnv``, and why
-------------------------------------------------
* **MuJoCo >= 3 physics fix.** ACT's scripted demonstrations fail on MuJoCo 3 and 4 unless the
  multi-contact convex collision (MULTICCD) is disabled; we disable it on every physics we
  build (demonstration and evaluation alike, so they match). The end-effector models also need
  the weld torque scale of ACT's MuJoCo 2.3.7 behaviour (:func:`apply_physics_fixes`); without
  them most scripted demonstrations fail (docs/simulation.md).
* **Observations.** ``obs="state"``: joint positions and velocities plus the object pose(s)
  from the physics (privileged, low-dimensional). ``obs="pixels"``: the same plus the requested
  cameras at the requested size, and nothing else is rendered (gym-aloha renders three 480x640
  cameras every step); shadows and multisampling are off, which makes CPU rendering several
  times faster.
* **No global state.** The object pose for a reset comes from the seed (gym-aloha's own
  samplers, so the same seed gives the same scene) or from ``options["object_pose"]``, not
  from a module-level list.
* **Headless rendering** is set up here: ``MUJOCO_GL=egl`` unless the user chose a backend
  (``osmesa`` works too after ``apt-get install libosmesa6``).
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from gym_aloha.constants import ASSETS_DIR, DT, START_ARM_POSE
from gym_aloha.tasks.sim import BimanualViperXTask, InsertionTask, TransferCubeTask
from gym_aloha.utils import sample_box_pose, sample_insertion_pose
from gymnasium import spaces

from beast._config import check_arg
from beast.action_space import ActionSpace
from beast.envs.benchmark import check_image_size

__all__ = [
    "ACTION_SPACE",
    "ARM_JOINTS",
    "EPISODE_STEPS",
    "GRIPPER_JOINTS",
    "INSTRUCTIONS",
    "TASKS",
    "AlohaEnv",
    "apply_physics_fixes",
    "make_env",
]

# Indices into ALOHA's 14-D joint positions and actions: 6 arm joints then the gripper, left then right.
ARM_JOINTS = (0, 1, 2, 3, 4, 5, 7, 8, 9, 10, 11, 12)
GRIPPER_JOINTS = (6, 13)
# Absolute joint positions, read back from qpos (the same 14 values in the same units).
ACTION_SPACE = ActionSpace(kind="absolute", gripper_dims=GRIPPER_JOINTS)

EPISODE_STEPS = 400
ACTION_DIM = 14
# Weld torque scale that restores MuJoCo 2.3.7's mocap grip (the fix Metaworld made for MuJoCo 3).
EE_WELD_TORQUESCALE = 3.75


def apply_physics_fixes(physics: Any, *, end_effector: bool = False) -> None:
    """Make current MuJoCo behave like the 2.3.7 that ACT's demonstrations were made with.

    Disables MULTICCD on every model; on the end-effector (mocap) models also sets the weld
    torque scale (``eq_data[:, 10]``) to 3.75. Idempotent.
    """
    if hasattr(mujoco.mjtDisableBit, "mjDSBL_MULTICCD"):  # MuJoCo 4: on unless disabled
        physics.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_MULTICCD)
    else:  # MuJoCo 3: an enable flag, off unless a model turns it on
        physics.model.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_MULTICCD)
    if end_effector:
        physics.model.eq_data[:, 10] = EE_WELD_TORQUESCALE


def fast_rendering(physics: Any) -> None:
    """No shadows, no multisampling: several times faster offscreen rendering on a CPU."""
    physics.model.light_castshadow[:] = 0
    physics.model.vis.quality.offsamples = 0


class _SceneMixin:
    """Object pose set per reset (no global), and only the observations that were asked for."""

    object_pose: np.ndarray
    cameras: tuple[str, ...] = ()
    image_size: tuple[int, int] = (480, 640)

    def initialize_episode(self, physics: Any) -> None:
        with physics.reset_context():
            physics.named.data.qpos[:16] = START_ARM_POSE
            np.copyto(physics.data.ctrl, START_ARM_POSE)
            physics.named.data.qpos[-len(self.object_pose) :] = self.object_pose
        BimanualViperXTask.initialize_episode(self, physics)  # skips gym-aloha's global-pose version

    def get_observation(self, physics: Any) -> dict[str, Any]:
        obs = {
            "qpos": self.get_qpos(physics),
            "qvel": self.get_qvel(physics),
            "env_state": self.get_env_state(physics),
        }
        if self.cameras:
            h, w = self.image_size
            obs["images"] = {cam: physics.render(height=h, width=w, camera_id=cam) for cam in self.cameras}
        return obs


class _TransferCube(_SceneMixin, TransferCubeTask):
    pass


class _Insertion(_SceneMixin, InsertionTask):
    pass


TASKS = {
    "transfer_cube": ("bimanual_viperx_transfer_cube.xml", _TransferCube, 7),
    "insertion": ("bimanual_viperx_insertion.xml", _Insertion, 14),
}
# What recorded demonstrations store as their language instruction (HDF5 attribute, LeRobot task).
INSTRUCTIONS = {
    "transfer_cube": "pick up the cube and hand it to the other arm",
    "insertion": "pick up the peg and the socket and insert the peg into the socket",
}


def sample_object_pose(task: str, seed: int | None) -> np.ndarray:
    """gym-aloha's pose sampler for ``task``: cube (7,), or peg and socket (14,)."""
    if task == "transfer_cube":
        return sample_box_pose(seed)
    return np.concatenate(sample_insertion_pose(seed))


class AlohaEnv(gym.Env):
    """ALOHA bimanual task in joint space, following the gymnasium API.

    Parameters
    ----------
    task : {"transfer_cube", "insertion"}
    obs : {"state", "pixels"}
        ``"state"``: ``qpos`` (14,), ``qvel`` (14,), ``env_state`` (7,) or (14,) object pose(s).
        ``"pixels"``: the same plus ``images[camera]`` uint8 (H, W, 3) for each of ``cameras``.
    cameras : tuple of str
        Cameras to render with ``obs="pixels"`` (``"top"``, ``"angle"``, ``"front_close"``...).
    image_size : (H, W)
    seed : int, optional
        Seed of the first reset when ``reset`` is called without one.
    """

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        task: str = "transfer_cube",
        obs: str = "state",
        cameras: tuple[str, ...] = ("top",),
        image_size: tuple[int, int] = (480, 640),
        seed: int | None = None,
    ) -> None:
        if task not in TASKS:
            raise ValueError(f"`task` expected one of {sorted(TASKS)}, got {task!r}")
        if obs not in ("state", "pixels"):
            raise ValueError(f"`obs` expected 'state' or 'pixels', got {obs!r}")
        if obs == "pixels" and not cameras:
            raise ValueError("`cameras` expected at least one camera with obs='pixels'")
        image_size = check_image_size(image_size)
        xml, task_cls, pose_dim = TASKS[task]
        self.task_name, self.obs_type = task, obs
        self._seed = seed  # used by the first reset without a seed only

        check_arg("seed", seed, int | None, ge=0)
        physics = dm_mujoco.Physics.from_xml_path(str(ASSETS_DIR / xml))
        known = [physics.model.id2name(i, "camera") for i in range(physics.model.ncam)]
        unknown = [c for c in (cameras if obs == "pixels" else ()) if c not in known]
        if unknown:
            raise ValueError(f"`cameras` expected names among {known}, got {unknown}")
        apply_physics_fixes(physics)
        fast_rendering(physics)
        self._task = task_cls()
        self._task.cameras = tuple(cameras) if obs == "pixels" else ()
        self._task.image_size = tuple(image_size)
        self._env = control.Environment(
            physics, self._task, float("inf"), control_timestep=DT, n_sub_steps=None, flat_observation=False
        )
        self.max_reward = self._task.max_reward
        self._steps = 0
        joint = spaces.Box(-np.inf, np.inf, (ACTION_DIM,), np.float64)
        fields = {"qpos": joint, "qvel": joint, "env_state": spaces.Box(-np.inf, np.inf, (pose_dim,), np.float64)}
        if obs == "pixels":
            h, w = image_size
            fields["images"] = spaces.Dict({c: spaces.Box(0, 255, (h, w, 3), np.uint8) for c in cameras})
        self.observation_space = spaces.Dict(fields)
        self.action_space = spaces.Box(-np.inf, np.inf, (ACTION_DIM,), np.float64)

    @property
    def physics(self) -> Any:
        return self._env.physics

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Reset with the object pose drawn from ``seed`` (or ``options["object_pose"]``)."""
        super().reset(seed=seed)
        seed = self._seed if seed is None else seed
        if seed is None:  # reproducible through gymnasium's own seeding of np_random
            seed = int(self.np_random.integers(2**31))
        pose = (options or {}).get("object_pose")
        self._task.object_pose = (
            sample_object_pose(self.task_name, seed) if pose is None else np.asarray(pose, dtype=np.float64)
        )
        self._steps, self._seed = 0, None
        timestep = self._env.reset()
        return self._format(timestep.observation), {"is_success": False, "object_pose": self._task.object_pose.copy()}

    def step(self, action: np.ndarray) -> tuple[dict, float, bool, bool, dict]:
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (ACTION_DIM,):
            raise ValueError(f"`action` expected shape ({ACTION_DIM},), got {action.shape}")
        if not np.isfinite(action).all():
            raise ValueError("`action` expected finite joint positions, got NaN or inf")
        timestep = self._env.step(action)
        self._steps += 1
        reward = float(timestep.reward)
        success = reward >= self.max_reward
        truncated = self._steps >= EPISODE_STEPS and not success
        return self._format(timestep.observation), reward, success, truncated, {"is_success": success}

    def render(self) -> np.ndarray:
        h, w = self._task.image_size
        return self.physics.render(height=h, width=w, camera_id=(self._task.cameras or ("top",))[0])

    def _format(self, raw: dict) -> dict:
        obs = {k: np.asarray(raw[k], dtype=np.float64).copy() for k in ("qpos", "qvel", "env_state")}
        if "images" in raw:
            obs["images"] = {k: v.copy() for k, v in raw["images"].items()}
        return obs

    def close(self) -> None:
        """Free the offscreen renderer now rather than at interpreter exit (which can print a traceback)."""
        self.physics.free()


def make_env(
    task: str,
    obs: str = "state",
    cameras: tuple[str, ...] = ("top",),
    image_size: tuple[int, int] = (480, 640),
    seed: int | None = None,
) -> AlohaEnv:
    """An :class:`AlohaEnv` (see there for the arguments)."""
    return AlohaEnv(task, obs, cameras, image_size, seed)
