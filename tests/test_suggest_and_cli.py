import json

import numpy as np
import pytest
from typer.testing import CliRunner

from beast import suggest_num_basis
from beast.cli import app
from beast.data import smooth_chunks


def test_suggest_num_basis_returns_smallest_below_threshold():
    x = smooth_chunks(200, 30, 3, seed=0)
    n, mse = suggest_num_basis(x, degree=4, threshold=1e-3)
    assert sorted(mse) == list(range(5, 31))
    assert mse[n] < 1e-3
    assert all(mse[k] >= 1e-3 for k in mse if k < n)
    n_loose, _ = suggest_num_basis(x, threshold=1e-1)
    assert n_loose <= n


def test_suggest_num_basis_on_consecutive_actions_and_candidates():
    traj = smooth_chunks(1, 500, 2, seed=1, span=10.0)[0]
    n, mse = suggest_num_basis(traj, seq_len=50, candidates=[5, 8, 12], quantized=False)
    assert set(mse) == {5, 8, 12} and n in mse
    with pytest.raises(ValueError, match="seq_len"):
        suggest_num_basis(traj)


def test_suggest_num_basis_warns_when_nothing_meets_the_threshold():
    noise = np.random.default_rng(0).normal(size=(50, 20, 2))
    with pytest.warns(UserWarning, match="no num_basis"):
        n, mse = suggest_num_basis(noise, candidates=[5, 6], threshold=1e-9)
    assert n == min(mse, key=mse.get)


def test_cli_suggest_n(tmp_path):
    path = tmp_path / "actions.npy"
    np.save(path, smooth_chunks(100, 20, 3, seed=0))
    result = CliRunner().invoke(app, ["suggest-n", str(path), "--threshold", "1e-3"])
    assert result.exit_code == 0, result.output
    assert "suggested num_basis" in result.output
    bad = CliRunner().invoke(app, ["suggest-n", str(path), "--seq-len", "7"])
    assert bad.exit_code == 2 and "seq_len" in bad.output


def test_cli_suggest_n_on_demonstrations(demos_h5):
    """Windows inside each episode (none across episodes), the same answer as the function on them."""
    from beast.data import load_demonstrations

    result = CliRunner().invoke(app, ["suggest-n", str(demos_h5), "--seq-len", "20", "--threshold", "1e-4"])
    assert result.exit_code == 0, result.output
    episodes = load_demonstrations(demos_h5)
    windows = np.stack([e.action[s : s + 20] for e in episodes for s in range(0, len(e.action) - 19, 2)])
    assert f"{len(windows)} windows of 20 steps from {len(episodes)} episodes" in " ".join(result.output.split())
    expected = suggest_num_basis(windows, threshold=1e-4).num_basis
    assert f"suggested num_basis: {expected}" in result.output


def test_cli_demo_writes_figure_and_numbers(tmp_path):
    result = CliRunner().invoke(app, ["demo", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "demo.png").stat().st_size > 10_000
    data = json.loads((tmp_path / "demo.json").read_text())
    assert [r["num_basis"] for r in data["reconstruction"]] == [5, 10, 15]
    gaps = data["boundaries"]
    assert gaps["C0"]["max_position_gap"] == 0 < gaps["independent"]["max_position_gap"]
    assert gaps["C0+C1"]["max_velocity_gap"] < 1e-9 < gaps["C0"]["max_velocity_gap"]
    assert "demo.png" in result.output


def test_cli_version():
    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0 and "beast-tokenizer" in result.output
