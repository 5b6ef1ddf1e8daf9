"""ALOHA as a :class:`~beast.envs.benchmark.Benchmark`: its two tasks, experts and recording (``aloha/<task>``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gym_aloha.constants import DT

from beast.envs.aloha import ACTION_DIM, ACTION_SPACE, EPISODE_STEPS, INSTRUCTIONS, TASKS, AlohaEnv
from beast.envs.benchmark import Benchmark
from beast.envs.scripted import ScriptedPolicy, record_episode

__all__ = ["AlohaBenchmark"]


class _TaskEnv:
    """An :class:`AlohaEnv` as the episode loop of :mod:`beast.envs.benchmark` drives it."""

    def __init__(self, env: AlohaEnv) -> None:
        self.env, self.max_reward = env, env.max_reward

    def reset(self, *, seed: int) -> dict[str, Any]:
        return self.env.reset(seed=seed)[0]

    def step(self, action: np.ndarray, *, render: bool = True) -> tuple[dict[str, Any], float, bool]:
        obs, reward, terminated, truncated, _ = self.env.step(action)
        return obs, reward, terminated or truncated

    def video_frame(self, size: tuple[int, int]) -> np.ndarray:
        return self.env.physics.render(height=size[0], width=size[1], camera_id="top")

    def close(self) -> None:
        self.env.close()


class AlohaBenchmark(Benchmark):
    """ALOHA's two bimanual tasks, absolute joint-position actions at 50 Hz, 400-step episodes, 4 reward stages.

    Experts: ACT's end-effector scripts, replayed in joint space (:mod:`beast.envs.scripted`).
    """

    name = "aloha"
    action_space = ACTION_SPACE
    action_dim = ACTION_DIM
    control_hz = 1.0 / DT
    episode_steps = EPISODE_STEPS
    tasks = tuple(TASKS)
    cameras = ("top",)
    image_size = (120, 160)
    reward_stages = 4
    takes_noise = True

    def make_env(
        self,
        task: str,
        *,
        obs: str = "state",
        cameras: Sequence[str] | None = None,
        image_size: tuple[int, int] | None = None,
    ) -> _TaskEnv:
        cams = tuple(self.cameras if cameras is None else cameras)
        return _TaskEnv(AlohaEnv(self.check_task(task), obs, cams, tuple(image_size or self.image_size)))

    def expert(self, task: str) -> Any:
        return ScriptedPolicy(self.check_task(task))

    def instruction(self, task: str) -> str:
        return INSTRUCTIONS[task]

    def demonstration(self, env: Any, task: str, seed: int, *, noise: float = 0.0) -> dict[str, Any] | None:
        """The end-effector script for the scene of ``seed`` replayed in joint space, all 400 steps (ACT's layout)."""
        inner = env.env
        demo = record_episode(
            task, seed, obs=inner.obs_type, cameras=inner._task.cameras or ("top",),
            image_size=inner._task.image_size, noise=noise,
        )  # fmt: skip
        if not demo.success:
            return None
        return dict(action=demo.action, qpos=demo.qpos, qvel=demo.qvel, env_state=demo.env_state, images=demo.images,
                    task=INSTRUCTIONS[task])  # fmt: skip

    def versions(self) -> dict[str, str]:
        import importlib.metadata as md

        return {p: md.version(p) for p in ("mujoco", "dm-control", "gym-aloha")}
