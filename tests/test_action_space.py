"""ActionSpace: the action before the first, for absolute and delta actions, stored with data and checkpoints."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
import torch

from beast.action_space import (
    DEFAULT_ACTION_SPACE,
    ActionSpace,
    MissingActionSpaceWarning,
    hold_action,
    start_action,
)
from beast.data import ChunkDataset, Episode, load_demonstrations, read_action_space
from beast.data.hdf5 import ACTION_SPACE_ATTR, write_episodes
from beast.policies.act import BeastACTConfig

METAWORLD_LIKE = ActionSpace(kind="delta", gripper_dims=(3,), gripper_start=(-1.0,), low=(-1.0,) * 4, high=(1.0,) * 4)


def _episodes(n=2, steps=12, action_dim=4, state_dim=4, seed=0):
    rng = np.random.default_rng(seed)
    return [
        dict(action=rng.uniform(-1, 1, (steps, action_dim)), qpos=rng.normal(size=(steps, state_dim)) + 5.0,
             env_state=rng.normal(size=(steps, 3)))
        for _ in range(n)
    ]  # fmt: skip


def test_absolute_start_is_the_pose_and_delta_start_is_zero_motion_with_the_gripper_at_rest():
    state = np.array([0.1, 0.6, 0.2, 1.0, 9.0])
    np.testing.assert_array_equal(start_action(DEFAULT_ACTION_SPACE, state, 4), state[:4])
    np.testing.assert_array_equal(start_action(ActionSpace(state_index=(4, 0)), state, 2), [9.0, 0.1])
    np.testing.assert_array_equal(start_action(METAWORLD_LIKE, state, 4), [0.0, 0.0, 0.0, -1.0])
    batch = torch.tensor([[0.1, 0.6, 0.2, 1.0]] * 3, dtype=torch.float64)
    out = start_action(METAWORLD_LIKE, batch, 4)
    assert out.shape == (3, 4) and out.dtype == torch.float64
    torch.testing.assert_close(out[:, 3], torch.full((3,), -1.0, dtype=torch.float64))
    np.testing.assert_array_equal(hold_action(METAWORLD_LIKE, np.array([0.3, -0.2, 0.1, 1.0])), [0, 0, 0, 1.0])
    np.testing.assert_array_equal(hold_action(DEFAULT_ACTION_SPACE, np.array([0.3, 1.0])), [0.3, 1.0])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(kind="velocity"), "`kind` expected one of"),
        (dict(kind="delta", state_index=(0,)), "applies to absolute actions only"),
        (dict(gripper_dims=(1,), gripper_start=(0.0,)), "`gripper_start` expected one value per gripper"),
        (dict(kind="delta", gripper_dims=(1, 2), gripper_start=(0.0,)), "`gripper_start` expected one value"),
        (dict(low=(0.0,), high=None), "`low`, `high` expected"),
        (dict(low=(1.0,), high=(0.0,)), "low <= high"),
        (dict(gripper_dims=(1, 1)), "distinct"),
    ],
)
def test_bad_action_spaces_are_refused_naming_the_field(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        ActionSpace(**kwargs)


def test_an_absolute_space_must_fit_the_state():
    with pytest.raises(ValueError, match="the state has 3 values: declare"):
        DEFAULT_ACTION_SPACE.check(action_dim=4, state_dim=3)
    with pytest.raises(ValueError, match="the state has 3 values"):
        BeastACTConfig(
            state_dim=3, action_dim=4, chunk_size=10, tokenizer={"name": "beast", "num_basis": 5}, env_state_dim=2
        )
    BeastACTConfig(state_dim=3, action_dim=4, chunk_size=10, tokenizer={"name": "beast", "num_basis": 5},
                   env_state_dim=2, action_space=ActionSpace(kind="delta"))  # fmt: skip


def test_policy_configs_store_the_action_space_and_read_old_ones_as_absolute():
    cfg = BeastACTConfig(state_dim=4, action_dim=4, chunk_size=10, tokenizer={"name": "beast", "num_basis": 5},
                         env_state_dim=2, action_space=METAWORLD_LIKE)  # fmt: skip
    data = json.loads(json.dumps(cfg.to_dict()))
    assert data["action_space"]["kind"] == "delta"
    assert BeastACTConfig.from_dict(data) == cfg
    del data["action_space"]
    assert BeastACTConfig.from_dict(data).action_space == DEFAULT_ACTION_SPACE
    data["action_space"] = {"kind": "delta", "gripper_start": [1.0]}
    with pytest.raises(ValueError, match="`action_space`: `gripper_start` expected"):
        BeastACTConfig.from_dict(data)


def test_training_batches_start_delta_episodes_from_zero_motion_and_absolute_ones_from_the_pose():
    episodes = [Episode(e["action"], e["qpos"], e["env_state"]) for e in _episodes()]
    delta = ChunkDataset(episodes, 5, action_space=METAWORLD_LIKE)
    absolute = ChunkDataset(episodes, 5)
    rows = np.array([0, 3, len(episodes[0])])  # t = 0, t = 3 of episode 0, t = 0 of episode 1
    b_delta, b_abs = delta.batch(rows), absolute.batch(rows)
    np.testing.assert_allclose(b_delta["prev_action"][0], [0, 0, 0, -1.0])
    np.testing.assert_allclose(b_delta["prev_action"][2], [0, 0, 0, -1.0])
    np.testing.assert_allclose(b_delta["prev_action"][1], episodes[0].action[2])  # mid-episode: the last action
    np.testing.assert_allclose(b_abs["prev_action"][0], episodes[0].qpos[0])
    np.testing.assert_allclose(b_abs["prev_action"][1], episodes[0].action[2])


def test_hdf5_and_lerobot_data_carry_their_action_space(tmp_path):
    from beast.data.lerobot import hdf5_to_lerobot_v3

    attrs = {ACTION_SPACE_ATTR: METAWORLD_LIKE.to_json(), "fps": 80, "benchmark": "metaworld", "robot_type": "sawyer"}
    path = write_episodes(tmp_path / "d.h5", _episodes(), attrs)
    assert read_action_space(path) == METAWORLD_LIKE
    root = hdf5_to_lerobot_v3(path, tmp_path / "lerobot")
    info = json.loads((root / "meta/info.json").read_text())
    assert info["beast_action_space"]["kind"] == "delta" and info["robot_type"] == "sawyer"  # the benchmark's
    assert read_action_space(root) == METAWORLD_LIKE
    assert len(load_demonstrations(root)) == 2


def test_data_without_an_action_space_gets_the_default_and_a_warning(tmp_path):
    path = write_episodes(tmp_path / "plain.h5", _episodes(), {})
    with pytest.warns(MissingActionSpaceWarning, match="declares no action space"):
        assert read_action_space(path) == DEFAULT_ACTION_SPACE
    bad = write_episodes(tmp_path / "bad.h5", _episodes(), {ACTION_SPACE_ATTR: '{"kind": "joint"}'})
    with pytest.raises(ValueError, match=r"bad.h5 attribute 'action_space': `kind` expected one of"):
        read_action_space(bad)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_action_space(write_episodes(tmp_path / "ok.h5", _episodes(), {ACTION_SPACE_ATTR: "{}"}))


def test_both_benchmarks_declare_their_action_space():
    pytest.importorskip("gym_aloha")
    from beast.envs import aloha, metaworld

    assert aloha.ACTION_SPACE.kind == "absolute" and aloha.ACTION_SPACE.gripper_dims == (6, 13)
    assert metaworld.ACTION_SPACE.kind == "delta" and metaworld.ACTION_SPACE.gripper_start == (-1.0,)


def test_the_command_line_warns_on_one_line_and_refuses_a_checkpoint_of_another_action_space(tmp_path, capsys):
    """Data without an action space: one `warning:` line; a 4-D delta checkpoint on ALOHA: refused at once."""
    pytest.importorskip("gym_aloha")
    from beast.cli import main

    plain = write_episodes(tmp_path / "plain.h5", _episodes(n=3, steps=15), {"fps": 80})
    tiny = ["--policy", "beast-act", "--steps", "1", "train.batch_size=4", "policy.chunk_size=6", "policy.num_basis=5",
            "policy.hidden_dim=16", "policy.n_heads=2", "policy.dim_feedforward=32", "policy.n_encoder_layers=1",
            "policy.n_decoder_layers=1", "policy.n_vae_encoder_layers=1"]  # fmt: skip
    assert main(["train", "--data", str(plain), "--out", str(tmp_path / "plain_run"), *tiny]) == 0
    warned = [line for line in capsys.readouterr().err.splitlines() if "declares no action space" in line]
    assert len(warned) == 1 and warned[0].startswith("warning: ")
    attrs = {ACTION_SPACE_ATTR: METAWORLD_LIKE.to_json()}
    delta = write_episodes(tmp_path / "delta.h5", _episodes(n=3, steps=15), attrs)
    assert main(["train", "--data", str(delta), "--out", str(tmp_path / "run"), *tiny]) == 0
    assert json.loads((tmp_path / "run" / "config.json").read_text())["policy"]["action_space"]["kind"] == "delta"
    capsys.readouterr()
    code = main(["eval", "--checkpoint", str(tmp_path / "run"), "--task", "aloha/transfer_cube", "--episodes", "1",
                 "--out", str(tmp_path / "ev")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "trained for 4-D delta actions; aloha has 14-D absolute actions" in err
    assert not (tmp_path / "ev").exists()
