# ruff: noqa: RUF005  (waypoints are numpy array + offset list: elementwise, not list concatenation)
"""Scripted bimanual demonstrations for the ALOHA tasks, made the way ACT made them.

1. An open-loop waypoint policy, built at ``t = 0`` from the initial mocap poses and the object
   pose, drives the end-effector (mocap) version of the task; xyz, quaternion and gripper are
   linearly interpolated between waypoints every step (optional uniform xyz noise on the
   waypoints makes demonstrations vary).
2. Its joint trajectory (grippers replaced by the normalised *commanded* gripper opening) is
   replayed as actions in the joint-space environment with the same object pose.
3. An episode counts when the replay reaches the task's maximum reward.

Waypoint times and offsets follow ACT's description of its scripted policies (transfer: meet
at (0, 0.5, 0.25); insertion: meet at (0, 0.5, 0.15), 7.15 mm lift of the peg).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from gym_aloha.constants import (
    ASSETS_DIR,
    DT,
    PUPPET_GRIPPER_POSITION_CLOSE,
    PUPPET_GRIPPER_POSITION_OPEN,
)
from gym_aloha.tasks.sim_end_effector import (
    BimanualViperXEndEffectorTask,
    InsertionEndEffectorTask,
    TransferCubeEndEffectorTask,
)
from scipy.spatial.transform import Rotation

from beast.envs.aloha import (
    EPISODE_STEPS,
    AlohaEnv,
    apply_physics_fixes,
    sample_object_pose,
)
from beast.envs.builtin import _OpenLoop

__all__ = ["Demonstration", "ScriptedPolicy", "WaypointPolicy", "record_episode", "scripted_joint_trajectory"]


def _rotate(quat_wxyz: np.ndarray, axis: str, degrees: float) -> np.ndarray:
    """``quat * rotation(axis, degrees)`` as wxyz (rotation in the gripper's own frame)."""
    r = Rotation.from_quat(quat_wxyz, scalar_first=True) * Rotation.from_euler(axis, degrees, degrees=True)
    return r.as_quat(scalar_first=True)


def _about(axis: str, degrees: float) -> np.ndarray:
    return Rotation.from_euler(axis, degrees, degrees=True).as_quat(scalar_first=True)


@dataclass
class Waypoint:
    t: int
    xyz: np.ndarray
    quat: np.ndarray  # wxyz
    gripper: float  # normalised opening, 0 closed, 1 open


def _transfer_cube(left0: np.ndarray, right0: np.ndarray, env_state: np.ndarray):
    cube = env_state[:3]
    meet = np.array([0.0, 0.5, 0.25])
    pick = _rotate(right0[3:], "y", -60)
    hand_over = _about("x", 90)
    identity = np.array([1.0, 0, 0, 0])
    left = [
        (0, left0[:3], left0[3:], 0),
        (100, meet + [-0.1, 0, -0.02], hand_over, 1),
        (260, meet + [0.02, 0, -0.02], hand_over, 1),
        (310, meet + [0.02, 0, -0.02], hand_over, 0),
        (360, meet + [-0.1, 0, -0.02], identity, 0),
        (400, meet + [-0.1, 0, -0.02], identity, 0),
    ]
    right = [
        (0, right0[:3], right0[3:], 0),
        (90, cube + [0, 0, 0.08], pick, 1),
        (130, cube + [0, 0, -0.015], pick, 1),
        (170, cube + [0, 0, -0.015], pick, 0),
        (200, meet + [0.05, 0, 0], pick, 0),
        (220, meet, pick, 0),
        (310, meet, pick, 1),
        (360, meet + [0.1, 0, 0], pick, 1),
        (400, meet + [0.1, 0, 0], pick, 1),
    ]
    return left, right


def _insertion(left0: np.ndarray, right0: np.ndarray, env_state: np.ndarray):
    peg, socket = env_state[:3], env_state[7:10]
    meet = np.array([0.0, 0.5, 0.15])
    lift = 0.00715
    pick_left = _rotate(left0[3:], "y", 60)
    pick_right = _rotate(right0[3:], "y", -60)
    left = [
        (0, left0[:3], left0[3:], 0),
        (120, socket + [0, 0, 0.08], pick_left, 1),
        (170, socket + [0, 0, -0.03], pick_left, 1),
        (220, socket + [0, 0, -0.03], pick_left, 0),
        (285, meet + [-0.1, 0, 0], pick_left, 0),
        (340, meet + [-0.05, 0, 0], pick_left, 0),
        (400, meet + [-0.05, 0, 0], pick_left, 0),
    ]
    right = [
        (0, right0[:3], right0[3:], 0),
        (120, peg + [0, 0, 0.08], pick_right, 1),
        (170, peg + [0, 0, -0.03], pick_right, 1),
        (220, peg + [0, 0, -0.03], pick_right, 0),
        (285, meet + [0.1, 0, lift], pick_right, 0),
        (340, meet + [0.05, 0, lift], pick_right, 0),
        (400, meet + [0.05, 0, lift], pick_right, 0),
    ]
    return left, right


SCRIPTS = {"transfer_cube": _transfer_cube, "insertion": _insertion}


class WaypointPolicy:
    """Open-loop end-effector policy: 16-D actions [L xyz, L quat, L grip, R xyz, R quat, R grip].

    Parameters
    ----------
    task : {"transfer_cube", "insertion"}
    first_obs : dict
        First observation of the end-effector task (``mocap_pose_left/right``, ``env_state``).
    noise : float
        Half-width in metres of uniform noise added to every waypoint's xyz but the first.
    rng : numpy.random.Generator, optional
    """

    def __init__(self, task: str, first_obs: dict, noise: float = 0.0, rng: np.random.Generator | None = None):
        rng = rng or np.random.default_rng()
        left, right = SCRIPTS[task](
            np.asarray(first_obs["mocap_pose_left"]), np.asarray(first_obs["mocap_pose_right"]), first_obs["env_state"]
        )
        self.arms = []
        for waypoints in (left, right):
            arm = []
            for i, (t, xyz, quat, grip) in enumerate(waypoints):
                xyz = np.asarray(xyz, dtype=np.float64)
                if noise and i > 0:
                    xyz = xyz + rng.uniform(-noise, noise, 3)
                arm.append(Waypoint(t, xyz, np.asarray(quat, dtype=np.float64), float(grip)))
            self.arms.append(arm)

    @staticmethod
    def _interpolate(arm: list[Waypoint], t: int) -> np.ndarray:
        nxt = next(i for i, w in enumerate(arm) if w.t >= t) if t <= arm[-1].t else len(arm) - 1
        cur = max(nxt - 1, 0)
        a, b = arm[cur], arm[nxt]
        frac = 0.0 if b.t == a.t else (t - a.t) / (b.t - a.t)
        lerp = lambda x, y: x + frac * (y - x)  # noqa: E731
        return np.concatenate([lerp(a.xyz, b.xyz), lerp(a.quat, b.quat), [lerp(a.gripper, b.gripper)]])

    def __call__(self, t: int) -> np.ndarray:
        return np.concatenate([self._interpolate(arm, t) for arm in self.arms])


class _EndEffectorScene:
    """End-effector task with the object pose set per episode (gym-aloha samples it unseeded)."""

    object_pose: np.ndarray

    def initialize_episode(self, physics: Any) -> None:
        self.initialize_robots(physics)
        physics.data.qpos[16 : 16 + len(self.object_pose)] = self.object_pose
        BimanualViperXEndEffectorTask.initialize_episode(self, physics)

    def get_observation(self, physics: Any) -> dict:
        return {
            "qpos": self.get_qpos(physics),
            "env_state": self.get_env_state(physics),
            "mocap_pose_left": np.concatenate([physics.data.mocap_pos[0], physics.data.mocap_quat[0]]),
            "mocap_pose_right": np.concatenate([physics.data.mocap_pos[1], physics.data.mocap_quat[1]]),
            "gripper_ctrl": physics.data.ctrl.copy(),
        }


class _TransferCubeEE(_EndEffectorScene, TransferCubeEndEffectorTask):
    pass


class _InsertionEE(_EndEffectorScene, InsertionEndEffectorTask):
    pass


EE_TASKS = {
    "transfer_cube": ("bimanual_viperx_end_effector_transfer_cube.xml", _TransferCubeEE),
    "insertion": ("bimanual_viperx_end_effector_insertion.xml", _InsertionEE),
}


def _normalize_gripper_ctrl(ctrl: float) -> float:
    return (ctrl - PUPPET_GRIPPER_POSITION_CLOSE) / (PUPPET_GRIPPER_POSITION_OPEN - PUPPET_GRIPPER_POSITION_CLOSE)


def scripted_joint_trajectory(
    task: str, object_pose: np.ndarray, noise: float = 0.0, rng: np.random.Generator | None = None
) -> tuple[np.ndarray, float]:
    """Run the waypoint policy in the end-effector task; return joint actions (400, 14) and its max reward."""
    xml, task_cls = EE_TASKS[task]
    physics = dm_mujoco.Physics.from_xml_path(str(ASSETS_DIR / xml))
    apply_physics_fixes(physics, end_effector=True)
    ee_task = task_cls()
    ee_task.object_pose = np.asarray(object_pose, dtype=np.float64)
    env = control.Environment(
        physics, ee_task, float("inf"), control_timestep=DT, n_sub_steps=None, flat_observation=False
    )
    ts = env.reset()
    policy = WaypointPolicy(task, ts.observation, noise, rng)
    joints, best = [], 0.0
    for t in range(EPISODE_STEPS):
        ts = env.step(policy(t))
        best = max(best, float(ts.reward))
        qpos = ts.observation["qpos"].copy()
        ctrl = ts.observation["gripper_ctrl"]
        qpos[6], qpos[13] = _normalize_gripper_ctrl(ctrl[0]), _normalize_gripper_ctrl(ctrl[2])
        joints.append(qpos)
    physics.free()
    return np.array(joints), best


@dataclass
class Demonstration:
    """One replayed episode in ACT's layout; ``success`` when its max reward is the task's maximum."""

    qpos: np.ndarray  # (400, 14) observed before each action
    qvel: np.ndarray  # (400, 14)
    env_state: np.ndarray  # (400, 7) or (400, 14)
    action: np.ndarray  # (400, 14)
    images: dict[str, np.ndarray]  # camera -> (400, H, W, 3) uint8
    rewards: np.ndarray  # (400,)
    object_pose: np.ndarray
    success: bool


def record_episode(
    task: str,
    seed: int,
    *,
    obs: str = "state",
    cameras: tuple[str, ...] = ("top",),
    image_size: tuple[int, int] = (480, 640),
    noise: float = 0.0,
) -> Demonstration:
    """Script, replay and record one episode; the seed fixes the object pose and the waypoint noise."""
    pose = sample_object_pose(task, seed)
    actions, _ = scripted_joint_trajectory(task, pose, noise, np.random.default_rng(seed))
    env = AlohaEnv(task, obs, cameras, image_size)
    ob, _ = env.reset(seed=seed)
    frames: dict[str, list] = {"qpos": [], "qvel": [], "env_state": []}
    images: dict[str, list] = {c: [] for c in env._task.cameras}
    rewards = []
    for action in actions:
        for key in frames:
            frames[key].append(ob[key])
        for cam in images:
            images[cam].append(ob["images"][cam])
        ob, reward, *_ = env.step(action)
        rewards.append(reward)
    env.close()
    rewards = np.array(rewards)
    return Demonstration(
        np.array(frames["qpos"]),
        np.array(frames["qvel"]),
        np.array(frames["env_state"]),
        actions,
        {c: np.array(v, dtype=np.uint8) for c, v in images.items()},
        rewards,
        pose,
        bool(rewards.max() >= env.max_reward),
    )


class ScriptedPolicy(_OpenLoop):
    """Oracle: the scripted joint trajectory for the object pose seen at reset (scores like the demos)."""

    def __init__(self, task: str, chunk_size: int = 100, replan_every: int | None = None) -> None:
        super().__init__(chunk_size, replan_every)
        self.task = task

    def _make_plan(self, obs: dict[str, Any]) -> np.ndarray:
        return scripted_joint_trajectory(self.task, obs["env_state"])[0]
