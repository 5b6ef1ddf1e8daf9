"""Meta-World v3 with LeRobot's conventions: observations, seeded scenes, the experts, demonstrations, suites."""

import json

import numpy as np
import pytest

import beast.envs  # noqa: F401  (chooses the headless GL backend before metaworld imports mujoco)

pytest.importorskip("metaworld")

from beast.data import load_demonstrations
from beast.envs import metaworld as mw
from beast.envs.benchmark import get_benchmark, resolve
from beast.envs.evaluation import evaluate
from beast.envs.recording import record_demonstrations


def test_suites_groups_and_instructions():
    assert len(mw.SUITES["mt50"]) == 50 and len(mw.SUITES["mt10"]) == 10
    assert {k: len(v) for k, v in mw.GROUPS.items()} == {"easy": 28, "medium": 11, "hard": 6, "very_hard": 5}
    assert sorted(sum(mw.GROUPS.values(), ())) == list(mw.SUITES["mt50"])
    assert set(mw.SUITES["mt10"]) <= set(mw.SUITES["mt50"])
    assert mw.INSTRUCTIONS["pick-place-v3"] == "Pick and place a puck to a goal"
    assert len(set(mw.INSTRUCTIONS.values())) == 49  # push-v3 and push-back-v3 share theirs, as in LeRobot
    assert resolve("metaworld-mt10")[1:] == (mw.SUITES["mt10"], True)
    assert resolve("metaworld/hard")[1] == mw.GROUPS["hard"]
    assert resolve("metaworld/pick-place-v3")[1:] == (("pick-place-v3",), False)
    with pytest.raises(ValueError, match="`task` expected a metaworld task or suite"):
        resolve("metaworld/mt45")


def test_observations_actions_and_seeded_scenes():
    env = mw.make_env("metaworld/pick-place-v3", obs="pixels", image_size=(32, 48))
    obs, info = env.reset(seed=3)
    assert obs["qpos"].shape == (4,) and obs["env_state"].shape == (39,)
    np.testing.assert_array_equal(obs["qpos"], obs["env_state"][:4])
    image = obs["images"]["corner2"]
    assert image.shape == (32, 48, 3) and image.dtype == np.uint8 and image.std() > 5
    assert info["instruction"] == "Pick and place a puck to a goal"
    again = mw.make_env("pick-place-v3").reset(seed=3)[0]
    np.testing.assert_array_equal(again["env_state"], obs["env_state"])  # the seed names the scene
    assert not np.array_equal(env.reset(seed=4)[0]["env_state"], obs["env_state"])
    obs, reward, terminated, truncated, info = env.step(np.array([0.0, 0.0, 0.5, 2.0]))  # clipped to [-1, 1]
    assert isinstance(reward, float) and not terminated and not truncated
    np.testing.assert_array_equal(obs["images"]["corner2"], env.render())  # the image of the current state
    assert "images" not in env.step(np.zeros(4), render=False)[0]  # an observation nobody reads: not rendered
    with pytest.raises(ValueError, match=r"`action` expected shape \(4,\)"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0, 0, 0]))
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"task": "pick-place-v2"}, "`task` expected a Meta-World v3 task"),
        ({"task": "reach-v3", "obs": "rgb"}, "`obs` expected"),
        ({"task": "reach-v3", "obs": "pixels", "camera": "top"}, "`camera` expected one of"),
        ({"task": "reach-v3", "image_size": (0, 4)}, "`image_size` expected"),
        ({"task": "reach-v3", "seed": -1}, "`seed` expected"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        mw.make_env(**kwargs)


def test_demonstrations_keep_successes_with_their_instructions(tmp_path):
    out = tmp_path / "mw.h5"
    counts = record_demonstrations("metaworld", ["reach-v3", "push-v3"], 2, out, progress=False)
    assert counts == {"reach-v3": {"kept": 2, "attempts": 2}, "push-v3": {"kept": 2, "attempts": 2}}
    demos = load_demonstrations(out)
    assert [d.task for d in demos] == ["Reach a goal position"] * 2 + ["Push the puck to a goal"] * 2
    for d in demos:
        assert d.action.shape[1] == 4 and d.qpos.shape[1] == 4 and d.env_state.shape[1] == 39
        assert np.abs(d.action).max() <= 1 and len(d) < mw.EPISODE_STEPS  # up to the success
    bench = get_benchmark("metaworld")
    for k in (0, 1):  # a seed gives the same episode, in a fresh environment or in the one reused per task
        again = bench.demonstration(bench.make_env("reach-v3"), "reach-v3", k)
        np.testing.assert_array_equal(again["action"], demos[k].action)
        np.testing.assert_array_equal(again["env_state"].astype(np.float32), demos[k].env_state)


def test_recording_in_worker_processes_writes_the_same_file(tmp_path):
    import h5py

    serial, parallel = tmp_path / "serial.h5", tmp_path / "parallel.h5"
    tasks = ["reach-v3", "push-v3", "drawer-close-v3"]
    assert record_demonstrations("metaworld", tasks, 2, serial, progress=False) == record_demonstrations(
        "metaworld", tasks, 2, parallel, progress=False, workers=2
    )

    def contents(path):
        out = {}
        with h5py.File(path) as f:
            f.visititems(lambda name, obj: out.update({name: obj[()]}) if isinstance(obj, h5py.Dataset) else None)
            out["attrs"] = {k: v for k, v in f.attrs.items()}
        return out

    a, b = contents(serial), contents(parallel)
    assert a.keys() == b.keys()
    for key in a:
        if key == "attrs":
            assert a[key].keys() == b[key].keys()
            for k in a[key]:
                np.testing.assert_array_equal(a[key][k], b[key][k])
        else:
            np.testing.assert_array_equal(a[key], b[key])


def test_the_oracle_on_a_suite_and_what_it_writes(tmp_path, capsys):
    result = evaluate(mw.ExpertPolicy, ["reach-v3", "drawer-close-v3"], benchmark="metaworld", episodes=2,
                      out_dir=tmp_path)  # fmt: skip
    assert "eval 2 metaworld tasks: 4/4 (100%) 4 successes" in capsys.readouterr().out  # progress, per episode
    assert result["average"] == 1.0 and result["groups"] == {"easy": 1.0}
    assert set(result["per_task"]) == {"reach-v3", "drawer-close-v3"} and len(result["per_episode"]) == 4
    assert json.loads((tmp_path / "eval.json").read_text())["seeds"] == [1000, 1001]
    assert (tmp_path / "eval.png").stat().st_size > 0

    class Still:
        def reset(self):
            pass

        def predict_chunk(self, obs):
            assert obs["task"] == "Reach a goal position"
            return np.zeros((50, 4))

    still = evaluate(lambda task: Still(), "metaworld/reach-v3", episodes=1)
    assert still["average"] == 0.0 and still["per_episode"][0]["steps"] == mw.EPISODE_STEPS


def test_command_line_records_trains_and_evaluates(tmp_path):
    from typer.testing import CliRunner

    from beast.cli import app

    run = CliRunner()
    data = tmp_path / "mw.h5"
    result = run.invoke(app, ["record-demos", "--task", "metaworld/reach-v3", "--episodes", "2", "--out", str(data)])
    assert result.exit_code == 0, result.output
    assert "failures discarded: none" in " ".join(result.output.split())
    bad = run.invoke(
        app, ["record-demos", "--suite", "metaworld-mt10", "--noise", "0.1", "--out", str(tmp_path / "x.h5")]
    )
    assert bad.exit_code == 2 and "--noise" in bad.output
    oracle = run.invoke(app, ["eval", "--task", "metaworld/reach-v3", "--episodes", "1", "--out", str(tmp_path / "ev")])
    assert oracle.exit_code == 0, oracle.output
    assert json.loads((tmp_path / "ev" / "eval.json").read_text())["average"] == 1.0
    fields = ["policy.d_model=32", "policy.n_head=4", "policy.n_layer=1", "policy.chunk_size=10", "policy.num_basis=5"]
    result = run.invoke(app, ["train", "--policy", "beast-flow", "--data", str(data), "--out", str(tmp_path / "run"),
                              "--steps", "2", "train.batch_size=4", "policy.num_flow_steps=2", *fields])  # fmt: skip
    assert result.exit_code == 0, result.output
    args = ["eval", "--checkpoint", str(tmp_path / "run"), "--task", "metaworld/reach-v3", "--episodes", "1",
            "--replan-every", "5", "--out", str(tmp_path / "ev2")]  # fmt: skip
    result = run.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert json.loads((tmp_path / "ev2" / "eval.json").read_text())["per_episode"][0]["steps"] >= 1
    # inference that takes time, on Meta-World's control rate too; BEAST's correction on delta actions
    for strategy in ("beast", "rtc"):
        args = ["eval", "--checkpoint", str(tmp_path / "run"), "--task", "metaworld/reach-v3", "--episodes", "1",
                "--replan-every", "5", "--inference-delay", "2", "--strategy", strategy,
                "--out", str(tmp_path / f"ev_{strategy}")]  # fmt: skip
        result = run.invoke(app, args)
        assert result.exit_code == 0, result.output
        ev = json.loads((tmp_path / f"ev_{strategy}" / "eval.json").read_text())
        assert ev["protocol"]["inference_delay"] == 2 and ev["per_episode"][0]["steps"] >= 1
