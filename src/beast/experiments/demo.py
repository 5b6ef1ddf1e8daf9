"""``beast demo``: fit BEAST on built-in smooth chunks, show tokens, errors and continuity.

The continuity part simulates a policy: three consecutive chunks of one long trajectory are
encoded, every token is perturbed by a random integer in ``[-noise, noise]`` (standing in for
prediction error), and the chunks are decoded and executed one after another, either
independently, with C0 continuity (``init_action`` = last executed action) or with C0 + C1
(``init_velocity`` too). Same tokens and same noise for all three.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from beast._config import ConfigMixin, bounded
from beast._io import write_json_atomic
from beast._plotting import pyplot
from beast.data import smooth_chunks
from beast.tokenizer import BeastTokenizer

__all__ = ["DemoSettings", "run_demo"]


@dataclass
class DemoSettings(ConfigMixin):
    """Args:
    seq_len: steps per chunk ``T``.
    action_dim: DoF ``D``; the last one is a binary gripper.
    num_basis: ``N`` of the tokenizer shown in the plots.
    control_hz: control rate; a chunk lasts ``seq_len / control_hz`` seconds.
    num_chunks: chunks used to fit the tokenizer.
    token_noise: simulated prediction error, in bins, for the continuity panels.
    seed: seed of the data and of the noise.
    """

    seq_len: int = bounded(50, ge=1)
    action_dim: int = bounded(7, ge=1)
    num_basis: int = bounded(10, ge=1)
    control_hz: float = bounded(50.0, gt=0)
    num_chunks: int = bounded(1000, ge=2)
    token_noise: int = bounded(3, ge=0)
    seed: int = bounded(0, ge=0)


def _execute(tok: BeastTokenizer, tokens: np.ndarray, start: np.ndarray, start_vel: np.ndarray, mode: str, dur: float):
    """Decode consecutive chunks as a robot executes them.

    Returns a dict with the dense curves of each chunk (``u`` in [0, 1], 101 points) for
    position and velocity, each (3, 101, D), and per boundary the gap in position and velocity
    between where the new chunk's curve starts (u = 0) and where the robot is (the last
    executed action and the velocity it was moving at), each (3, D).
    """
    dense = np.linspace(0.0, 1.0, 101)
    curves, vel_curves, pos_gap, vel_gap = [], [], [], []
    last, last_vel = start, start_vel
    for chunk_tokens in tokens:
        kwargs: dict = {}
        if mode in ("C0", "C0+C1"):
            kwargs["init_action"] = last
        if mode == "C0+C1":
            kwargs["init_velocity"] = last_vel
        p = tok.decode(chunk_tokens, times=dense, duration=dur, **kwargs)
        v = tok.decode(chunk_tokens, times=dense, derivative=1, duration=dur, **kwargs)
        pos_gap.append(np.abs(p[0] - last))
        vel_gap.append(np.abs(v[0] - last_vel))
        curves.append(p)
        vel_curves.append(v)
        last, last_vel = p[-1], v[-1]  # u = 1 is the chunk's last step
    return {
        "u": dense,
        "position": np.stack(curves),
        "velocity": np.stack(vel_curves),
        "position_gap": np.stack(pos_gap),
        "velocity_gap": np.stack(vel_gap),
    }


def run_demo(out_dir: str | Path, settings: DemoSettings | None = None, console: Console | None = None) -> dict:
    """Run the demo, print its tables and write ``demo.png`` and ``demo.json`` to ``out_dir``."""
    s = settings or DemoSettings()
    console = console or Console()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    T, D = s.seq_len, s.action_dim
    grip = (D - 1,)
    dur = T / s.control_hz
    train = smooth_chunks(s.num_chunks, T, D, seed=s.seed, gripper_dims=grip)
    test = smooth_chunks(200, T, D, seed=s.seed + 1, gripper_dims=grip)

    tok = BeastTokenizer(D, T, s.num_basis, gripper_dims=grip).fit(train)
    tokens = tok.encode(test[0])
    table = Table(title=f"Tokens of one chunk: {T} steps x {D} DoF -> {tok.num_tokens} tokens (row k: control point k)")
    table.add_column("k")
    for d in range(D):
        table.add_column(f"DoF {d}" + (" (gripper)" if d in grip else ""), justify="right")
    for k, row in enumerate(tokens.reshape(s.num_basis, D)):
        table.add_row(str(k), *map(str, row))
    console.print(table)

    errors = []
    table = Table(title="Reconstruction error, 200 held-out chunks, normalised units")
    for col in ("N", "tokens", "T*D/tokens", "joint MSE", "joint max err", "gripper MSE", "segments gripper MSE"):
        table.add_column(col, justify="right")
    for n in (5, 10, 15):
        t_n = BeastTokenizer(D, T, n, gripper_dims=grip).fit(train)
        seg = BeastTokenizer(D, T, n, gripper_dims=grip, gripper_encoding="segments").fit(train)
        norm = t_n.normalizer.normalize
        err = norm(t_n.decode(t_n.encode(test))) - norm(test)
        err_seg = seg.normalizer.normalize(seg.decode(seg.encode(test))) - seg.normalizer.normalize(test)
        row = {
            "num_basis": n,
            "tokens_per_chunk": t_n.num_tokens,
            "compression": T * D / t_n.num_tokens,
            "joint_mse": float(np.mean(err[..., :-1] ** 2)),
            "joint_max_abs_err": float(np.abs(err[..., :-1]).max()),
            "gripper_mse": float(np.mean(err[..., -1] ** 2)),
            "gripper_mse_segments": float(np.mean(err_seg[..., -1] ** 2)),
        }
        errors.append(row)
        table.add_row(
            str(n),
            str(row["tokens_per_chunk"]),
            f"{row['compression']:.1f}x",
            f"{row['joint_mse']:.2e}",
            f"{row['joint_max_abs_err']:.3f}",
            f"{row['gripper_mse']:.3g}",
            f"{row['gripper_mse_segments']:.3g}",
        )
    console.print(table)

    # Three consecutive chunks of one trajectory; sample 0 is the action before the first chunk.
    long = smooth_chunks(1, 3 * T + 1, D, seed=s.seed + 2, span=3.0, gripper_dims=grip)[0]
    chunks = long[1:].reshape(3, T, D)
    rng = np.random.default_rng(s.seed)
    noise = rng.integers(-s.token_noise, s.token_noise + 1, size=(3, tok.num_tokens))
    start_vel = (long[1] - long[0]) * s.control_hz
    runs = {}
    for mode in ("independent", "C0", "C0+C1"):
        init = {"init_action": long[0]} if mode != "independent" else {}
        # Encode each chunk as training would: from the action before it, in the ground truth.
        clean = np.stack([tok.encode(chunks[k], **({"init_action": long[k * T]} if init else {})) for k in range(3)])
        noisy = np.clip(clean + noise, 0, tok.vocab_size - 1)
        runs[mode] = _execute(tok, noisy, long[0], start_vel, mode, dur)

    jumps = {}
    table = Table(title=f"Chunk boundaries, tokens perturbed by +-{s.token_noise} bins (joint DoFs, raw units)")
    for col in ("continuity", "max position gap", "max velocity gap [1/s]"):
        table.add_column(col, justify="right")
    for mode, run in runs.items():
        jumps[mode] = {
            "max_position_gap": float(run["position_gap"][:, :-1].max()),
            "max_velocity_gap": float(run["velocity_gap"][1:, :-1].max()),
        }
        table.add_row(mode, f"{jumps[mode]['max_position_gap']:.4f}", f"{jumps[mode]['max_velocity_gap']:.3f}")
    console.print(table)
    console.print(
        "gap = |start of the new chunk's curve (u = 0) - last executed action| (velocity: between the "
        "previous chunk's final velocity and the new curve's initial velocity, chunks 2 and 3)"
    )

    png = out / "demo.png"
    _plot(png, tok, test[0], long, runs, T, s)
    results = {"settings": s.__dict__, "reconstruction": errors, "boundaries": jumps, "tokens": tokens.tolist()}
    write_json_atomic(out / "demo.json", results)
    console.print(f"Figure written to [bold]{png.resolve()}[/bold]; numbers in {(out / 'demo.json').resolve()}")
    return results


def _plot(
    path: Path, tok: BeastTokenizer, chunk: np.ndarray, long: np.ndarray, runs: dict, T: int, s: DemoSettings
) -> None:
    plt = pyplot("the demo plot")
    D = s.action_dim
    fig, axes = plt.subplots(3, 4, figsize=(18, 11), constrained_layout=True)
    step = np.arange(1, T + 1)
    fine = np.linspace(0, 1, 400)
    tokens = tok.encode(chunk)
    dense = tok.decode(tokens, times=fine)
    for i, d in enumerate([0, 1, 2, D - 1]):
        ax = axes[0, i]
        ax.plot(step, chunk[:, d], "o", ms=3, color="tab:orange", label="ground truth")
        ax.plot(fine * T, dense[:, d], "-", color="tab:blue", label=f"decoded (N={tok.num_basis}, 400 points)")
        ax.set_title(f"DoF {d}" + (" (binary gripper, switch encoding)" if d == D - 1 else ""))
        ax.set_xlabel("step")
        ax.legend(fontsize=8)
    t_all = np.arange(0, 3 * T + 1)
    colors = {"independent": "tab:red", "C0": "tab:blue", "C0+C1": "tab:green"}
    panels = [
        ("position", ("independent", "C0"), "position"),
        ("velocity", ("C0", "C0+C1"), "velocity [units/s]"),
    ]
    for row, (key, modes, label) in enumerate(panels, start=1):
        for i, (d, zoom) in enumerate([(0, False), (1, False), (0, True), (1, True)]):
            ax = axes[row, i]
            shown = []
            if key == "position":
                ax.plot(t_all, long[:, d], color="tab:orange", lw=4, alpha=0.35, label="ground truth")
                shown.append((t_all, long[:, d]))
            for mode in modes:
                run = runs[mode]
                for k in range(3):
                    x = (k + run["u"]) * T
                    ax.plot(x, run[key][k, :, d], color=colors[mode], lw=1.3, label=mode if k == 0 else None)
                    shown.append((x, run[key][k, :, d]))
            for k in (1, 2):
                ax.axvline(k * T, color="gray", ls=":", lw=1)
            if zoom:
                ax.set_xlim(T - 5, T + 5)
                visible = np.concatenate([y[np.abs(x - T) <= 5] for x, y in shown])
                pad = 0.1 * np.ptp(visible) + 1e-6
                ax.set_ylim(visible.min() - pad, visible.max() + pad)
                ax.set_title(f"DoF {d}: {label}, zoom on the first boundary")
            else:
                ax.set_title(f"DoF {d}: {label}, 3 chunks, tokens +-{s.token_noise} bins")
            ax.set_xlabel("step")
            ax.legend(fontsize=8)
    fig.suptitle(
        f"BEAST demo: T={T}, D={D}, N={tok.num_basis}, degree {tok.degree}, {tok.vocab_size} bins "
        f"({tok.num_tokens} tokens per chunk)"
    )
    fig.savefig(path, dpi=90)
    plt.close(fig)
