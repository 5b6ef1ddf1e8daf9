"""``beast study FILE``: arms x seeds trained to a budget, evaluated along the way, results committed as they land.

A study file (JSON) declares the arms (a policy and its KEY=VALUE overrides each), the training
seeds, the suite, the budget and two evaluation sets: the *curve* set (evaluated every
``eval_every`` steps: what convergence is judged on) and the *final* set (evaluated once, at the
end, on init states that played no part in choosing anything)::

    {"name": "libero_object", "suite": "libero/libero_object", "data": "data/libero_libero_object.h5",
     "out": "outputs/study_libero_object", "results": "docs/results/data/libero_study.json",
     "steps": 20000, "eval_every": 5000, "seeds": [0, 1, 2], "lanes": 2,
     "curve": {"seed": 1000, "episodes": 10}, "final": {"seed": 1010, "episodes": 40},
     "common": ["policy.chunk_size=20", "train.amp=bf16"],
     "arms": {"beast-pd": {"policy": "beast-d", "overrides": ["policy.tokenizer.num_basis=10"]}, ...}}

Every run is ``beast train`` with ``train.stop_at`` at each curve point (one schedule over
``steps``; ``--resume`` continues it exactly), then ``beast eval --checkpoint`` on the curve set;
after the last point the final set. Each result is written into ``results`` at once (atomically,
one object per run, the format of docs/results/libero.md), so an interrupted study resumes where
it stopped, and on another machine from the committed file: a run whose folder is gone is
trained again from step 0 (CPU training is deterministic) and its recorded evaluations are
kept. Runs take ``lanes`` at a time (one core each), seed-major: every arm's first seed first.
"""

from __future__ import annotations

import json
import logging
import math
import statistics
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from beast._config import ConfigMixin, bounded
from beast._io import write_json_atomic

__all__ = ["StudyArm", "StudySettings", "converged", "run_study", "summary", "summary_table"]

logger = logging.getLogger(__name__)


@dataclass
class StudyArm(ConfigMixin):
    """One arm of a study.

    Args:
        policy: a registered policy (``beast train --policy``).
        overrides: KEY=VALUE arguments of ``beast train`` for this arm (after the study's ``common``).
        preset: the policy's preset.
        shared_backbone: whether the arm runs on the study's shared network (reported as is).
        seeds: this arm's training seeds, when not the study's (a check on one seed).
    """

    policy: str = "beast-d"
    overrides: tuple[str, ...] = ()
    preset: str = "cpu"
    shared_backbone: bool = True
    seeds: tuple[int, ...] | None = None


@dataclass
class EvalSet(ConfigMixin):
    """Episodes of an evaluation: ``episodes`` per task from seed ``seed`` (LIBERO: its fixed init states).

    Args:
        seed: the first episode seed of every task.
        episodes: episodes per task.
    """

    seed: int = bounded(1000, ge=0)
    episodes: int = bounded(10, ge=1)


@dataclass
class StudySettings(ConfigMixin):
    """A study: what ``beast study FILE`` reads.

    Args:
        name: the study's name (in the results file).
        suite: the task or suite of ``beast eval --task``.
        data: the demonstrations every arm trains on.
        out: where the run folders go (not committed).
        results: the JSON file the runs are written into as they land (commit it).
        steps: every run's schedule, in optimiser steps.
        eval_every: steps between curve points (the last is at ``steps``).
        seeds: training seeds of every arm.
        lanes: runs at a time, one core each.
        curve: the evaluation set of the curve points.
        final: the evaluation set of the final number, apart from the curve set.
        common: KEY=VALUE arguments of ``beast train`` for every arm.
        arms: the arms by name.
    """

    name: str = "study"
    suite: str = ""
    data: str = ""
    out: str = "outputs/study"
    results: str = "outputs/study/results.json"
    steps: int = bounded(20_000, ge=1)
    eval_every: int = bounded(5_000, ge=1)
    seeds: tuple[int, ...] = (0, 1, 2)
    lanes: int = bounded(2, ge=1)
    curve: EvalSet = field(default_factory=EvalSet)
    final: EvalSet = field(default_factory=lambda: EvalSet(seed=1010, episodes=40))
    common: tuple[str, ...] = ()
    arms: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.suite or not self.data:
            raise ValueError("`suite` and `data` expected a task or suite and the demonstrations, got none")
        if not self.arms:
            raise ValueError("`arms` expected at least one arm, got none")
        self.arms = {name: arm if isinstance(arm, StudyArm) else StudyArm.from_dict(arm, source=f"arms.{name}")
                     for name, arm in self.arms.items()}  # fmt: skip
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"`seeds` expected distinct training seeds, got {list(self.seeds)}")
        if (
            self.final.seed < self.curve.seed + self.curve.episodes
            and self.curve.seed < self.final.seed + self.final.episodes
        ):
            raise ValueError(f"`final` ({self.final.seed}..) expected episodes apart from `curve`'s "
                             f"({self.curve.seed}..{self.curve.seed + self.curve.episodes - 1})")  # fmt: skip

    @property
    def curve_steps(self) -> list[int]:
        """The steps at which the curve set is evaluated: every ``eval_every``, and ``steps``."""
        points = list(range(self.eval_every, self.steps, self.eval_every))
        return [*points, self.steps]

    @classmethod
    def from_file(cls, path: str | Path) -> StudySettings:
        from beast.policies.run_folder import read_json_file

        return cls.from_dict(read_json_file(Path(path)), source=str(path))


def converged(curve: list[dict[str, Any]], losses: list[tuple[float, float]], *, loss_drop: float = 0.05) -> bool:
    """The study's convergence rule.

    The last two curve points' success rates lie within each other's 95 % intervals, and the
    training loss fell by less than ``loss_drop`` (5 %) over the last quarter of the steps
    (the mean of the logged losses in the last tenth of the run against that around three
    quarters). ``losses``: ``(step, loss)`` rows of ``metrics.csv``.
    """
    if len(curve) < 2 or not losses:
        return False
    a, b = curve[-2], curve[-1]
    within = a["ci95"][0] <= b["success"] <= a["ci95"][1] and b["ci95"][0] <= a["success"] <= b["ci95"][1]
    end = losses[-1][0]
    window = max(end / 10, 1)
    last = [v for s, v in losses if s > end - window]
    quarter = [v for s, v in losses if abs(s - 0.75 * end) <= window / 2]
    if not last or not quarter:
        return False
    drop = 1 - statistics.mean(last) / statistics.mean(quarter)
    return bool(within and drop < loss_drop)


def _beast(*args: str, log: Path) -> None:
    """Run ``beast ARGS`` in a fresh interpreter (its own threads and memory), output to ``log``."""
    cmd = [sys.executable, "-m", "beast.cli", *args]
    with log.open("a") as fh:
        fh.write(f"$ beast {' '.join(args)}\n")
        fh.flush()
        done = subprocess.run(cmd, stdout=fh, stderr=subprocess.STDOUT, check=False)
    if done.returncode != 0:
        tail = log.read_text(errors="replace").strip().splitlines()[-1:] or [""]
        raise RuntimeError(f"`beast {args[0]}` failed ({done.returncode}; {log}): {tail[0]}")


class _Results:
    """The results file: one object per run, rewritten atomically whenever a run changes."""

    def __init__(self, settings: StudySettings) -> None:
        self.path, self.settings, self.lock = Path(settings.results), settings, threading.Lock()
        data = json.loads(self.path.read_text()) if self.path.is_file() else {}
        made = data.get("study", {})
        for key in ("steps", "eval_every"):
            if key in made and made[key] != getattr(settings, key):
                have = getattr(settings, key)
                raise ValueError(f"`results` ({self.path}) holds runs made with {key}={made[key]}, the study has "
                                 f"{key}={have}: point `results` (and `out`) at new files")  # fmt: skip
        self.runs: list[dict[str, Any]] = list(data.get("runs", []))

    def get(self, arm: str, seed: int) -> dict[str, Any]:
        with self.lock:
            for run in self.runs:
                if run["arm"] == arm and run["seed"] == seed and run["suite"] == self.settings.suite:
                    return run
            run = {"arm": arm, "seed": seed, "suite": self.settings.suite, "curve": []}
            self.runs.append(run)
            return run

    def save(self) -> None:
        with self.lock:
            s = self.settings
            study = {"name": s.name, "suite": s.suite, "data": s.data, "steps": s.steps, "eval_every": s.eval_every,
                     "curve_set": s.curve.to_dict(), "final_set": s.final.to_dict(), "common": list(s.common),
                     "arms": {k: v.to_dict() for k, v in s.arms.items()}}  # fmt: skip
            self.path.parent.mkdir(parents=True, exist_ok=True)
            write_json_atomic(self.path, {"study": study, "runs": self.runs})
        plot_study(self.runs, self.path.with_suffix(".png"))


def _eval_point(out: Path, settings: StudySettings, run_dir: Path, eval_set: EvalSet, log: Path) -> dict[str, Any]:
    _beast("eval", "--checkpoint", str(run_dir), "--task", settings.suite, "--episodes", str(eval_set.episodes),
           "--seed", str(eval_set.seed), "--workers", "1", "--out", str(out), "--overwrite", log=log)  # fmt: skip
    result = json.loads((out / "eval.json").read_text())
    return {"success": result["success_rate"], "episodes": len(result["per_episode"]),
            "ci95": list(result["success_rate_95ci"]),
            "init_states": [eval_set.seed, eval_set.seed + eval_set.episodes - 1]}  # fmt: skip


def _losses(run_dir: Path) -> list[tuple[float, float]]:
    import csv

    path = run_dir / "metrics.csv"
    if not path.is_file():
        return []
    with path.open() as fh:
        return [(float(r["step"]), float(r["loss"])) for r in csv.DictReader(fh) if r.get("loss")]


def _run(settings: StudySettings, results: _Results, arm_name: str, seed: int) -> None:
    arm = settings.arms[arm_name]
    run = results.get(arm_name, seed)
    run_dir = Path(settings.out) / arm_name / f"seed{seed}"
    if run.get("final") is not None and len(run["curve"]) == len(settings.curve_steps):
        if "reconstruction" not in run and (run_dir / "config.json").is_file():  # a run recorded before it was
            run["reconstruction"] = reconstruction_error(run_dir, settings.data)
            results.save()
        return
    log = Path(settings.out) / arm_name / f"seed{seed}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    base = ["--policy", arm.policy, "--data", settings.data, "--out", str(run_dir)]
    if (run_dir / "config.json").is_file():
        trained = json.loads((run_dir / "config.json").read_text())["train"]["steps"]
        if trained != settings.steps:
            raise RuntimeError(f"{run_dir} was trained on a {trained}-step schedule, the study's is {settings.steps} "
                               "steps: point `out` at a new folder")  # fmt: skip
    done = {p["step"] for p in run["curve"]}
    started = time.perf_counter()
    for step in settings.curve_steps:
        if step in done and step != settings.steps:
            continue  # recorded (a run trained again on another machine skips its evaluation)
        if (run_dir / "config.json").is_file():
            _beast("train", *base, "--resume", f"train.stop_at={step}", log=log)
        else:
            _beast("train", *base, "--preset", arm.preset, "--steps", str(settings.steps), f"train.stop_at={step}",
                   f"train.seed={seed}", "train.num_threads=1", f"train.save_every={settings.eval_every}",
                   *settings.common, *arm.overrides, log=log)  # fmt: skip
        if step not in done:
            point = _eval_point(run_dir / f"eval_{step}", settings, run_dir, settings.curve, log)
            losses = [v for s, v in _losses(run_dir) if s <= step]
            point = {"step": step, **point, "train_loss": losses[-1] if losses else None}
            with results.lock:
                run["curve"] = sorted([*run["curve"], point], key=lambda p: p["step"])
            results.save()
            logger.info("%s seed %d step %d: %.1f %% (%d episodes)", arm_name, seed, step, 100 * point["success"],
                        point["episodes"])  # fmt: skip
    if run.get("final") is None:
        run["final"] = _eval_point(run_dir / "eval_final", settings, run_dir, settings.final, log)
    config = json.loads((run_dir / "config.json").read_text())
    with results.lock:
        run.update(
            params=_params(run_dir), shared_backbone=arm.shared_backbone, policy=arm.policy,
            overrides=[*settings.common, *arm.overrides], batch_size=config["train"]["batch_size"],
            steps=settings.steps, converged=converged(run["curve"], _losses(run_dir)),
            train_minutes=round(_train_seconds(run_dir) / 60, 1),
            reconstruction=reconstruction_error(run_dir, settings.data),
            wall_minutes=round(run.get("wall_minutes", 0) + (time.perf_counter() - started) / 60, 1),
        )  # fmt: skip
    results.save()
    logger.info("%s seed %d: final %.1f %%", arm_name, seed, 100 * run["final"]["success"])


def reconstruction_error(run_dir: Path, data: str, chunks: int = 4000, seed: int = 0) -> dict[str, Any] | None:
    """How well a run's representation holds its training chunks: per-step MSE in action-std units.

    ``chunks`` training chunks (a fixed random draw) encoded and decoded the way the arm predicts
    them: tokens (BEAST with its first point at the previous action as trained, binning, FAST),
    or the continuous control points of a regression head. ``None`` for arms without a tokenizer
    (ACT predicts the actions themselves; so does the per-step regression, exactly).
    """
    import numpy as np
    import torch

    from beast.data import ChunkDataset, load_demonstrations, read_action_space
    from beast.policies.registry import POLICIES, load_policy_tokenizer
    from beast.policies.run_folder import read_run_config

    saved = read_run_config(run_dir)
    config = POLICIES[saved["policy"]["type"]].config_class.from_dict(saved["policy"])
    decoding = getattr(config, "decoding", None)
    tokenizer = load_policy_tokenizer(config, run_dir / "tokenizer")
    if tokenizer is None or (decoding == "regression" and config.tokenizer.name == "binning"):
        return None
    data_set = ChunkDataset(load_demonstrations(data), config.chunk_size, action_space=read_action_space(data))
    rows = np.random.default_rng(seed).choice(len(data_set), min(chunks, len(data_set)), replace=False)
    batch = data_set.batch(np.sort(rows))
    actions, prev = batch["action"].double(), batch["prev_action"].double()
    init = prev if getattr(config, "fix_first_point", False) else None
    name = config.tokenizer.name
    if decoding == "regression":
        decoded = tokenizer.decode_continuous(tokenizer.encode_continuous(actions, init_action=init), init_action=init)
    elif name == "beast":
        decoded = tokenizer.decode(tokenizer.encode(actions, init_action=init), init_action=init, dtype=torch.float64)
    elif name == "fast":
        tokens = tokenizer.encode(actions)
        decoded = tokenizer.decode(tokens, dtype=torch.float64)
    else:
        decoded = tokenizer.decode(tokenizer.encode(actions), dtype=torch.float64)
    decoded = torch.as_tensor(np.asarray(decoded), dtype=torch.float64) if not torch.is_tensor(decoded) else decoded
    std = torch.as_tensor(data_set.all_actions().std(0)).clamp_min(1e-8)
    err = ((decoded - actions) / std) ** 2
    return {"mse_std_units": float(err.mean()), "max_abs_std_units": float(err.sqrt().max()), "chunks": len(rows)}


def _params(run_dir: Path) -> int:
    """Trainable parameters of the run's network (what the study matches across arms)."""
    from beast.policies.pretrained import from_pretrained

    return int(sum(p.numel() for p in from_pretrained(run_dir).parameters()))


def _train_seconds(run_dir: Path) -> float:
    from beast.policies.run_folder import latest_checkpoint

    state = json.loads((latest_checkpoint(run_dir) / "trainer_state.json").read_text())
    return float(state.get("train_seconds", 0.0))


def run_study(settings: StudySettings, *, arms: list[str] | None = None) -> dict[str, Any]:
    """Run (or resume) every (arm, seed) of ``settings`` not yet in its results file; returns the results."""
    results = _Results(settings)
    chosen = arms or list(settings.arms)
    unknown = sorted(set(chosen) - set(settings.arms))
    if unknown:
        raise ValueError(f"`arms` expected names of the study's arms {sorted(settings.arms)}, got {unknown}")
    seeds = sorted({s for arm in chosen for s in (settings.arms[arm].seeds or settings.seeds)})
    jobs = [(arm, s) for s in seeds for arm in chosen if s in (settings.arms[arm].seeds or settings.seeds)]
    with ThreadPoolExecutor(settings.lanes) as pool:
        futures = [pool.submit(_run, settings, results, arm, seed) for arm, seed in jobs]
        errors = []
        for (arm, seed), future in zip(jobs, futures, strict=True):
            try:
                future.result()
            except RuntimeError as exc:  # one failed run does not stop the others; each is named
                errors.append(f"{arm} seed {seed}: {exc}")
    results.save()
    sizes = {r["arm"]: r["params"] for r in results.runs if r.get("params") and r.get("shared_backbone")}
    middle = statistics.median(sizes.values()) if sizes else 0
    if any(abs(n / middle - 1) > 0.15 for n in sizes.values()):
        logger.warning("the shared-backbone arms' parameters are not within 15 %% of their median: %s", sizes)
    if errors:
        raise RuntimeError("; ".join(errors))
    return {"runs": results.runs}


def summary(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per arm: the mean final success over its seeds with a t interval across them, and the pooled episodes."""
    from scipy import stats

    out = []
    for arm in dict.fromkeys(r["arm"] for r in runs):
        finals = [r for r in runs if r["arm"] == arm and r.get("final")]
        if not finals:
            continue
        rates = [r["final"]["success"] for r in finals]
        mean = statistics.mean(rates)
        if len(rates) > 1:
            half = stats.t.ppf(0.975, len(rates) - 1) * statistics.stdev(rates) / math.sqrt(len(rates))
            interval = [max(0.0, mean - half), min(1.0, mean + half)]
        else:
            interval = None
        errors = [r["reconstruction"]["mse_std_units"] for r in finals if r.get("reconstruction")]
        out.append({"arm": arm, "seeds": len(rates), "mean": mean, "seed_ci95": interval, "rates": rates,
                    "converged": [bool(r.get("converged")) for r in finals],
                    "params": finals[0].get("params"),
                    "reconstruction_mse": statistics.mean(errors) if errors else None})  # fmt: skip
    return out


def summary_table(runs: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """The study's Markdown table: header and rows (the cells), one row per arm.

    Per arm: parameters, the seeds finished, the mean final success over the seeds with a t interval
    across them (the claim), the episodes pooled with their Wilson interval (beside it, not instead),
    whether each seed converged by the study's rule, and the curve (success on the curve set at each
    point, the mean over the seeds that reached it), and how well the arm's representation holds
    its training chunks (:func:`reconstruction_error`, the mean over the seeds; "exact" where the
    arm predicts the actions themselves). Runs still going show their curve so far.
    """
    from beast.envs.episode import wilson_interval

    header = ["arm", "parameters (M)", "seeds", "final success (mean)", "95 % CI across seeds",
              "pooled episodes (95 % CI)", "converged", "curve (mean success at each point)",
              "training chunks' reconstruction (MSE, std units)"]  # fmt: skip
    finished = {row["arm"]: row for row in summary(runs)}
    rows = []
    for arm in dict.fromkeys(r["arm"] for r in runs):
        mine = [r for r in runs if r["arm"] == arm]
        steps = sorted({p["step"] for r in mine for p in r["curve"]})
        at = {s: 100 * statistics.mean(p["success"] for r in mine for p in r["curve"] if p["step"] == s) for s in steps}
        curve = ", ".join(f"{s / 1000:g}k: {at[s]:.0f}" for s in steps)
        row = finished.get(arm)
        if row is None:
            rows.append([arm, "", f"0 of {len(mine)}", "running", "", "", "", curve, ""])
            continue
        finals = [r["final"] for r in mine if r.get("final")]
        wins = sum(round(f["success"] * f["episodes"]) for f in finals)
        n = sum(f["episodes"] for f in finals)
        low, high = wilson_interval(wins, n)
        seed_ci = "" if row["seed_ci95"] is None else "{:.0f}–{:.0f} %".format(*(100 * v for v in row["seed_ci95"]))
        rates = " / ".join(f"{100 * v:.0f}" for v in row["rates"])
        rows.append([
            arm, f"{row['params'] / 1e6:.2f}" if row.get("params") else "", str(row["seeds"]),
            f"**{100 * row['mean']:.0f} %** ({rates})", seed_ci, f"{wins}/{n} ({100 * low:.0f}–{100 * high:.0f} %)",
            " / ".join("yes" if c else "no" for c in row["converged"]), curve,
            "exact (predicts the actions)" if row["reconstruction_mse"] is None else f"{row['reconstruction_mse']:.2e}",
        ])  # fmt: skip
    return header, rows


def plot_study(runs: list[dict[str, Any]], path: Path) -> None:
    """Success on the curve set against training steps: one line per arm (the mean), its seeds shaded."""
    from beast._plotting import pyplot

    try:
        plt = pyplot("the study plot")
    except RuntimeError:
        return
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for i, arm in enumerate(dict.fromkeys(r["arm"] for r in runs)):
        color = f"C{i}"
        curves = [r["curve"] for r in runs if r["arm"] == arm and r["curve"]]
        steps = sorted({p["step"] for c in curves for p in c})
        if not steps:
            continue
        values = [[p["success"] for c in curves for p in c if p["step"] == s] for s in steps]
        ax.plot(
            steps, [100 * statistics.mean(v) for v in values], color=color, marker="o", label=f"{arm} ({len(curves)})"
        )
        ax.fill_between(steps, [100 * min(v) for v in values], [100 * max(v) for v in values], color=color, alpha=0.15)
    ax.set_xlabel("training steps")
    ax.set_ylabel("success on the curve set (%)")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=8, title="arm (seeds): mean, range shaded", title_fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
