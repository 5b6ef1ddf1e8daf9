"""Greedy chunk errors of trained token policies (BEAST PD/AR, Binning-AR, FAST-AR) on fresh demonstrations.

    .venv/bin/python benchmarks/token_heads.py OUT_JSON RUN [RUN ...]

Records 10 TransferCube demonstrations with seeds 5000-5009 (unseen in training; the image size
and observations of the first run), then for every run predicts a chunk greedily at every
``chunk_size``-th step of every demonstration from the demonstrated observation, with the
action before it as ``init_action``, exactly as the controller would. Prints and writes (JSON,
and a PNG beside it) per run: the mean absolute error of the arm joints (mrad; a FAST chunk
that does not decode counts as the held pose the controller would execute, and the error over
the decoded chunks alone is given too) and of the grippers, the tokens per chunk, the FAST
chunks that did not decode, and the median time per predicted chunk (one thread, batch 1).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from beast.data import ChunkDataset, load_demonstrations
from beast.envs.aloha import ARM_JOINTS, GRIPPER_JOINTS
from beast.envs.recording import record_demonstrations
from beast.policies import load_trained_policy

ARM, GRIPPERS = list(ARM_JOINTS), list(GRIPPER_JOINTS)
LABELS = {
    ("beast", "parallel"): "BEAST-PD",
    ("beast", "autoregressive"): "BEAST-AR",
    ("binning", "autoregressive"): "Binning-AR",
    ("binning", "parallel"): "Binning-PD",
    ("fast", "autoregressive"): "FAST-AR",
}


def evaluate(run: Path, demos: Path) -> dict:
    model = load_trained_policy(run).model
    cfg = model.config
    cameras = cfg.cameras if cfg.obs == "pixels" else ()
    data = ChunkDataset(load_demonstrations(demos, cameras=cameras), cfg.chunk_size, cameras=cameras)
    rows = np.flatnonzero(data.index[:, 1] % cfg.chunk_size == 0)
    arm, grip, lengths, seconds, decoded, hold = [], [], [], [], [], []
    for row in rows:
        batch = data.batch(np.array([row]))
        valid = ~batch["action_is_pad"][0]
        hold.append(float((batch["action"][0] - batch["prev_action"])[valid][:, ARM].abs().mean()))
        start = time.perf_counter()
        tokens = model.predict_tokens(batch)
        chunk, ok = model.decode_tokens(tokens, batch["prev_action"])
        seconds.append(time.perf_counter() - start)
        decoded.append(bool(ok[0]))
        if not ok[0]:  # what the executor does with it: hold the previous action
            chunk = batch["prev_action"][:, None].expand_as(chunk)
        lengths.append(int((tokens >= 0).sum()))
        err = (chunk - batch["action"]).abs()[0][valid]
        arm.append(float(err[:, ARM].mean()))
        grip.append(float(err[:, GRIPPERS].mean()))
    arm, decoded = np.array(arm), np.array(decoded)
    return {
        "run": str(run),
        "label": LABELS[(cfg.action_tokens, cfg.decoding)],
        "chunks": len(rows),
        "arm_mrad": 1e3 * float(arm.mean()),  # undecodable FAST chunks count as the held pose
        "arm_mrad_decoded": 1e3 * float(arm[decoded].mean()) if decoded.any() else None,
        "hold_pose_arm_mrad": 1e3 * float(np.mean(hold)),  # reference: the previous action held for T steps
        "gripper_mrad": 1e3 * float(np.mean(grip)),
        "tokens_per_chunk": float(np.mean(lengths)),
        "median_tokens_per_chunk": float(np.median(lengths)),
        "undecodable": int((~decoded).sum()),
        "ms_per_chunk": 1e3 * float(np.median(seconds)),
    }


def plot(results: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [r["label"] for r in results]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    axes[0].bar(labels, [r["arm_mrad"] for r in results], color="tab:blue")
    axes[0].axhline(results[0]["hold_pose_arm_mrad"], color="gray", linestyle="--", label="pose held")
    axes[0].legend()
    axes[0].set_ylabel("arm joint error (mrad)")
    axes[1].bar(labels, [r["ms_per_chunk"] for r in results], color="tab:orange")
    axes[1].set_ylabel("ms per chunk (1 CPU thread)")
    axes[1].set_yscale("log")
    for ax in axes:
        ax.tick_params(axis="x", rotation=20)
    fig.suptitle("Greedy chunks on 10 fresh TransferCube demos (tiny Florence-2 from scratch)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(out: Path, runs: list[Path]) -> None:
    torch.set_num_threads(1)
    first = load_trained_policy(runs[0]).model.config
    demos = Path(tempfile.mkdtemp()) / "fresh_transfer_cube.h5"
    obs = first.obs
    record_demonstrations(
        "aloha", ["transfer_cube"], 10, demos, obs=obs, cameras=first.cameras, image_size=first.image_size, seed=5000,
        progress=False,
    )  # fmt: skip
    results = []
    for run in runs:
        results.append(evaluate(run, demos))
        r = results[-1]
        decoded = "-" if r["arm_mrad_decoded"] is None else f"{r['arm_mrad_decoded']:.1f}"
        print(
            f"{r['label']:>10}: arm {r['arm_mrad']:.1f} mrad ({decoded} on decoded chunks), grippers "
            f"{r['gripper_mrad']:.1f} mrad, tokens/chunk mean {r['tokens_per_chunk']:.1f} median "
            f"{r['median_tokens_per_chunk']:.0f}, {r['undecodable']} undecodable of {r['chunks']}, "
            f"{r['ms_per_chunk']:.1f} ms/chunk (median)"
        )
    print(f"reference, the pose held for the whole chunk: arm {results[0]['hold_pose_arm_mrad']:.1f} mrad")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")
    plot(results, out.with_suffix(".png"))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("out", type=Path, help="JSON file to write (a PNG beside it)")
    parser.add_argument("runs", nargs="+", type=Path, help="run folders of beast train")
    args = parser.parse_args()
    main(args.out, args.runs)
