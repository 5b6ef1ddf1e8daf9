"""ALOHA environments: shapes, seeding, physics fixes (needs the [sim] extra)."""

import numpy as np
import pytest

aloha = pytest.importorskip("beast.envs.aloha", reason="needs the [sim] extra (mujoco, dm-control, gym-aloha)")


@pytest.mark.parametrize(("task", "pose_dim"), [("transfer_cube", 7), ("insertion", 14)])
def test_reset_and_step_shapes(task, pose_dim):
    env = aloha.make_env(task, "state")
    obs, info = env.reset(seed=5)
    assert {k: v.shape for k, v in obs.items()} == {"qpos": (14,), "qvel": (14,), "env_state": (pose_dim,)}
    assert env.observation_space.contains(obs)
    np.testing.assert_allclose(info["object_pose"], aloha.sample_object_pose(task, 5))
    np.testing.assert_allclose(obs["env_state"][:3], info["object_pose"][:3], atol=1e-3)
    obs, reward, terminated, truncated, info = env.step(obs["qpos"])
    assert obs["qpos"].shape == (14,) and reward == 0 and not terminated and not truncated
    assert info == {"is_success": False}
    env.close()


def test_same_seed_same_rollout_and_truncation():
    actions = np.random.default_rng(0).normal(0, 0.05, (aloha.EPISODE_STEPS, 14))
    runs = []
    for seed in (7, 7, 8):
        env = aloha.make_env("transfer_cube", "state")
        obs, _ = env.reset(seed=seed)
        start, traj = obs["qpos"].copy(), []
        for t, a in enumerate(actions):
            obs, _, terminated, truncated, _ = env.step(start + a)
            traj.append(obs["qpos"])
            assert truncated == (t == aloha.EPISODE_STEPS - 1) and not terminated
        runs.append((obs["env_state"], np.array(traj)))
        env.close()
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert not np.allclose(runs[0][0], runs[2][0])


def test_pixels_render_only_what_is_asked():
    env = aloha.make_env("insertion", "pixels", cameras=("top",), image_size=(60, 80))
    obs, _ = env.reset(seed=1)
    assert list(obs["images"]) == ["top"]
    image = obs["images"]["top"]
    assert image.shape == (60, 80, 3) and image.dtype == np.uint8 and image.std() > 5
    obs, *_ = env.step(obs["qpos"])
    assert obs["images"]["top"].shape == (60, 80, 3)
    env.close()


def test_physics_fixes_are_applied():
    import mujoco

    env = aloha.make_env("transfer_cube")
    opt = env.physics.model.opt
    if hasattr(mujoco.mjtDisableBit, "mjDSBL_MULTICCD"):  # MuJoCo 4: a disable flag
        assert opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_MULTICCD)
    else:  # MuJoCo 3: an enable flag, which must stay off
        assert not opt.enableflags & int(mujoco.mjtEnableBit.mjENBL_MULTICCD)
    assert env.physics.model.vis.quality.offsamples == 0
    env.close()


def test_bad_arguments():
    with pytest.raises(ValueError, match="task"):
        aloha.make_env("stack_blocks")
    with pytest.raises(ValueError, match="obs"):
        aloha.make_env("transfer_cube", "rgb")
    env = aloha.make_env("transfer_cube")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"`action` expected shape \(14,\)"):
        env.step(np.zeros(13))
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.full(14, np.nan))
    env.close()


@pytest.mark.parametrize("backend", ["egl", "osmesa"])
def test_triton_is_imported_before_mujocos_egl_setup(backend, tmp_path):
    """Triton imported after dm_control's EGL setup crashes the process; where it is installed, it comes first."""
    import os
    import subprocess
    import sys

    (tmp_path / "triton.py").write_text(
        f"import sys, pathlib\npathlib.Path({str(tmp_path / 'seen')!r}).write_text(str('dm_control' in sys.modules))\n"
    )
    path = f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"
    env = {**os.environ, "MUJOCO_GL": backend, "PYTHONPATH": path}
    module = "beast.envs.aloha" if backend == "egl" else "beast.envs"  # (no OSMesa library here to render with)
    subprocess.run([sys.executable, "-c", f"import {module}"], env=env, check=True, timeout=120)
    seen = tmp_path / "seen"
    if backend == "egl":
        assert seen.read_text() == "False"  # imported, and before dm_control
    else:
        assert not seen.exists()
