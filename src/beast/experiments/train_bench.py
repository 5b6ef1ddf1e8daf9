"""``beast bench-train``: training steps per second of every policy on recorded data, each speed-up on and off.

Every candidate (a policy at one preset, with one set of training-config changes: the
*variants*, such as ``bf16`` or ``fused_adamw``) is built as ``beast train`` builds it (the same
configs, data, tokenizer fit and step function, :func:`beast.training.trainer.train_step`) and
timed for ``steps`` optimiser steps per round; the candidates take turns round by round, so a
load spike on a busy machine hits them alike, and each one's median over the rounds is reported
with where its step's time goes (batch assembly, forward, backward, clipping, optimiser).
Ratios between the variants of one policy, measured in one run, are what to compare.
"""

from __future__ import annotations

import itertools
import logging
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from beast._config import ConfigMixin, bounded
from beast._io import write_json_atomic

__all__ = ["DEFAULT_VARIANTS", "TrainBenchSettings", "markdown", "run_train_benchmark"]

PHASES = ("data", "forward", "backward", "clip", "optimizer")

# What each variant changes in the training config (the first is the reference of the ratios).
DEFAULT_VARIANTS: dict[str, dict[str, Any]] = {
    "fp32": {"amp": "none", "fused_adamw": False},
    "fused_adamw": {"amp": "none", "fused_adamw": True},
    "bf16": {"amp": "bf16", "fused_adamw": False},
    "bf16+fused_adamw": {"amp": "bf16", "fused_adamw": True},
}


@dataclass
class TrainBenchSettings(ConfigMixin):
    """What ``beast bench-train`` times.

    Args:
    data: demonstrations (ACT-layout or robomimic HDF5, a LeRobot folder), as ``beast train --data``.
    policies: the policies to time (names of ``beast policies``).
    preset: their preset (``"cpu"``: the sizes the published CPU runs use).
    variants: ``{name: {train field: value}}`` applied over the preset, one candidate each; the
        first is the reference of the ratios.
    overrides: ``{"train.<field>" or "policy.<field>": value}`` for every candidate whose policy
        has that field (``beast train``'s KEY=VALUE, such as ``policy.chunk_size``); a field no
        policy of the benchmark has is refused.
    steps: timed optimiser steps per candidate and round.
    warmup: untimed steps per candidate before the first round.
    rounds: rounds; each candidate's steps per second is the median over them.
    threads: torch CPU threads (1: one job per core, as the published runs train).
    """

    data: str = ""
    policies: tuple[str, ...] = ("act", "beast-act", "beast-d", "flow")
    preset: str = "cpu"
    variants: dict[str, dict[str, Any]] = field(
        default_factory=lambda: {k: dict(v) for k, v in DEFAULT_VARIANTS.items()}
    )
    overrides: dict[str, Any] = field(default_factory=dict)
    steps: int = bounded(20, ge=1)
    warmup: int = bounded(3, ge=0)
    rounds: int = bounded(3, ge=1)
    threads: int | None = bounded(1, ge=1)

    def __post_init__(self) -> None:
        super().__post_init__()
        from beast.policies import POLICIES
        from beast.training.config import TrainConfig

        if not self.data:
            raise ValueError("`data` expected demonstrations to train on (beast bench-train --data FILE), got none")
        unknown = sorted(set(self.policies) - set(POLICIES))
        if unknown or not self.policies:
            raise ValueError(f"`policies` expected names of {sorted(POLICIES)}, got {list(self.policies)}")
        if not self.variants:
            raise ValueError("`variants` expected at least one variant, got none")
        from beast.training.presets import override_field

        for key in self.overrides:
            if not any(policy_has_field(p, key) for p in self.policies):
                override_field(self.policies[0], key, warn=False)  # raises, naming the known fields
        for name, changes in self.variants.items():
            if not isinstance(changes, dict):
                raise TypeError(f"`variants.{name}` expected a mapping of train fields, got {type(changes).__name__}")
            TrainConfig.from_dict({**TrainConfig().to_dict(), **changes}, source=f"variants.{name}")


def policy_has_field(policy: str, key: str) -> bool:
    """Whether override ``key`` (``policy.chunk_size``, ``train.lr``) names a field of ``policy``'s configs."""
    from beast.training.presets import override_field

    try:
        override_field(policy, key, warn=False)
    except ValueError:
        return False
    return True


@dataclass
class _Candidate:
    policy: str
    variant: str
    state: Any
    cfg: Any
    batches: Any
    step: int = 0
    rounds: list[dict[str, float]] = field(default_factory=list)


def _candidate(settings: TrainBenchSettings, policy: str, variant: str, runs: dict[str, Any]) -> _Candidate:
    from beast.data.loader import StepBatchSampler, make_loader
    from beast.training import make_configs
    from beast.training.trainer import _build_state, _prepare_data

    own = {k: v for k, v in settings.overrides.items() if policy_has_field(policy, k)}
    changes = {**own, **{f"train.{k}": v for k, v in settings.variants[variant].items()}}
    policy_config, cfg = make_configs(policy, preset=settings.preset, overrides=changes)
    if policy not in runs:  # the data once per policy (its chunk size and cameras decide the samples)
        runs[policy] = _prepare_data(settings.data, policy_config, cfg, resume=False)
    run = runs[policy]  # the variants change training fields only: the policy's config is the same
    state = _build_state(run, cfg, Path("."), resume=False, device=torch.device("cpu"))
    total = settings.warmup + settings.steps * settings.rounds
    sampler = StepBatchSampler(len(run.train_set), cfg.batch_size, cfg.seed, 0, total, rank=0, world_size=1)
    loader = make_loader(run.train_set, sampler, seed=cfg.seed, num_workers=0, pin_memory=False,
                         prefetch_factor=cfg.prefetch_factor, shift=cfg.random_shift)  # fmt: skip
    return _Candidate(policy, variant, state, cfg, iter(loader))


def _run_steps(c: _Candidate, n: int) -> dict[str, float]:
    """``n`` steps of candidate ``c``: seconds of each phase over them."""
    from beast.data.chunks import move_batch
    from beast.training.step import train_step

    seconds = dict.fromkeys(PHASES, 0.0)
    for _ in range(n):
        start = time.perf_counter()
        batch = move_batch(next(c.batches), "cpu")
        marks = [time.perf_counter()]
        train_step(c.state, c.state.model, batch, c.cfg, c.step, marks=marks)
        c.step += 1
        seconds["data"] += marks[0] - start
        for phase, (a, b) in zip(PHASES[1:], itertools.pairwise(marks), strict=True):
            seconds[phase] += b - a
    return seconds


def run_train_benchmark(settings: TrainBenchSettings, out: Path | None = None, progress: bool = True) -> dict[str, Any]:
    """Time every (policy, variant) candidate; returns (and writes ``train_bench.json``/``.png``) the rows."""
    from beast._progress import JobProgress

    logging.getLogger("beast").setLevel(logging.WARNING)  # the trainer's per-run lines would drown the table
    threads = torch.get_num_threads()
    if settings.threads:
        torch.set_num_threads(settings.threads)
    try:
        runs: dict[str, Any] = {}
        candidates = [_candidate(settings, p, v, runs) for p in settings.policies for v in settings.variants]
        with JobProgress("bench-train", settings.rounds * len(candidates), enabled=progress) as bar:
            for c in candidates:
                _run_steps(c, settings.warmup)
            for r in range(settings.rounds):
                for i, c in enumerate(candidates):
                    c.rounds.append(_run_steps(c, settings.steps))
                    bar.update(r * len(candidates) + i + 1, f"{c.policy} {c.variant}")
    finally:
        torch.set_num_threads(threads)
    rows = []
    for c in candidates:
        per_round = [sum(s.values()) for s in c.rounds]
        median = statistics.median(per_round)
        shares = {p: sum(s[p] for s in c.rounds) / sum(per_round) for p in PHASES}
        rows.append({
            "policy": c.policy, "variant": c.variant, "steps_per_s": settings.steps / median,
            "seconds_per_step": median / settings.steps, "phase_share": shares,
            "params": sum(p.numel() for p in c.state.model.parameters()),
            "batch_size": c.cfg.batch_size, "chunk_size": c.state.model.config.chunk_size,
        })  # fmt: skip
    reference = next(iter(settings.variants))
    base = {r["policy"]: r["steps_per_s"] for r in rows if r["variant"] == reference}
    for r in rows:
        r["speedup"] = r["steps_per_s"] / base[r["policy"]]
    result = {"settings": settings.to_dict(), "torch": torch.__version__, "threads": settings.threads,
              "cpu_bf16": cpu_has_native_bf16(), "rows": rows}  # fmt: skip
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out / "train_bench.json", result)
        _plot(result, out / "train_bench.png")
    return result


def cpu_has_native_bf16() -> bool:
    """Whether this CPU computes bf16 natively (AVX-512 BF16 or AMX), where bf16 autocast pays on CPU."""
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    return "avx512_bf16" in flags or "amx_bf16" in flags


def markdown(result: dict[str, Any]) -> str:
    """The rows as a Markdown table (steps/s, the ratio to the reference variant, the phases' shares)."""
    head = "| policy | variant | steps/s | ratio | " + " | ".join(PHASES) + " |"
    lines = [head, "|" + "---|" * (4 + len(PHASES))]
    for r in result["rows"]:
        shares = " | ".join(f"{100 * r['phase_share'][p]:.0f} %" for p in PHASES)
        lines.append(f"| {r['policy']} | {r['variant']} | {r['steps_per_s']:.2f} | {r['speedup']:.2f}x | {shares} |")
    return "\n".join(lines)


def _plot(result: dict[str, Any], path: Path) -> None:
    from beast._plotting import pyplot

    try:
        plt = pyplot("the bench-train plot")
    except RuntimeError:
        return
    rows = result["rows"]
    fig, ax = plt.subplots(figsize=(7, 0.45 * len(rows) + 1.5))
    labels = [f"{r['policy']} {r['variant']}" for r in rows]
    ax.barh(labels, [r["steps_per_s"] for r in rows], color="tab:blue")
    for i, r in enumerate(rows):
        ax.text(r["steps_per_s"], i, f" {r['speedup']:.2f}x", va="center")
    ax.invert_yaxis()
    ax.set_xlabel("training steps per second (labels: ratio to the first variant)")
    ax.set_title(f"bench-train, {result['threads']} thread(s), torch {result['torch']}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
