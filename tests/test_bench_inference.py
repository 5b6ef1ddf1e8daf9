"""``beast bench-inference``: every policy timed side by side, JSON and plot written."""

import json

import pytest
from typer.testing import CliRunner

from beast.cli import app
from beast.experiments.inference import InferenceBenchSettings, markdown, run_inference_benchmark

SMALL = {"d_model": 32, "n_layer": 1, "n_head": 4, "chunk_size": 16, "num_basis": 5}
SMALL_ACT = {"hidden_dim": 32, "n_heads": 4, "dim_feedforward": 64, "n_encoder_layers": 1, "n_decoder_layers": 1,
             "chunk_size": 16, "n_vae_encoder_layers": 1}  # fmt: skip


def test_rows_files_and_the_pd_ar_ratio(tmp_path):
    extra = {"beast-d": SMALL, "beast-d-ar": SMALL, "binning-ar": SMALL, "act": SMALL_ACT,
             "beast-act": {**SMALL_ACT, "num_basis": 5}}  # fmt: skip
    settings = InferenceBenchSettings(repeats=1, extra=extra, batch_size=2)
    result = run_inference_benchmark(settings, tmp_path, progress=False)
    rows = {r["name"]: r for r in result["rows"]}
    assert list(rows) == ["act", "beast-act", "beast-d", "beast-d-ar", "binning-ar"]
    assert rows["beast-d"]["forward_passes"] == 1 and rows["beast-d-ar"]["forward_passes"] == 70
    assert rows["binning-ar"]["outputs"] == "224 tokens" and rows["beast-act"]["outputs"] == "5 control points"
    for r in rows.values():
        assert r["latency_ms"] > 0 and abs(r["actions_per_s"] - 2 * 16 / (r["latency_ms"] / 1e3)) < 1e-6
    assert result["pd_over_ar"] > 0
    assert json.loads((tmp_path / "inference.json").read_text())["rows"][0]["name"] == "act"
    assert (tmp_path / "inference.png").stat().st_size > 0
    assert "BEAST-D (AR)" in markdown(result)


def test_beast_f_rows(tmp_path):
    pytest.importorskip("transformers")
    tiny_f = {"chunk_size": 16, "num_basis": 5, "vlm_image_size": [64, 64]}
    settings = InferenceBenchSettings(policies=("beast-f", "beast-f-ar"), repeats=1, image_size=(64, 64),
                                      extra={"beast-f": tiny_f, "beast-f-ar": tiny_f})  # fmt: skip
    result = run_inference_benchmark(settings, progress=False)
    assert [r["forward_passes"] for r in result["rows"]] == [1, 70] and result["f_pd_over_ar"] > 0
    assert "BEAST-F parallel decoding" in markdown(result)


def test_flow_rows_by_number_of_steps_and_generated_tokens():
    names = ("flow-k1", "flow-k5", "beast-flow-k1", "beast-flow-k10")
    flow = {k: v for k, v in SMALL.items() if k != "num_basis"}
    small = {k: flow if k.startswith("flow") else {**SMALL, "num_basis": 6} for k in names}
    result = run_inference_benchmark(InferenceBenchSettings(policies=names, repeats=1, extra=small), progress=False)
    rows = {r["name"]: r for r in result["rows"]}
    assert [rows[n]["forward_passes"] for n in names] == [2, 6, 2, 11]
    assert rows["flow-k5"]["outputs"] == "16 actions x 5 steps"
    assert rows["beast-flow-k10"]["outputs"] == "5 control points x 10 steps"
    text = markdown(result)
    assert "BEAST-Flow (K=10)" in text and "BEAST-F: pixels" not in text


def test_pixels_and_bad_input(tmp_path):
    settings = InferenceBenchSettings(policies=("beast-d",), obs="pixels", image_size=(32, 32), repeats=1,
                                      extra={"beast-d": SMALL})  # fmt: skip
    assert run_inference_benchmark(settings, progress=False)["rows"][0]["latency_ms"] > 0
    result = CliRunner().invoke(app, ["bench-inference", "--policies", "pi0", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "policies" in result.output
