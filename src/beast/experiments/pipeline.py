"""``beast pipeline``: the whole loop on the embedded defaults — demonstrations, BEAST-ACT, evaluation.

Records scripted TransferCube demonstrations (state observations), trains BEAST-ACT with the
CPU preset, evaluates it on held-out seeds and writes a video of the first episodes. Each
stage is skipped when its output already exists, so an interrupted run picks up where it
stopped (training resumes from its last checkpoint).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from rich.console import Console

from beast._config import ConfigMixin, bounded

__all__ = ["PipelineSettings", "run_pipeline"]


@dataclass
class PipelineSettings(ConfigMixin):
    """Args:
    task: ALOHA task.
    demonstrations: scripted episodes to record (seeds 0, 1, ...).
    steps: BEAST-ACT training steps (CPU preset otherwise).
    eval_episodes: evaluation episodes (seeds 1000, 1001, ...).
    videos: episodes to render to mp4.
    workers: evaluation processes.
    """

    task: str = "transfer_cube"
    demonstrations: int = bounded(20, ge=2)
    steps: int = bounded(2000, ge=1)
    eval_episodes: int = bounded(10, ge=1)
    videos: int = bounded(1, ge=0)
    workers: int = bounded(2, ge=1)


def run_pipeline(out: str | Path, settings: PipelineSettings, console: Console | None = None) -> dict[str, Any]:
    """Run the stages into ``out``; return the evaluation result (also in ``out/eval/eval.json``)."""
    from beast.envs.builtin import load_policy, same_policy
    from beast.envs.evaluation import evaluate
    from beast.envs.recording import record_demonstrations
    from beast.policies.pretrained import latest_checkpoint
    from beast.training import make_configs, train

    console = console or Console()
    out = Path(out)
    demos = out / f"demos_{settings.task}.h5"
    if not demos.is_file():
        console.rule(f"1/3 recording {settings.demonstrations} scripted demonstrations")
        record_demonstrations("aloha", [settings.task], settings.demonstrations, demos)
    else:
        console.rule("1/3 scripted demonstrations")
        console.print(f"reusing the demonstrations in {demos} (delete it, or choose another --out, to record anew)")
    run = out / "beast-act"
    console.rule(f"2/3 training BEAST-ACT (CPU preset, {settings.steps} steps)")
    resume = (run / "config.json").is_file()
    policy_cfg, train_cfg = (None, None) if resume else make_configs("beast-act", preset="cpu")
    ckpt = latest_checkpoint(run) if resume else None
    done = int(ckpt.name.removeprefix("step_")) if ckpt is not None else 0
    if resume:
        state = f"its checkpoint of step {done}" if ckpt is not None else "no checkpoint yet"
        console.print(f"reusing the run in {run} ({state}); training continues to step {settings.steps}")
    if ckpt is None or done < settings.steps:
        train("beast-act", demos, run, policy_config=policy_cfg, train_config=train_cfg, resume=resume,
              steps=settings.steps)  # fmt: skip
    console.rule(f"3/3 evaluating on {settings.eval_episodes} episodes (seeds from 1000)")
    result = evaluate(
        partial(same_policy, partial(load_policy, str(run))),
        settings.task,
        benchmark="aloha",
        episodes=settings.eval_episodes,
        workers=settings.workers,
        out_dir=out / "eval",
        videos=settings.videos,
    )
    low, high = result["success_rate_95ci"]
    console.print(
        f"BEAST-ACT on {settings.task}: success {result['success_rate']:.0%} (95% CI {low:.0%}–{high:.0%}) over "
        f"{result['episodes']} episodes; boundary jump {1e3 * result['boundary_jump']:.1f} mrad "
        f"(step {1e3 * result['step_change']:.1f} mrad)"
    )
    console.print(f"loss curve: {run / 'loss.png'}   metrics: {run / 'metrics.csv'}")
    console.print(f"videos: {out / 'eval' / 'videos'}   results: {out / 'eval' / 'eval.json'}")
    return result
