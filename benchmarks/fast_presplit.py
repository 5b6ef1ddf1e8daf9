"""Tokens per chunk of FAST with and without the GPT-2 regex pre-split, against our FastTokenizer.

The published FAST processor turns each rounded DCT coefficient ``c`` into ``chr(c - min_token)``
and trains a byte-level BPE (Hugging Face ``tokenizers``) whose pre-tokenizer first splits the
string with GPT-2's regex. This script rebuilds that pipeline with ``tokenizers`` (regex on, as
published, and off) and fits our :class:`beast.FastTokenizer` (one character per integer, no
byte mapping, no pre-split) on the same training chunks, then reports the mean, min and max
number of tokens per held-out chunk. Data: the built-in smooth episodes, D = 7, with and
without a binary gripper (DoF 6), quantile-normalised as FAST asks (1 % / 99 % to -1 / +1),
scale 10, BPE vocabulary 1024.

Run: ``.venv/bin/python benchmarks/fast_presplit.py [--train 2000] [--test 500]``
"""

from __future__ import annotations

import argparse

import numpy as np
import scipy.fft
from tokenizers import Tokenizer, decoders, models, pre_tokenizers, trainers

from beast import FastTokenizer
from beast.data import sliding_chunks, synthetic_episodes


def _published_style_lengths(train: np.ndarray, test: np.ndarray, *, use_regex: bool, vocab: int, scale: float):
    def coefficients(x: np.ndarray) -> np.ndarray:
        return np.rint(scipy.fft.dct(x, type=2, norm="ortho", axis=1) * scale).astype(np.int64).reshape(len(x), -1)

    c_train, c_test = coefficients(train), coefficients(test)
    low = int(c_train.min())

    def strings(c: np.ndarray) -> list[str]:
        return ["".join(chr(max(int(v) - low, 0)) for v in row) for row in c]

    bpe = Tokenizer(models.BPE())
    bpe.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False, use_regex=use_regex)
    bpe.decoder = decoders.ByteLevel()
    span = int(c_train.max()) - low
    trainer = trainers.BpeTrainer(
        vocab_size=vocab, min_frequency=2, show_progress=False, max_token_length=10000,
        initial_alphabet=[chr(i) for i in range(span + 1)],
    )  # fmt: skip
    bpe.train_from_iterator(strings(c_train), trainer)
    return np.array([len(e.ids) for e in bpe.encode_batch(strings(c_test), add_special_tokens=False)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--train", type=int, default=2000, help="training chunks")
    parser.add_argument("--test", type=int, default=500, help="held-out chunks")
    parser.add_argument("--vocab", type=int, default=1024, help="BPE vocabulary")
    parser.add_argument("--scale", type=float, default=10.0, help="DCT scale")
    args = parser.parse_args()

    print("| T | gripper DoF | published pre-split (regex on) | regex off | ours | regex on vs ours |")
    print("|---|---|---|---|---|---|")
    for T in (20, 50):
        for grippers in ((), (6,)):
            episodes = synthetic_episodes(64, 400, 7, chunk_len=T, seed=0, gripper_dims=grippers)
            chunks = sliding_chunks(episodes, T, stride=5)
            rng = np.random.default_rng(0)
            rows = rng.permutation(len(chunks))
            train, test = chunks[rows[: args.train]], chunks[rows[args.train : args.train + args.test]]
            lo, hi = np.quantile(train, 0.01, axis=(0, 1)), np.quantile(train, 0.99, axis=(0, 1))
            hi = np.where(hi > lo, hi, lo + 1)

            def normalise(x: np.ndarray, lo=lo, hi=hi) -> np.ndarray:
                return np.clip(2 * (x - lo) / (hi - lo) - 1, -1, 1)

            kw = dict(vocab=args.vocab, scale=args.scale)
            on = _published_style_lengths(normalise(train), normalise(test), use_regex=True, **kw)
            off = _published_style_lengths(normalise(train), normalise(test), use_regex=False, **kw)
            ours_tok = FastTokenizer(7, T, vocab_size=args.vocab, scale=args.scale).fit(train)
            ours = ours_tok.token_lengths(ours_tok.encode(test))

            def cell(n: np.ndarray) -> str:
                return f"{n.mean():.1f} [{n.min()}, {n.max()}]"

            extra = 100 * (on.mean() / ours.mean() - 1)
            dof = grippers[0] if grippers else "-"
            print(f"| {T} | {dof} | {cell(on)} | {cell(off)} | {cell(ours)} | {extra:+.1f} % |")


if __name__ == "__main__":
    main()
