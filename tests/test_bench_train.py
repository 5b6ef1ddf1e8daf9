"""beast bench-train: every candidate timed, the phases, the ratios, the files; bad settings named."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from beast.cli import app
from beast.experiments.train_bench import PHASES, TrainBenchSettings, run_train_benchmark


def test_bench_train_times_each_policy_and_variant(demos_h5, tmp_path):
    settings = TrainBenchSettings(
        data=str(demos_h5), policies=("act", "beast-d"), steps=2, warmup=1, rounds=2,
        variants={"fp32": {"amp": "none"}, "fused": {"amp": "none", "fused_adamw": True}},
        overrides={"policy.chunk_size": 10, "train.batch_size": 2, "policy.tokenizer.num_basis": 5},
    )  # fmt: skip
    result = run_train_benchmark(settings, tmp_path, progress=False)
    rows = {(r["policy"], r["variant"]): r for r in result["rows"]}
    assert set(rows) == {("act", "fp32"), ("act", "fused"), ("beast-d", "fp32"), ("beast-d", "fused")}
    for row in rows.values():
        assert row["steps_per_s"] > 0 and row["batch_size"] == 2 and row["chunk_size"] == 10
        assert set(row["phase_share"]) == set(PHASES) and sum(row["phase_share"].values()) == pytest.approx(1.0)
    assert rows[("act", "fp32")]["speedup"] == 1.0
    assert json.loads((tmp_path / "train_bench.json").read_text())["rows"] and (tmp_path / "train_bench.png").is_file()


def test_bench_train_refuses_bad_settings_in_one_line(demos_h5, tmp_path):
    with pytest.raises(ValueError, match="`policies` expected names of"):
        TrainBenchSettings(data=str(demos_h5), policies=("nope",))
    with pytest.raises(TypeError, match=r"variants\.x"):
        TrainBenchSettings(data=str(demos_h5), variants={"x": {"amp": 3}})
    result = CliRunner().invoke(app, ["bench-train", "--data", str(demos_h5), "--out", str(tmp_path / "o"),
                                      "train.bogus=1"])  # fmt: skip
    assert result.exit_code == 2 and "bogus" in result.output and not (tmp_path / "o").exists()
