"""Tokenizers on real human teleoperation: robosuite's own demonstrations, held out by episode.

The robosuite wheel (1.4.x, the one LIBERO runs on: ``pip install -e ".[libero]"``) ships the
human-teleoperated demonstrations of its examples under ``robosuite/models/assets/demonstrations/``
(robomimic-layout HDF5, 20 Hz operational-space delta actions):

* ``handover``: TwoArmHandover, two Pandas driven with SpaceMice, 14-D (two grippers), 7 episodes;
* ``lift``: Lift, one Panda driven with the keyboard (piecewise-constant commands), 7-D, 3 episodes;
* ``wipe``: Wipe, one Panda, 6-D (no gripper), 1 episode (its last 20 % held out).

Every episode is held out once (leave one episode out), every tokenizer fitted on the others, and
the held-out chunks (T steps, a start every 2) measured with :func:`beast.experiments.compare.heldout_errors`:
tokens per chunk, per-step and integrated error (normalised units), jerk, gripper switches,
decode failures clean and after one wrong token. The figures are means over the folds, weighted by
their held-out chunks. Handover's ``selection`` row is the fold the running-sum setting was chosen
on (``demo_6`` held out, with ``beast compare``); ``confirmation`` are the six folds that played no
part in choosing it.

Usage::

    .venv/bin/python benchmarks/teleop_tokenizers.py [--seq-len 20] [--out outputs/teleop]

Prints one table per data set and writes ``teleop.json`` and ``teleop.png``.
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from pathlib import Path

import numpy as np

from beast import BeastTokenizer
from beast._io import write_json_atomic
from beast._plotting import pyplot
from beast.data import load_episodes, read_action_space, sliding_chunks
from beast.experiments.compare import chunk_errors, heldout_errors, nan_to_none
from beast.normalization import RangeNormalizer

DATASETS = {"handover": "handover/panda_panda/demo.hdf5", "lift": "lift/demo.hdf5", "wipe": "wipe/panda/demo.hdf5"}
# (label, num_basis, degree, integrate, bounds_margin): the defaults at N 5 (suggest-n's pick on
# handover) and 10 (the official code's), and the running-sum fit at fewer tokens than FAST spends
# on handover, with the default margin and the wider one held-out episodes need (MARGINS: the sweep
# that chose it, on every fold).
BEAST_ROWS = (
    ("BEAST N=5", 5, 4, False, 0.1),
    ("BEAST N=10", 10, 4, False, 0.1),
    ("BEAST N=5 margin 0.3", 5, 4, False, 0.3),
    ("BEAST N=4 deg 3 running sum", 4, 3, True, 0.1),
    ("BEAST N=4 deg 3 running sum margin 0.3", 4, 3, True, 0.3),
    ("BEAST N=5 deg 3 running sum margin 0.3", 5, 3, True, 0.3),
)
MARGINS = (0.1, 0.3, 0.6, 1.0)
COLUMNS = ("tokens_mean", "mse", "integrated_mse", "jerk_ratio", "gripper_switch_count_errors",
           "decode_failures", "substitution_failures")  # fmt: skip


def demonstrations_folder() -> Path:
    """robosuite's demonstrations, found without importing robosuite."""
    spec = importlib.util.find_spec("robosuite")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit(
            "robosuite is not installed: pip install -e '.[libero]' (robosuite 1.4 ships the demonstrations)"
        )
    return Path(next(iter(spec.submodule_search_locations))) / "models" / "assets" / "demonstrations"


def folds(episodes: list[np.ndarray]) -> list[tuple[str, list[np.ndarray], list[np.ndarray]]]:
    """(name, training episodes, held-out episodes): leave one out, or one episode's last 20 %."""
    if len(episodes) == 1:
        ep = episodes[0]
        cut = int(0.8 * len(ep))
        return [("last 20 %", [ep[:cut]], [ep[cut:]])]
    return [(f"demo {i}", episodes[:i] + episodes[i + 1 :], [episodes[i]]) for i in range(len(episodes))]


def per_dof_tokenizers(train_eps: list[np.ndarray], seq_len: int, grip: tuple[int, ...], budget: int) -> list:
    """One 1-D running-sum tokenizer per DoF, ``budget`` tokens in all, N per arm DoF chosen greedily.

    The candidate "a number of basis functions per DoF at a fixed total": every arm DoF starts at
    N = 3 (degree 3), grippers keep N = 4, and each further token goes to the arm DoF whose
    integrated error it lowers most on an inner split of the training episodes (the last one held
    out), so the held-out fold plays no part in the choice.
    """
    inner_train, inner_test = sliding_chunks(train_eps[:-1], seq_len, 2), sliding_chunks(train_eps[-1:], seq_len, 2)
    D = inner_train.shape[2]
    norm = RangeNormalizer.fit(inner_train.reshape(-1, D), 0.01, 0.99)
    joint = [d for d in range(D) if d not in grip]
    counts = {d: 3 for d in joint} | {d: 4 for d in grip}
    cache: dict[tuple[int, int], float] = {}

    def error(d: int, n: int) -> float:
        if (d, n) not in cache:
            tok = _one_dof(d, n, grip, seq_len).fit(inner_train[..., d : d + 1])
            e = (tok.decode(tok.encode(inner_test[..., d : d + 1]))[..., 0] - inner_test[..., d]) / norm.scale[d]
            cache[(d, n)] = float(np.mean((np.cumsum(e, axis=1) / seq_len) ** 2))
        return cache[(d, n)]

    while sum(counts.values()) < budget:
        gains = {d: error(d, counts[d]) - error(d, counts[d] + 1) for d in joint if counts[d] < seq_len}
        counts[max(gains, key=gains.get)] += 1
    return [_one_dof(d, counts[d], grip, seq_len) for d in range(D)]


def _one_dof(d: int, n: int, grip: tuple[int, ...], seq_len: int) -> BeastTokenizer:
    if d in grip:
        return BeastTokenizer(1, seq_len, n, degree=3, gripper_dims=(0,))
    return BeastTokenizer(1, seq_len, n, degree=3, integrate=True, bounds_margin=0.3)


def per_dof_row(train_eps, train, test, seq_len, grip, kind, budget) -> dict:
    toks = [t.fit(train[..., d : d + 1]) for d, t in enumerate(per_dof_tokenizers(train_eps, seq_len, grip, budget))]
    decoded = np.concatenate([t.decode(t.encode(test[..., d : d + 1])) for d, t in enumerate(toks)], axis=2)
    norm = RangeNormalizer.fit(train.reshape(-1, train.shape[2]), 0.01, 0.99)
    errors = chunk_errors(test, decoded, norm, kind=kind, gripper_dims=grip)
    # (decode failures: not measured for this composite of 1-D tokenizers, "-")
    return {"name": f"BEAST per-DoF N running sum margin 0.3 ({budget} tokens)",
            "tokens_mean": float(sum(t.num_tokens for t in toks)), "decode_failures": float("nan"),
            "substitution_failures": float("nan"), "per_dof_num_basis": [t.num_basis for t in toks],
            **{k: v for k, v in errors.items() if k != "per_dof"}}  # fmt: skip


def measure(path: Path, seq_len: int) -> dict:
    episodes = load_episodes(path)
    space = read_action_space(path)
    grip = space.gripper_dims
    per_fold = []
    for name, train_eps, test_eps in folds(episodes):
        train, test = sliding_chunks(train_eps, seq_len, 2), sliding_chunks(test_eps, seq_len, 2)
        rows = []
        for label, n, degree, integrate, margin in BEAST_ROWS:
            options = {"degree": degree, "gripper_dims": grip, "integrate": integrate, "bounds_margin": margin}
            tok = BeastTokenizer(train.shape[2], seq_len, n, **options)
            others = ("fast", "binning") if label == BEAST_ROWS[0][0] else ()
            found = heldout_errors(tok.fit(train), train, test, kind=space.kind, gripper_dims=grip, others=others)
            found[0]["name"] = label
            rows += found
            if label == BEAST_ROWS[0][0]:  # the same tokenizer without quantisation: what the bins cost
                unquantised = tok.decode_continuous(tok.encode_continuous(test))
                norm = RangeNormalizer.fit(train.reshape(-1, train.shape[2]), 0.01, 0.99)
                errors = chunk_errors(test, unquantised, norm, kind=space.kind, gripper_dims=grip)
                rows.append({"name": f"{label} unquantised (continuous tokens)", "tokens_mean": float(tok.num_tokens),
                             "decode_failures": float("nan"), "substitution_failures": float("nan"),
                             **{k: v for k, v in errors.items() if k != "per_dof"}})  # fmt: skip
        if grip and len(train_eps) > 1:  # the per-DoF candidate, at the uniform N = 4 row's total
            rows.append(per_dof_row(train_eps, train, test, seq_len, grip, space.kind, 4 * train.shape[2]))
        for margin in MARGINS:
            tok = BeastTokenizer(train.shape[2], seq_len, 4, degree=3, gripper_dims=grip, integrate=True,
                                 bounds_margin=margin)  # fmt: skip
            (found,) = heldout_errors(tok.fit(train), train, test, kind=space.kind, gripper_dims=grip, others=())
            found["name"] = f"sweep: BEAST N=4 deg 3 running sum margin {margin}"
            rows.append(found)
        per_fold.append({"fold": name, "test_chunks": len(test), "rows": rows})
    return {"kind": space.kind, "gripper_dims": list(grip), "episodes": len(episodes),
            "action_dim": int(episodes[0].shape[1]), "folds": per_fold}  # fmt: skip


def pooled(folds_: list[dict]) -> dict[str, dict[str, float]]:
    """Per tokenizer, each column averaged over ``folds_`` weighted by their held-out chunks."""
    names = [r["name"] for r in folds_[0]["rows"]]
    weights = np.array([f["test_chunks"] for f in folds_], dtype=float)
    out = {}
    for i, name in enumerate(names):
        out[name] = {}
        for col in COLUMNS:
            values = np.array([f["rows"][i][col] for f in folds_], dtype=float)
            ok = ~np.isnan(values)
            out[name][col] = float(np.average(values[ok], weights=weights[ok])) if ok.any() else float("nan")
    return out


def table(title: str, rows: dict[str, dict[str, float]], kind: str) -> str:
    def f(v: float, fmt: str) -> str:
        return "-" if np.isnan(v) else fmt.format(v)

    header = ("tokenizer", "tokens / chunk", "per-step MSE", "integrated MSE", "jerk / true", "gripper switches wrong",
              "decode failures", "fail after 1 wrong token")  # fmt: skip
    lines = [f"### {title}", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, r in rows.items():
        integrated = f(r["integrated_mse"], "{:.2e}") if kind == "delta" else "-"
        lines.append(
            f"| {name} | {r['tokens_mean']:.1f} | {r['mse']:.2e} | {integrated} | {r['jerk_ratio']:.2f} | "
            f"{f(r['gripper_switch_count_errors'], '{:.1%}')} | {f(r['decode_failures'], '{:.1%}')} | "
            f"{f(r['substitution_failures'], '{:.1%}')} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seq-len", type=int, default=20)
    parser.add_argument("--out", type=Path, default=Path("outputs/teleop"))
    args = parser.parse_args()
    root = demonstrations_folder()
    start = time.perf_counter()
    results, report = {}, []
    for name, rel in DATASETS.items():
        r = measure(root / rel, args.seq_len)
        results[name] = r
        groups = {"all folds": r["folds"]}
        if name == "handover":
            groups = {"selection (demo 6 held out)": r["folds"][6:], "confirmation (demos 0-5)": r["folds"][:6],
                      "all folds": r["folds"]}  # fmt: skip
        r["pooled"] = {g: pooled(fs) for g, fs in groups.items()}
        for g, rows in r["pooled"].items():
            title = f"{name} ({r['action_dim']}-D {r['kind']}, {r['episodes']} episodes, T = {args.seq_len}): {g}"
            report.append(table(title, rows, r["kind"]))
            print(report[-1])
    seconds = time.perf_counter() - start
    print(f"{seconds:.0f} s")
    args.out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(args.out / "teleop.json", nan_to_none({"seq_len": args.seq_len, "seconds": seconds, **results}))
    (args.out / "teleop.md").write_text("\n".join(report))
    plot(args.out / "teleop.png", results)
    print(f"wrote {args.out / 'teleop.json'}, teleop.md and teleop.png")


def plot(path: Path, results: dict) -> None:
    plt = pyplot("the teleoperation plot")
    fig, axes = plt.subplots(1, len(results), figsize=(5 * len(results), 4), constrained_layout=True)
    for ax, (name, r) in zip(np.atleast_1d(axes), results.items(), strict=True):
        rows = r["pooled"]["all folds"]
        key = "integrated_mse" if r["kind"] == "delta" else "mse"
        for label, v in rows.items():
            ax.scatter(v["tokens_mean"], v[key], s=30)
            ax.annotate(label, (v["tokens_mean"], v[key]), fontsize=7, xytext=(3, 3), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("tokens per chunk")
        ax.set_ylabel(("integrated" if key == "integrated_mse" else "per-step") + " MSE (normalised, held out)")
        ax.set_title(f"{name} ({r['action_dim']}-D, {r['episodes']} episodes)")
    fig.suptitle("robosuite's human demonstrations: error against tokens, leave one episode out")
    fig.savefig(path, dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    main()
