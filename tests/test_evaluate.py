"""The evaluation harness on a tiny episode budget (needs [sim])."""

import json
from functools import partial

import numpy as np
import pytest
from typer.testing import CliRunner

pytest.importorskip("gym_aloha", reason="needs the [sim] extra")
pytest.importorskip("beast.envs.benchmark")
from beast.cli import app
from beast.envs.builtin import builtin_policy, load_policy, same_policy
from beast.envs.episode import smoothness, wilson_interval
from beast.envs.evaluation import evaluate


def test_wilson_interval():
    low, high = wilson_interval(8, 10)
    assert low == pytest.approx(0.4902, abs=1e-4) and high == pytest.approx(0.9433, abs=1e-4)
    assert wilson_interval(0, 10)[0] == 0 and wilson_interval(10, 10)[1] == 1
    for trials in range(1, 1001):  # every end on its side of the rate: 100 of 100 once gave 1 - 1e-16 < 1
        for wins in (0, 1, trials // 2, trials - 1, trials):
            low, high = wilson_interval(wins, trials)
            assert 0 <= low <= wins / trials <= high <= 1, (wins, trials)


def test_a_perfect_evaluation_plots_its_interval(tmp_path):
    from beast.envs.evaluation import _plot

    pytest.importorskip("matplotlib")
    low = wilson_interval(100, 100)[0]
    result = {"tasks": ["t"], "per_task": {"t": {"success_rate": 1.0, "success_rate_95ci": [low, 1 - 1e-16]}},
              "benchmark": "b", "episodes_per_task": 100, "average": 1.0}  # fmt: skip
    assert _plot(result, tmp_path / "eval.png") and (tmp_path / "eval.png").stat().st_size > 0


@pytest.mark.slow
def test_oracle_succeeds_and_workers_do_not_change_results(tmp_path):
    make = partial(builtin_policy, "scripted", benchmark="aloha", replan_every=50)
    one = evaluate(make, "transfer_cube", episodes=2, seed=1000, replan_every=50)
    two = evaluate(make, "transfer_cube", episodes=2, seed=1000, replan_every=50, workers=2)
    assert one["success_rate"] == 1.0 and one["reward_stages_reached"]["4"] == 1.0
    strip = lambda r: [{k: v for k, v in e.items() if k != "latency_ms"} for e in r["per_episode"]]  # noqa: E731
    assert strip(one) == strip(two)


def test_mean_replay_scores_low(tmp_path):
    from beast.data.hdf5 import write_episodes
    from beast.envs.scripted import record_episode

    demos = [record_episode("transfer_cube", seed) for seed in (0, 1)]
    path = write_episodes(
        tmp_path / "d.h5",
        [dict(action=d.action, qpos=d.qpos, qvel=d.qvel, env_state=d.env_state) for d in demos],
        {"task": "transfer_cube"},
    )
    result = CliRunner().invoke(
        app,
        ["eval", "--policy", "mean-replay", "--data", str(path), "--episodes", "2", "--out", str(tmp_path / "ev")],
    )
    assert result.exit_code == 0, result.output
    data = json.loads((tmp_path / "ev" / "eval.json").read_text())
    assert data["success_rate"] == 0.0 and len(data["per_episode"]) == 2
    assert data["seeds"] == [1000, 1001]


def test_bad_policy_and_bad_chunks():
    with pytest.raises(ValueError, match="policy"):
        builtin_policy("ppo", "transfer_cube", "aloha")

    class Broken:
        def reset(self):
            pass

        def predict_chunk(self, obs):
            return np.zeros(14)

    with pytest.raises(ValueError, match=r"shape \(T, 14\)"):
        evaluate(lambda task: Broken(), "transfer_cube", episodes=1)


def test_instruction_reaches_the_policy_as_obs_task():
    seen = []

    class Holds:
        def reset(self):
            pass

        def predict_chunk(self, obs):
            seen.append(obs.get("task"))
            return np.repeat(obs["qpos"][None], 200, axis=0)

    result = evaluate(lambda task: Holds(), "transfer_cube", episodes=1, instruction="pick up the cube")
    assert seen == ["pick up the cube"] * 2 and result["instruction"] == "pick up the cube"


def test_sampling_policies_draw_from_the_episode_seed():
    """Flow policies draw noise from torch's generator: each episode starts it at its own seed."""
    import torch

    draws = []

    class Samples:
        def reset(self):
            pass

        def predict_chunk(self, obs):
            draws.append(float(torch.rand(())))
            return np.repeat(obs["qpos"][None], 400, axis=0)

    evaluate(lambda task: Samples(), "transfer_cube", episodes=2, seed=7)
    torch.manual_seed(123)
    evaluate(lambda task: Samples(), "transfer_cube", episodes=1, seed=8)
    expected = [float(torch.rand((), generator=torch.Generator().manual_seed(s))) for s in (7, 8, 8)]
    assert draws == expected


@pytest.mark.slow
def test_videos_of_the_first_episodes(tmp_path):
    import av

    make = partial(builtin_policy, "scripted", benchmark="aloha")
    result = evaluate(make, "transfer_cube", episodes=2, seed=1000, out_dir=tmp_path, videos=1, video_size=(48, 64))
    assert sorted(p.name for p in (tmp_path / "videos").iterdir()) == ["episode_1000.mp4"]
    with av.open(str(tmp_path / "videos" / "episode_1000.mp4")) as container:
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    assert len(frames) == result["per_episode"][0]["steps"] + 1 and frames[0].shape == (48, 64, 3)
    with pytest.raises(ValueError, match="out_dir"):
        evaluate(make, "transfer_cube", episodes=1, videos=1)


def test_eval_loads_a_checkpoint_folder(tmp_path):
    from beast.envs.scripted import ScriptedPolicy
    from beast.policies.checkpoint import register_policy_factory

    register_policy_factory("test-scripted", lambda checkpoint_dir, task, **options: ScriptedPolicy(task))
    (tmp_path / "ckpt").mkdir()
    spec = {"factory": "test-scripted", "kwargs": {"task": "transfer_cube"}}
    (tmp_path / "ckpt" / "policy.json").write_text(json.dumps(spec))
    result = CliRunner().invoke(
        app,
        [
            "eval",
            "--checkpoint",
            str(tmp_path / "ckpt"),
            "--task",
            "transfer_cube",
            "--episodes",
            "1",
            "--out",
            str(tmp_path / "ev"),
        ],
    )
    assert result.exit_code == 0, result.output
    assert json.loads((tmp_path / "ev" / "eval.json").read_text())["success_rate"] == 1.0
    (tmp_path / "ckpt" / "policy.json").write_text(json.dumps({"factory": "beast.nothing:here"}))
    bad = CliRunner().invoke(app, ["eval", "--checkpoint", str(tmp_path / "ckpt"), "--out", str(tmp_path / "ev")])
    assert bad.exit_code == 2 and "policy.json" in bad.output


def test_smoothness_metrics():
    t = np.arange(20)[:, None] * np.ones((1, 14))
    linear = 0.01 * t
    m = smoothness(linear, [10], 50.0, (6, 13))
    assert m["mean_squared_jerk"] == pytest.approx(0, abs=1e-6) and m["step_change"] == pytest.approx(0.01)
    jumped = linear.copy()
    jumped[10:, :6] += 0.5  # a jump into the second chunk on the left arm
    m = smoothness(jumped, [10], 50.0, (6, 13))
    assert m["boundary_jump"] == pytest.approx(0.01 + 0.5 * 6 / 12) and m["mean_squared_jerk"] > 1e6
    gripper_only = linear.copy()
    gripper_only[10:, 6] += 0.5  # grippers are excluded
    assert smoothness(gripper_only, [10], 50.0, (6, 13))["boundary_jump"] == pytest.approx(0.01)


TINY_RUNS = {
    "beast-act": [
        "policy.hidden_dim=32", "policy.n_heads=4", "policy.dim_feedforward=64", "policy.n_encoder_layers=1",
        "policy.n_decoder_layers=1", "policy.n_vae_encoder_layers=1", "policy.chunk_size=20", "policy.num_basis=6",
    ],
    "beast-d": [
        "policy.d_model=32", "policy.n_head=4", "policy.n_layer=1", "policy.chunk_size=20", "policy.num_basis=6",
    ],
    "flow": ["policy.d_model=32", "policy.n_head=4", "policy.n_layer=1", "policy.chunk_size=20",
             "policy.num_flow_steps=2"],
    "beast-flow": ["policy.d_model=32", "policy.n_head=4", "policy.n_layer=1", "policy.chunk_size=20",
                   "policy.num_basis=6", "policy.num_flow_steps=2"],
    # camera images: the simulator renders the top camera at the data's 32x32
    "beast-f": ["policy.vlm=tiny", "policy.vlm_image_size=[64,64]", "policy.chunk_size=20", "policy.num_basis=6"],
}  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("policy", sorted(TINY_RUNS))
def test_trained_checkpoint_through_beast_train_and_eval(policy, demos_h5, tmp_path):
    """`beast train` then `beast eval --checkpoint` on the real simulator (1 short episode)."""
    run = tmp_path / "run"
    tiny = [*TINY_RUNS[policy], "train.batch_size=4", "train.log_every=1"]
    args = ["train", "--policy", policy, "--data", str(demos_h5), "--out", str(run), "--steps", "2", *tiny]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    bad = CliRunner().invoke(app, ["train", "--policy", policy, "--data", str(demos_h5), "--out", str(run)])
    assert bad.exit_code == 2 and "already holds" in " ".join(bad.output.split())
    again = CliRunner().invoke(app, ["train", "--policy", policy, "--data", str(demos_h5), "--out", str(run),
                                     "--resume", "--steps", "2"])  # fmt: skip
    assert again.exit_code == 0 and "already at step 2: nothing to train" in " ".join(again.output.split())
    out = tmp_path / "eval"
    args = ["eval", "--checkpoint", str(run), "--episodes", "1", "--replan-every", "10", "--out", str(out)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    ev = json.loads((out / "eval.json").read_text())
    episode = ev["per_episode"][0]
    assert ev["episodes"] == 1 and (episode["steps"] == 400) != episode["success"]  # early only at success
    assert np.isfinite(ev["mean_squared_jerk"]) and np.isfinite(ev["boundary_jump"])
    # inference that takes time: 70 ms at 50 Hz is 4 control steps, with each policy's own strategies
    for strategy in ("naive", "ensemble", *(("beast",) if policy.startswith("beast") else ()),
                     *(("rtc",) if policy.endswith("flow") else ())):  # fmt: skip
        out = tmp_path / f"eval_{strategy}"
        args = ["eval", "--checkpoint", str(run), "--episodes", "1", "--replan-every", "10", "--latency-ms", "70",
                "--strategy", strategy, "--out", str(out)]  # fmt: skip
        result = CliRunner().invoke(app, args)
        assert result.exit_code == 0, result.output
        ev = json.loads((out / "eval.json").read_text())
        assert ev["protocol"] == {"inference_delay": 4, "strategy": strategy, "replan_every": 10}
        assert ev["per_episode"][0]["steps"] > 10 and np.isfinite(ev["boundary_jump"])
    if not policy.startswith("beast"):
        bad = CliRunner().invoke(app, ["eval", "--checkpoint", str(run), "--episodes", "1", "--replan-every",
                                       "10", "--strategy", "beast", "--out", str(tmp_path / "bad")])  # fmt: skip
        assert bad.exit_code == 2 and "needs a policy that decodes BEAST splines" in " ".join(bad.output.split())


@pytest.mark.slow
def test_workers_after_torch_has_run(demos_h5, tmp_path):
    """Parallel evaluation right after training in the same process (fork after OpenMP used to hang)."""
    import torch

    from beast.training import make_configs, train

    torch.ones(256, 256) @ torch.ones(256, 256)  # start torch's thread pool in this process
    overrides = {"steps": 1, "policy.chunk_size": 20, "policy.num_basis": 6, "policy.hidden_dim": 32,
                 "policy.n_heads": 4, "policy.dim_feedforward": 64}  # fmt: skip
    pcfg, tcfg = make_configs("beast-act", preset="cpu", overrides=overrides)
    train("beast-act", demos_h5, tmp_path / "run", policy_config=pcfg, train_config=tcfg, progress=False)
    make = partial(same_policy, partial(load_policy, str(tmp_path / "run")))
    result = evaluate(make, "transfer_cube", episodes=2, workers=2)
    assert result["episodes"] == 2


@pytest.mark.slow
def test_reused_environments_and_policies_give_the_results_of_fresh_ones(demos_h5, tmp_path, monkeypatch):
    """Each process keeps one environment and policy per task between episodes: the same episodes as fresh ones."""
    from beast.envs import episode as episode_module
    from beast.training import make_configs, train

    overrides = {"steps": 2, "policy.chunk_size": 20, "policy.num_basis": 6, "policy.hidden_dim": 32,
                 "policy.n_heads": 4, "policy.dim_feedforward": 64}  # fmt: skip
    pcfg, tcfg = make_configs("beast-act", preset="cpu", overrides=overrides)
    train("beast-act", demos_h5, tmp_path / "run", policy_config=pcfg, train_config=tcfg, progress=False)
    make = partial(same_policy, partial(load_policy, str(tmp_path / "run"), temporal_ensemble_coeff=0.01))
    strip = lambda r: json.dumps([{k: v for k, v in e.items() if k != "latency_ms"} for e in r["per_episode"]])  # noqa: E731
    reused = evaluate(make, "transfer_cube", episodes=3, seed=7)
    two = evaluate(make, "transfer_cube", episodes=3, seed=7, workers=2)
    made = []
    real_env_for = episode_module._env_for

    def fresh_env(job, bench):  # what evaluation did before: a new environment (and policy) per episode
        episode_module.close_reused()
        made.append(job.seed)
        return real_env_for(job, bench)

    monkeypatch.setattr(episode_module, "_pickled", lambda value: None)  # never the same policy twice
    monkeypatch.setattr(episode_module, "_env_for", fresh_env)
    fresh = evaluate(make, "transfer_cube", episodes=3, seed=7)
    assert len(made) == 3 and strip(reused) == strip(fresh) == strip(two)


def test_render_jobs_split_each_task_so_every_worker_has_a_share():
    from beast.envs.recording import _render_jobs

    episodes = [{"task_name": t} for t in ["a", "a", "a", "b", "a", "b"]]
    assert _render_jobs(episodes, 1) == [("a", [0, 1, 2, 4]), ("b", [3, 5])]
    assert _render_jobs(episodes, 2) == [("a", [0, 1, 2, 4]), ("b", [3, 5])]
    assert _render_jobs(episodes, 4) == [("a", [0, 1]), ("a", [2, 4]), ("b", [3]), ("b", [5])]
    assert sorted(i for _, rows in _render_jobs(episodes, 7) for i in rows) == list(range(6))
