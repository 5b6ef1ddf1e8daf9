"""The study runner: its file, its convergence rule, and a tiny study run, interrupted and resumed."""

from __future__ import annotations

import json

import pytest

from beast.experiments.study import StudySettings, converged, run_study, summary


def _point(step, success, low, high):
    return {"step": step, "success": success, "ci95": [low, high], "episodes": 100}


def test_converged_needs_overlapping_last_points_and_a_flat_loss():
    flat = [(s, 1.0 - 0.01 * s / 1000) for s in range(100, 10001, 100)]  # 1 % over the whole run
    falling = [(s, 2.0 - s / 10000) for s in range(100, 10001, 100)]  # a third over the last quarter
    close = [_point(5000, 0.50, 0.40, 0.60), _point(10000, 0.55, 0.45, 0.64)]
    apart = [_point(5000, 0.20, 0.13, 0.29), _point(10000, 0.55, 0.45, 0.64)]
    assert converged(close, flat) and not converged(apart, flat) and not converged(close, falling)
    assert not converged(close[:1], flat) and not converged(close, [])


def test_study_file_errors_name_the_field(tmp_path):
    base = {"suite": "aloha/transfer_cube", "data": "d.h5", "arms": {"a": {"policy": "act"}}}
    assert StudySettings.from_dict(base).curve_steps == [5000, 10000, 15000, 20000]
    with pytest.raises(ValueError, match=r"`final` .* expected episodes apart from `curve`"):
        StudySettings.from_dict({**base, "final": {"seed": 1005, "episodes": 10}})
    with pytest.raises(ValueError, match=r"arms\.a"):
        StudySettings.from_dict({**base, "arms": {"a": {"policy": "act", "bogus": 1}}})
    with pytest.raises(ValueError, match="`arms` expected at least one arm"):
        StudySettings.from_dict({**base, "arms": {}})
    with pytest.raises(ValueError, match="`seeds` expected distinct"):
        StudySettings.from_dict({**base, "seeds": [0, 0]})


def test_summary_gives_a_t_interval_across_seeds():
    runs = [{"arm": "a", "seed": s, "final": {"success": v}, "converged": True, "params": 10}
            for s, v in enumerate([0.5, 0.6, 0.7])]  # fmt: skip
    (row,) = summary(runs)
    assert row["mean"] == pytest.approx(0.6) and row["seeds"] == 3
    half = 4.302652729911275 * 0.1 / 3**0.5  # t(0.975, 2) * sd / sqrt(n)
    assert row["seed_ci95"] == pytest.approx([0.6 - half, 0.6 + half])


@pytest.mark.slow
def test_a_tiny_study_runs_resumes_and_keeps_what_it_recorded(demos_h5, tmp_path):
    pytest.importorskip("gym_aloha", reason="needs the [sim] extra")
    spec = {
        "name": "tiny", "suite": "aloha/transfer_cube", "data": str(demos_h5), "out": str(tmp_path / "out"),
        "results": str(tmp_path / "results.json"), "steps": 4, "eval_every": 2, "seeds": [0], "lanes": 2,
        "curve": {"seed": 1000, "episodes": 1}, "final": {"seed": 1010, "episodes": 1},
        "common": ["policy.chunk_size=10", "policy.d_model=16", "policy.n_layer=1", "policy.n_head=2",
                   "train.batch_size=2", "train.log_every=1"],
        "arms": {"per-step": {"policy": "beast-d", "overrides": ["policy.tokenizer=binning",
                                                                  "policy.decoding=regression"]},
                 "beast-pd": {"policy": "beast-d", "overrides": ["policy.tokenizer.num_basis=5"]}},
    }  # fmt: skip
    settings = StudySettings.from_dict(spec)
    run_study(settings)
    data = json.loads((tmp_path / "results.json").read_text())
    assert (tmp_path / "results.png").is_file() and data["study"]["name"] == "tiny"
    runs = {r["arm"]: r for r in data["runs"]}
    for run in runs.values():
        assert [p["step"] for p in run["curve"]] == [2, 4] and run["final"]["init_states"] == [1010, 1010]
        assert run["params"] > 0 and run["shared_backbone"] and run["batch_size"] == 2 and "converged" in run
    assert runs["per-step"]["reconstruction"] is None  # per-step regression predicts the actions themselves
    assert 0 < runs["beast-pd"]["reconstruction"]["mse_std_units"] < 0.5
    # on another machine: the run folders are gone, the committed results hold two curve points and no final
    import shutil

    shutil.rmtree(tmp_path / "out")
    runs["beast-pd"]["final"] = None
    (tmp_path / "results.json").write_text(json.dumps(data))
    run_study(settings)
    again = {r["arm"]: r for r in json.loads((tmp_path / "results.json").read_text())["runs"]}
    assert again["per-step"] == runs["per-step"]  # finished: not run again
    assert again["beast-pd"]["curve"] == runs["beast-pd"]["curve"] and again["beast-pd"]["final"] is not None
    assert not (tmp_path / "out" / "beast-pd" / "seed0" / "eval_2").exists()  # the recorded point: not evaluated
    # a longer budget never mixes with runs on the old schedule: the results file and the run folders say so
    with pytest.raises(ValueError, match=r"`results` .* steps=4, the study has steps=6"):
        run_study(StudySettings.from_dict({**spec, "steps": 6}))
    with pytest.raises(RuntimeError, match="4-step schedule, the study's is 6"):
        run_study(StudySettings.from_dict({**spec, "steps": 6, "results": str(tmp_path / "new.json")}))
