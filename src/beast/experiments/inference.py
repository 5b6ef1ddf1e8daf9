"""``beast bench-inference``: latency per chunk and throughput of every policy, side by side (the paper's Table 3).

Every policy is built at the sizes of one preset with random weights (speed does not depend
on them), its tokenizer fitted on synthetic smooth actions, and asked for chunks from batches
of random observations. The candidates are timed interleaved round by round
(:func:`~beast.experiments.timing.median_seconds`), so machine noise hits them alike;
ratios between rows of one run are what to compare across machines.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from beast import _arrays as xp
from beast._config import ConfigMixin, bounded
from beast._io import write_json_atomic
from beast.data.chunks import move_batch
from beast.experiments.timing import median_seconds

__all__ = ["InferenceBenchSettings", "inference_variants", "run_inference_benchmark"]


def inference_variants() -> dict[str, tuple[str, dict[str, Any], str]]:
    """Every row the benchmark can time, ``{row: (policy, config overrides, label)}``, as the policies declare them."""
    from beast.policies import POLICIES

    return {
        row: (name, dict(overrides), label)
        for name, spec in POLICIES.items()
        for row, (overrides, label) in spec.bench_variants().items()
    }


def default_rows() -> tuple[str, ...]:
    """The rows timed by default: every row of the policies registered with ``bench_by_default``."""
    from beast.policies import POLICIES

    specs = [POLICIES[name] for name in sorted(POLICIES)]  # a stable order, whatever imported the policies first
    return tuple(row for spec in specs if spec.bench_by_default for row in spec.bench_variants())


def speedups() -> dict[str, tuple[str, str, str]]:
    """``{key: (slow row, fast row, sentence)}``: the ratios the policies declare (``PolicySpec.speedups``)."""
    from beast.policies import POLICIES

    return {key: value for spec in POLICIES.values() for key, value in spec.speedups.items()}


@dataclass
class InferenceBenchSettings(ConfigMixin):
    """What ``beast bench-inference`` times.

    Args:
    policies: rows of :func:`inference_variants` (what each policy folder declares).
    preset: the policies' size preset (``"cpu"``, ``"default"``: the papers' sizes, or ``"paper"``;
        a policy without it uses its ``"default"``).
    obs: ``"state"`` (joints + 7-D object pose) or ``"pixels"`` (``cameras`` at ``image_size``);
        BEAST-F always reads the cameras.
    cameras, image_size: camera names and (H, W) with ``obs="pixels"``.
    action_dim: D (and the joint dimension).
    chunk_size, num_basis: override the presets' T and N.
    vlm: BEAST-F's Florence-2 (``"tiny"``, ``"random-base"``, ``"random-large"``: random weights,
        the real architectures; or a hub id / folder); default the preset's.
    batch_size: observations per call (1: a robot's control loop).
    repeats: timed calls per policy, after one warm-up call.
    device: ``"cpu"``, ``"cuda"``, ...
    amp: ``"none"`` or ``"bf16"`` (autocast).
    threads: CPU threads (``None``: torch's default).
    extra: ``{row: {policy field: value}}`` set on one row's config over its preset.
    """

    policies: tuple[str, ...] = field(default_factory=default_rows)
    preset: str = "cpu"
    obs: str = "state"
    action_dim: int = bounded(14, ge=1)
    chunk_size: int | None = bounded(None, ge=1)
    num_basis: int | None = bounded(None, ge=1)
    vlm: str | None = None
    cameras: tuple[str, ...] = ("top",)
    image_size: tuple[int, int] = bounded((120, 160), ge=1)
    batch_size: int = bounded(1, ge=1)
    repeats: int = bounded(10, ge=1)
    device: str = "cpu"
    amp: str = "none"
    threads: int | None = bounded(None, ge=1)
    extra: dict[str, dict[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        super().__post_init__()
        try:
            torch.device(self.device)
        except RuntimeError:
            raise ValueError(f"`device` expected 'cpu', 'cuda', 'cuda:<index>', ..., got {self.device!r}") from None
        known = inference_variants()
        unknown = sorted(set(self.policies) - set(known))
        if unknown:
            raise ValueError(f"`policies` expected names of {sorted(known)}, got {unknown}")
        if self.amp not in ("none", "bf16"):
            raise ValueError(f"`amp` expected 'none' or 'bf16', got {self.amp!r}")
        if self.batch_size < 1 or self.repeats < 1:
            raise ValueError(f"`batch_size` and `repeats` expected >= 1, got {self.batch_size}, {self.repeats}")


def _build(name: str, s: InferenceBenchSettings) -> tuple[torch.nn.Module, dict[str, torch.Tensor]]:
    from beast._config import field_types
    from beast.data import smooth_chunks
    from beast.policies import build_policy, fit_tokenizer, policy_spec
    from beast.training import make_configs

    policy, overrides, _ = inference_variants()[name]
    spec = policy_spec(policy)
    has = field_types(spec.config_class)
    fields = {"obs": "pixels" if spec.pixels_only else s.obs, "env_state_dim": 7, "cameras": list(s.cameras),
              "image_size": list(s.image_size), "action_dim": s.action_dim, "state_dim": s.action_dim}  # fmt: skip
    if s.chunk_size is not None:
        fields["chunk_size"] = s.chunk_size
    if s.num_basis is not None and "num_basis" in has:
        fields["num_basis"] = s.num_basis
    elif s.num_basis is not None and "tokenizer" in has:  # the token policies: BEAST's setting, if BEAST
        chosen = {**overrides, **s.extra.get(name, {})}.get("tokenizer", "beast")
        if (chosen if isinstance(chosen, str) else chosen.get("name", "beast")) == "beast":
            fields["tokenizer.num_basis"] = s.num_basis
    if s.vlm is not None and "vlm" in has:
        fields["vlm"] = s.vlm
    fields.update(overrides)
    fields.update(s.extra.get(name, {}))
    preset = s.preset if s.preset in spec.presets else "default"
    cfg, _ = make_configs(policy, preset=preset, overrides={f"policy.{k}": v for k, v in fields.items()})
    actions = smooth_chunks(64, cfg.chunk_size, cfg.action_dim, seed=0).reshape(-1, cfg.action_dim)
    model = build_policy(cfg, fit_tokenizer(cfg, actions)).to(s.device).eval()
    rng = np.random.default_rng(0)
    B = s.batch_size
    batch = {"qpos": torch.as_tensor(rng.normal(size=(B, cfg.state_dim)), dtype=torch.float32)}
    if cfg.obs == "state":
        batch["env_state"] = torch.as_tensor(rng.normal(size=(B, cfg.env_state_dim)), dtype=torch.float32)
    else:
        shape = (B, len(cfg.cameras), 3, *cfg.image_size)
        batch["images"] = torch.as_tensor(rng.integers(0, 256, shape), dtype=torch.uint8)
    return model, move_batch(batch, s.device)


def _row(name: str, model: torch.nn.Module, seconds: float, batch_size: int) -> dict[str, Any]:
    from beast.policies import policy_spec

    cfg = model.config
    policy, _, label = inference_variants()[name]
    describe = policy_spec(policy).outputs
    outputs, passes = describe(cfg) if describe is not None else (f"{cfg.chunk_size} actions", 1)
    return dict(
        name=name,
        label=label,
        outputs=outputs,
        forward_passes=passes,
        parameters_m=sum(p.numel() for p in model.parameters()) / 1e6,
        latency_ms=1e3 * seconds,
        actions_per_s=batch_size * cfg.chunk_size / seconds,
        chunk_size=cfg.chunk_size,
    )


def run_inference_benchmark(
    settings: InferenceBenchSettings, out_dir: str | Path | None = None, *, progress: bool = True
) -> dict[str, Any]:
    """Time ``predict_action_chunk`` of each policy; returns (and writes ``inference.json``/``.png``) the rows.

    ``rows``: latency per chunk (ms, median), throughput (actions/s = batch * T / latency),
    forward passes per chunk, parameters. The ratios the policies declare (``PolicySpec.speedups``,
    such as ``pd_over_ar``: BEAST-D's autoregressive latency over its parallel one) when both rows ran.
    """
    s = settings
    xp.available_device(s.device, argument="device")  # a clear error before any model is built
    if s.threads:
        torch.set_num_threads(s.threads)
    models, calls = {}, {}
    autocast = torch.autocast(torch.device(s.device).type, dtype=torch.bfloat16) if s.amp == "bf16" else nullcontext()
    for name in s.policies:
        model, batch = _build(name, s)
        models[name] = model

        def call(model: torch.nn.Module = model, batch: dict[str, torch.Tensor] = batch) -> None:
            with torch.no_grad(), autocast:
                model.predict_action_chunk(batch)

        calls[name] = call
    sync: Callable[[], None] = torch.cuda.synchronize if torch.device(s.device).type == "cuda" else lambda: None
    seconds = median_seconds(_with_progress(calls, s.repeats + 1, progress), s.repeats, sync)
    rows = [_row(name, models[name], seconds[name], s.batch_size) for name in s.policies]
    result: dict[str, Any] = {"settings": asdict(s), "device": _device_name(s.device), "rows": rows}
    for key, (slow, fast, _) in speedups().items():
        if slow in seconds and fast in seconds:
            result[key] = seconds[slow] / seconds[fast]
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out / "inference.json", result)
        _plot(result, out / "inference.png")
    return result


def _with_progress(calls: dict[str, Callable[[], None]], rounds: int, enabled: bool) -> dict[str, Callable[[], None]]:
    if not enabled:
        return calls
    from rich.progress import Progress

    bar = Progress(transient=True)
    task = bar.add_task("timing policies", total=rounds * len(calls))
    bar.start()
    done = {"n": 0}

    def wrap(fn: Callable[[], None]) -> Callable[[], None]:
        def timed() -> None:
            fn()
            done["n"] += 1
            bar.update(task, completed=done["n"])
            if done["n"] == rounds * len(calls):
                bar.stop()

        return timed

    return {name: wrap(fn) for name, fn in calls.items()}


def _device_name(device: str) -> str:
    if torch.device(device).type == "cuda":
        return torch.cuda.get_device_name(torch.device(device))
    import platform

    return f"CPU ({platform.processor() or platform.machine()}, {torch.get_num_threads()} threads)"


def markdown(result: dict[str, Any]) -> str:
    """The rows as a Markdown table."""
    s = result["settings"]
    from beast.policies import policy_spec

    variants = inference_variants()
    is_f = [policy_spec(variants[p][0]).pixels_only for p in s["policies"]]
    obs = "pixels" if all(is_f) else s["obs"]
    obs += " (BEAST-F: pixels)" if obs == "state" and any(is_f) else ""
    lines = [
        f"{result['device']}, preset {s['preset']}, obs {obs}, D {s['action_dim']}, batch {s['batch_size']}, "
        f"amp {s['amp']}",
        "",
        "| policy | outputs per chunk | forward passes | parameters (M) | latency per chunk (ms) | actions/s |",
        "|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['label']} | {r['outputs']} | {r['forward_passes']} | {r['parameters_m']:.2f} | "
            f"{r['latency_ms']:.1f} | {r['actions_per_s']:.0f} |"
        )
    for key, (_, _, sentence) in speedups().items():
        if key in result:
            lines += ["", sentence.format(result[key])]
    return "\n".join(lines)


def _plot(result: dict[str, Any], path: Path) -> None:
    from beast._plotting import pyplot

    try:
        plt = pyplot("the inference plot")
    except RuntimeError:
        return
    rows = result["rows"]
    fig, ax = plt.subplots(figsize=(7, 0.6 * len(rows) + 1.5))
    ax.barh([r["label"] for r in rows], [r["actions_per_s"] for r in rows], color="tab:blue")
    for i, r in enumerate(rows):
        ax.text(r["actions_per_s"], i, f" {r['latency_ms']:.1f} ms", va="center")
    ax.set_xscale("log")
    ax.invert_yaxis()
    ax.set_xlabel("throughput (actions/s, log scale); labels: latency per chunk")
    ax.set_title(f"inference at batch {result['settings']['batch_size']}: {result['device']}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
