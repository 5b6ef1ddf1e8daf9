"""``beast toy``: the paper's toy experiment (§5.1), BEAST against binning with one transformer.

Our reading of the setup (the paper leaves these open; every choice is an option)
--------------------------------------------------------------------------------
* **Targets.** A chunk is 1 s at 100 Hz: steps ``t = 1..100`` at ``u = t / 100``, 1 DoF. Its 3
  context points sit at ``u = 0, 0.5, 1`` with values drawn from U(-1, 1); the target is the
  natural cubic spline through them (scipy ``CubicSpline``). ``u = 0`` is the action before
  the chunk, so the first context point is where the chunk starts. 2000 training chunks and
  200 test sequences.
* **Three chunks.** A test sequence has 7 context points at ``u = 0, 0.5, ..., 3``; chunk ``k``
  is the natural cubic spline through points ``2k, 2k + 1, 2k + 2`` (the same task as in
  training), so consecutive chunks meet at a shared point. Chunks are predicted one after the
  other from their own context points; BEAST decodes each with ``init_action`` = the last
  action it executed (the first chunk starts from the first context point).
* **One model.** A small decoder-only transformer (:class:`beast.models.Transformer`, 4 layers,
  width 64, 4 heads) for every tokenizer, the 3 context points as prefix embeddings
  ``Linear((u, y))``, a 256-way head, cross-entropy on tokens, AdamW with warmup and cosine
  decay, 8000 steps of batch 32 each.
* **Tokenizers**, all from this package, fitted on the training chunks:
  - *BEAST*: ``BeastTokenizer(1, 100, num_basis=5)`` (degree 4), encoded with ``init_action``
    = the first context point; 5 tokens, generated autoregressively (5 forward passes).
  - *BEAST (PD)*: the same tokens in one forward pass: 5 learned query embeddings after the
    prefix, bidirectional attention.
  - *Binning+AC*: ``BinningTokenizer(1, 100)``: 100 tokens, generated autoregressively.
  - *Binning*: single-step, ``BinningTokenizer(1, 1)``, as OpenVLA: each step's action is
    predicted from the observation alone (the context points and the step's time), one
    forward pass per step, no memory of earlier actions.
* **Metrics.** MSE of the first chunk of each test sequence (mean ± std over the 200
  sequences; the paper's figures), MSE over all three chunks, and the boundary jump: how far
  the decoded step across a chunk boundary differs from the true one (mean over boundaries).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table
from scipy.interpolate import CubicSpline
from torch import nn

from beast._config import ConfigMixin, bounded
from beast._io import write_json_atomic
from beast._plotting import pyplot
from beast.baselines import BinningTokenizer
from beast.models import KVCache, Transformer, TransformerConfig
from beast.tokenizer import BeastTokenizer

__all__ = ["PAPER", "ToySettings", "make_toy_data", "run_toy"]

# Table in §5.1: MSE on 200 test sequences, mean and std.
PAPER = {"BEAST": (0.0004, 0.0005), "Binning+AC": (0.0009, 0.0013), "Binning": (0.0215, 0.0216)}


@dataclass
class ToySettings(ConfigMixin):
    """Args:
    num_train, num_test: training chunks and three-chunk test sequences.
    seq_len: steps per chunk (1 s at 100 Hz).
    num_basis: BEAST control points (5 in the paper).
    num_chunks: consecutive chunks per test sequence.
    steps, batch_size, lr, warmup: training of each model.
    d_model, n_layer, n_head, dropout: the transformer, the same for every tokenizer.
    threads: torch CPU threads.
    seed: seed of data, initialisation and batches.
    """

    num_train: int = bounded(2000, ge=1)
    num_test: int = bounded(200, ge=1)
    seq_len: int = bounded(100, ge=1)
    num_basis: int = bounded(5, ge=1)
    num_chunks: int = bounded(3, ge=1)
    steps: int = bounded(8000, ge=1)
    batch_size: int = bounded(32, ge=1)
    lr: float = bounded(1e-3, gt=0)
    warmup: int = bounded(200, ge=0)
    d_model: int = bounded(64, ge=1)
    n_layer: int = bounded(4, ge=1)
    n_head: int = bounded(4, ge=1)
    dropout: float = bounded(0.0, ge=0, lt=1)
    threads: int = bounded(2, ge=1)
    seed: int = bounded(0, ge=0)

    @classmethod
    def quick(cls, seed: int = 0) -> ToySettings:
        """The test suite's run: same models, less data and 150 steps (well under 2 minutes)."""
        return cls(num_train=400, num_test=40, steps=150, seed=seed)


def make_toy_data(num: int, num_chunks: int, seq_len: int, rng: np.random.Generator):
    """Context points and targets.

    Returns
    -------
    context : ndarray (num, 2 * num_chunks + 1)
        Values at ``u = 0, 0.5, ..., num_chunks``.
    targets : ndarray (num, num_chunks, seq_len)
        Chunk ``k``: the natural cubic spline through context points ``2k..2k+2`` at ``u = t / T``.
    """
    context = rng.uniform(-1, 1, (num, 2 * num_chunks + 1))
    u = np.arange(1, seq_len + 1) / seq_len
    targets = np.stack(
        [
            CubicSpline([0.0, 0.5, 1.0], context[:, 2 * k : 2 * k + 3].T, bc_type="natural")(u).T
            for k in range(num_chunks)
        ],
        axis=1,
    )
    return context, targets


# ---------------------------------------------------------------------------- models
class _ToyModel(nn.Module):
    """Shared parts: the transformer, the context-point embedding and the 256-way head."""

    def __init__(self, cfg: TransformerConfig, vocab_size: int) -> None:
        super().__init__()
        self.transformer = Transformer(cfg)
        self.context = nn.Linear(2, cfg.d_model)  # (u, y) of a context point
        self.head = nn.Linear(cfg.d_model, vocab_size)
        self.vocab_size = vocab_size

    def prefix(self, ctx: torch.Tensor) -> torch.Tensor:
        """(B, 3) context values at u = 0, 0.5, 1 -> (B, 3, d) embeddings."""
        u = torch.tensor([0.0, 0.5, 1.0], device=ctx.device).expand_as(ctx)
        return self.context(torch.stack([u, ctx], dim=-1))


class AutoregressiveModel(_ToyModel):
    """[context, BOS, t_1 .. t_L], causal: next-token prediction, greedy decoding with a KV cache."""

    def __init__(self, cfg: TransformerConfig, vocab_size: int, length: int) -> None:
        super().__init__(cfg, vocab_size)
        self.length = length
        self.tokens = nn.Embedding(vocab_size + 1, cfg.d_model)  # last id: BOS

    def loss(self, ctx: torch.Tensor, tokens: torch.Tensor) -> torch.Tensor:
        bos = torch.full_like(tokens[:, :1], self.vocab_size)
        x = torch.cat([self.prefix(ctx), self.tokens(torch.cat([bos, tokens[:, :-1]], 1))], 1)  # (B, 3+L, d)
        logits = self.head(self.transformer(x, causal=True)[:, ctx.shape[1] :])  # (B, L, V)
        return F.cross_entropy(logits.reshape(-1, self.vocab_size), tokens.reshape(-1))

    @torch.no_grad()
    def generate(self, ctx: torch.Tensor) -> torch.Tensor:
        """Greedy tokens (B, L): L forward passes, each on one new position."""
        cache = KVCache()
        bos = torch.full((len(ctx), 1), self.vocab_size, device=ctx.device)
        x = torch.cat([self.prefix(ctx), self.tokens(bos)], 1)
        out = []
        for _ in range(self.length):
            nxt = self.head(self.transformer(x, causal=True, cache=cache)[:, -1]).argmax(-1)  # (B,)
            out.append(nxt)
            x = self.tokens(nxt[:, None])
        return torch.stack(out, 1)


class ParallelModel(_ToyModel):
    """[context, q_1 .. q_L], bidirectional: all L tokens from one forward pass."""

    def __init__(self, cfg: TransformerConfig, vocab_size: int, length: int) -> None:
        super().__init__(cfg, vocab_size)
        self.queries = nn.Parameter(torch.randn(length, cfg.d_model) * 0.02)

    def logits(self, ctx: torch.Tensor) -> torch.Tensor:
        x = torch.cat([self.prefix(ctx), self.queries.expand(len(ctx), -1, -1)], 1)
        return self.head(self.transformer(x, causal=False)[:, ctx.shape[1] :])  # (B, L, V)

    def loss(self, ctx: torch.Tensor, tokens: torch.Tensor) -> torch.Tensor:
        return F.cross_entropy(self.logits(ctx).reshape(-1, self.vocab_size), tokens.reshape(-1))

    @torch.no_grad()
    def generate(self, ctx: torch.Tensor) -> torch.Tensor:
        return self.logits(ctx).argmax(-1)


class SingleStepModel(_ToyModel):
    """[context, step(u_t)] -> token of a_t: one forward pass per step, no memory of actions (OpenVLA)."""

    def __init__(self, cfg: TransformerConfig, vocab_size: int, seq_len: int) -> None:
        super().__init__(cfg, vocab_size)
        self.step = nn.Linear(1, cfg.d_model)
        self.seq_len = seq_len

    def logits(self, ctx: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """Logits (B, V) of the action at steps ``t`` (B,), 1-based."""
        query = self.step((t.float() / self.seq_len)[:, None, None])  # (B, 1, d)
        return self.head(self.transformer(torch.cat([self.prefix(ctx), query], 1), causal=True)[:, -1])

    def loss(self, ctx: torch.Tensor, tokens: torch.Tensor) -> torch.Tensor:
        # One random step of each chunk per sample, as a per-step policy sees its data.
        t = torch.randint(1, self.seq_len + 1, (len(ctx),), device=ctx.device)
        return F.cross_entropy(self.logits(ctx, t), tokens[torch.arange(len(ctx)), t - 1])

    @torch.no_grad()
    def generate(self, ctx: torch.Tensor) -> torch.Tensor:
        return torch.stack(
            [self.logits(ctx, torch.full((len(ctx),), t)).argmax(-1) for t in range(1, self.seq_len + 1)], 1
        )


def _forward_passes(model: _ToyModel, ctx: torch.Tensor) -> int:
    """Transformer calls that ``model.generate`` makes for one chunk, counted with a forward hook."""
    calls = []
    handle = model.transformer.register_forward_hook(lambda *args: calls.append(1))
    try:
        model.eval().generate(ctx)
    finally:
        handle.remove()
    return len(calls)


# ---------------------------------------------------------------------------- experiment
@dataclass
class _Variant:
    name: str
    model: nn.Module
    tokenizer: BeastTokenizer | BinningTokenizer
    tokens_per_sequence: int


def _encode(variant: _Variant, targets: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Training tokens (B, L) of chunks (B, T)."""
    tok = variant.tokenizer
    if isinstance(tok, BeastTokenizer):
        return tok.encode(targets[..., None], starts[:, None])
    return tok.encode(targets.reshape(len(targets), -1, tok.seq_len, 1)).reshape(len(targets), -1)


def _decode(variant: _Variant, tokens: np.ndarray, init: np.ndarray) -> np.ndarray:
    """Actions (B, T) from generated tokens; BEAST continues from ``init`` (B,)."""
    tok = variant.tokenizer
    if isinstance(tok, BeastTokenizer):
        return tok.decode(tokens, init[:, None])[..., 0]
    return tok.decode(tokens.reshape(len(tokens), -1, tok.num_tokens)).reshape(len(tokens), -1)


def _train(variant: _Variant, ctx: torch.Tensor, tokens: torch.Tensor, s: ToySettings, progress: Progress) -> float:
    model = variant.model
    opt = torch.optim.AdamW(model.parameters(), lr=s.lr, betas=(0.9, 0.95), weight_decay=0.01)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt,
        lambda i: min(1.0, (i + 1) / s.warmup) * 0.5 * (1 + np.cos(np.pi * min(i, s.steps) / s.steps)),
    )
    gen = torch.Generator().manual_seed(s.seed)
    task = progress.add_task(variant.name, total=s.steps, loss=float("nan"))
    start = time.perf_counter()
    model.train()
    for _ in range(s.steps):
        idx = torch.randint(0, len(ctx), (s.batch_size,), generator=gen)
        loss = model.loss(ctx[idx], tokens[idx])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        sched.step()
        progress.update(task, advance=1, loss=loss.item())
    model.eval()
    return time.perf_counter() - start


def _rollout(variant: _Variant, context: np.ndarray, s: ToySettings) -> tuple[np.ndarray, float]:
    """Predicted chunks (B, K, T), one after the other, and seconds per sequence."""
    start = time.perf_counter()
    init = context[:, 0]
    chunks = []
    for k in range(s.num_chunks):
        ctx = torch.tensor(context[:, 2 * k : 2 * k + 3], dtype=torch.float32)
        tokens = variant.model.generate(ctx).numpy()
        chunk = _decode(variant, tokens, init)
        chunks.append(chunk)
        init = chunk[:, -1]  # the last executed action
    return np.stack(chunks, 1), (time.perf_counter() - start) / len(context)


def run_toy(out_dir: str | Path, settings: ToySettings | None = None, console: Console | None = None) -> dict:
    """Train the four models, evaluate them and write ``results.json`` and ``toy.png``."""
    s = settings or ToySettings()
    console = console or Console()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(s.threads)
    rng = np.random.default_rng(s.seed)
    train_ctx, train_y = make_toy_data(s.num_train, 1, s.seq_len, rng)
    test_ctx, test_y = make_toy_data(s.num_test, s.num_chunks, s.seq_len, rng)
    train_y, train_ctx = train_y[:, 0], train_ctx  # (B, T), (B, 3)

    beast = BeastTokenizer(1, s.seq_len, s.num_basis).fit(train_y[..., None])
    chunk_bins = BinningTokenizer(1, s.seq_len).fit(train_y[..., None])
    step_bins = BinningTokenizer(1, 1).fit(train_y.reshape(-1, 1))
    cfg = TransformerConfig(s.d_model, s.n_layer, s.n_head, dropout=s.dropout, max_len=s.seq_len + 8)
    V = 256
    torch.manual_seed(s.seed)
    variants = [
        _Variant("BEAST", AutoregressiveModel(cfg, V, s.num_basis), beast, s.num_basis),
        _Variant("BEAST (PD)", ParallelModel(cfg, V, s.num_basis), beast, s.num_basis),
        _Variant("Binning+AC", AutoregressiveModel(cfg, V, s.seq_len), chunk_bins, s.seq_len),
        _Variant("Binning", SingleStepModel(cfg, V, s.seq_len), step_bins, s.seq_len),
    ]
    ctx_t = torch.tensor(train_ctx, dtype=torch.float32)
    rows, predictions = [], {}
    columns = (
        TextColumn("{task.description:<12}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TextColumn("loss {task.fields[loss]:.3f}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=console) as progress:
        for v in variants:
            tokens = torch.tensor(_encode(v, train_y, train_ctx[:, 0]))
            torch.manual_seed(s.seed)
            train_time = _train(v, ctx_t, tokens, s, progress)
            pred, infer_time = _rollout(v, test_ctx, s)
            predictions[v.name] = pred
            err = pred - test_y  # (B, K, T)
            mse_first = np.mean(err[:, 0] ** 2, axis=1)
            mse_all = np.mean(err**2, axis=(1, 2))
            step_pred = pred[:, 1:, 0] - pred[:, :-1, -1]  # across each boundary
            step_true = test_y[:, 1:, 0] - test_y[:, :-1, -1]
            rows.append(
                {
                    "name": v.name,
                    "mse_mean": float(mse_first.mean()),
                    "mse_std": float(mse_first.std()),
                    "mse_median": float(np.median(mse_first)),
                    "mse_p95": float(np.percentile(mse_first, 95)),
                    "share_mse_above_0.01": float(np.mean(mse_first > 0.01)),
                    "mse_three_chunks_mean": float(mse_all.mean()),
                    "mse_three_chunks_std": float(mse_all.std()),
                    "tokens_per_sequence": v.tokens_per_sequence,
                    "forward_passes": _forward_passes(v.model, ctx_t[:1]),
                    "boundary_jump": float(np.abs(step_pred - step_true).mean()),
                    "boundary_jump_max": float(np.abs(step_pred - step_true).max()),
                    "train_seconds": train_time,
                    "inference_ms_per_sequence": 1e3 * infer_time,
                    "paper_mse_mean": PAPER.get(v.name, (None, None))[0],
                    "paper_mse_std": PAPER.get(v.name, (None, None))[1],
                }
            )
    result = {"settings": asdict(s), "rows": rows}
    write_json_atomic(out / "results.json", result)
    np.savez_compressed(
        out / "predictions.npz",
        context=test_ctx,
        targets=test_y,
        **{v.name.replace(" ", "_").replace("(", "").replace(")", ""): predictions[v.name] for v in variants},
    )
    _print(console, rows)
    _plot(out / "toy.png", predictions, test_ctx, test_y, s)
    console.print(f"Wrote {out / 'results.json'}, {out / 'predictions.npz'} and {out / 'toy.png'}")
    return result


def _print(console: Console, rows: list[dict]) -> None:
    table = Table(title="Toy task (§5.1): MSE on the test sequences' first chunk, mean ± std")
    for col in (
        "tokenizer",
        "MSE (ours)",
        "median",
        "MSE (paper)",
        "3-chunk MSE",
        "tokens",
        "passes",
        "jump",
        "train s",
    ):
        table.add_column(col, justify="right")
    for r in rows:
        paper = "-" if r["paper_mse_mean"] is None else f"{r['paper_mse_mean']:.4f} ± {r['paper_mse_std']:.4f}"
        table.add_row(
            r["name"],
            f"{r['mse_mean']:.4f} ± {r['mse_std']:.4f}",
            f"{r['mse_median']:.2e}",
            paper,
            f"{r['mse_three_chunks_mean']:.4f}",
            str(r["tokens_per_sequence"]),
            str(r["forward_passes"]),
            f"{r['boundary_jump']:.4f}",
            f"{r['train_seconds']:.0f}",
        )
    console.print(table)


def _plot(path: Path, predictions: dict, context: np.ndarray, targets: np.ndarray, s: ToySettings) -> None:
    plt = pyplot("the toy figure")
    names = ["BEAST", "Binning+AC", "Binning"]
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.2), sharey=True, constrained_layout=True)
    u = np.concatenate([[0.0], np.arange(1, s.num_chunks * s.seq_len + 1) / s.seq_len])
    u_ctx = np.arange(2 * s.num_chunks + 1) / 2
    for ax, name in zip(axes, names, strict=True):
        for i, color in zip(range(2), ("tab:blue", "tab:green"), strict=False):
            gt = np.concatenate([context[i, :1], targets[i].reshape(-1)])
            pred = predictions[name][i].reshape(-1)
            ax.plot(u, gt, color="tab:orange", lw=3, alpha=0.6, label="ground truth" if i == 0 else None)
            ax.plot(u[1:], pred, color=color, lw=1.2, label=f"{name}, sequence {i + 1}")
            ax.plot(u_ctx, context[i], "o", color="red", ms=5, label="context points" if i == 0 else None)
        for k in range(1, s.num_chunks):
            ax.axvline(k, color="gray", ls=":", lw=1)
        ax.set_title(name)
        ax.set_xlabel("time [s]")
        ax.legend(fontsize=8)
    axes[0].set_ylabel("action")
    fig.suptitle("Toy task: three consecutive chunks predicted by the same transformer with each tokenizer")
    fig.savefig(path, dpi=90)
    plt.close(fig)
