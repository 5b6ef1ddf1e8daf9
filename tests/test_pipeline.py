"""`beast pipeline` (the main job) end to end in a reduced size; `make demo` runs it in full."""

import json

import pytest

pytest.importorskip("gym_aloha", reason="needs the [sim] extra")
from beast.experiments.pipeline import PipelineSettings, run_pipeline


@pytest.mark.slow
def test_pipeline_records_trains_evaluates_and_resumes(tmp_path):
    settings = PipelineSettings(demonstrations=2, steps=3, eval_episodes=1, workers=1)
    result = run_pipeline(tmp_path, settings)
    assert result["episodes"] == 1
    assert (tmp_path / "demos_transfer_cube.h5").is_file() and (tmp_path / "beast-act" / "loss.png").is_file()
    assert (tmp_path / "eval" / "videos" / "episode_1000.mp4").stat().st_size > 0
    # A second call reuses the demonstrations and extends the run instead of starting over.
    run_pipeline(tmp_path, PipelineSettings(demonstrations=2, steps=4, eval_episodes=1, workers=1, videos=0))
    state = json.loads((tmp_path / "beast-act" / "checkpoints" / "step_0000004" / "trainer_state.json").read_text())
    assert state["step"] == 4
