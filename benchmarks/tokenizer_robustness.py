"""Decoded error after one wrong token per chunk: BEAST's gripper encodings against each other.

For each (T, N), a tokenizer with one binary gripper DoF (D = 7, DoF 6) is fitted on 2000
built-in smooth chunks and encodes 2000 others; in every chunk one token (uniform position) is
replaced by a different uniform value, as a policy's occasional wrong prediction would. The
table gives the mean squared error in normalised units of the joints and of the gripper after
decoding, for the clean tokens and for the corrupted ones, and on the rows whose corrupted token
was a gripper token. ``switches`` is the default encoding (first state + ordered switch times),
``segments`` the official code's degree-0 spline.

Run: ``.venv/bin/python benchmarks/tokenizer_robustness.py [--chunks 2000] [--seed 0]``
"""

from __future__ import annotations

import argparse

import numpy as np

from beast import BeastTokenizer
from beast.data import smooth_chunks

GRIPPER = 6


def substitute(tokens: np.ndarray, vocab_size: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """One token per row replaced by another value; returns the tokens and the replaced positions."""
    bad = tokens.copy()
    rows = np.arange(len(bad))
    pos = rng.integers(0, bad.shape[1], len(bad))
    shift = rng.integers(1, vocab_size, len(bad))  # never the same value
    bad[rows, pos] = (bad[rows, pos] + shift) % vocab_size
    return bad, pos


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--chunks", type=int, default=2000, help="training and test chunks each")
    parser.add_argument("--seed", type=int, default=0, help="seed of the substitutions")
    args = parser.parse_args()
    D = 7
    print(
        "| T | N | gripper encoding | clean: joints | clean: gripper | 1 wrong token: joints | gripper "
        "| gripper, rows with a wrong gripper token |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for T, N in ((50, 10), (50, 15), (20, 10), (20, 5)):
        train = smooth_chunks(args.chunks, T, D, seed=1, gripper_dims=(GRIPPER,))
        test = smooth_chunks(args.chunks, T, D, seed=2, gripper_dims=(GRIPPER,))
        for encoding in ("switches", "segments"):
            tok = BeastTokenizer(D, T, N, gripper_dims=(GRIPPER,), gripper_encoding=encoding).fit(train)
            tokens = tok.encode(test)
            bad, pos = substitute(tokens, tok.vocab_size, np.random.default_rng(args.seed))
            truth = tok.normalizer.normalize(test)
            clean = (tok.normalizer.normalize(tok.decode(tokens)) - truth) ** 2
            wrong = (tok.normalizer.normalize(tok.decode(bad)) - truth) ** 2
            joints = [d for d in range(D) if d != GRIPPER]
            hit = pos % D == GRIPPER
            print(
                f"| {T} | {N} | {encoding} | {clean[..., joints].mean():.2e} | {clean[..., GRIPPER].mean():.4f} "
                f"| {wrong[..., joints].mean():.4f} | {wrong[..., GRIPPER].mean():.4f} "
                f"| {wrong[hit][..., GRIPPER].mean():.3f} ({hit.mean():.0%} of rows) |"
            )


if __name__ == "__main__":
    main()
