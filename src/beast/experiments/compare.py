"""``beast compare``: BEAST against binning and FAST on the same episodes, side by side.

Protocol
--------
* Episodes are split by episode: the last 20% (at least one) are held out. Every tokenizer is
  fitted on chunks cut from the training episodes with a sliding window and measured on the
  held-out ones, all in normalised units of one shared quantile normaliser (1st/99th
  percentiles of the training actions map to -1 and +1).
* Reconstruction: every held-out window, encoded and decoded.
* Episodes back to back: each held-out episode is cut into consecutive chunks (steps
  ``1..T``, ``T+1..2T``, ...; step 0 is the action executed before the first chunk), each chunk
  is encoded and decoded, and the decoded chunks are laid end to end. The *jump* at a boundary
  is how far the decoded step across it differs from the true step (mean and max over
  boundaries and DoFs). BEAST runs with and without ``init_action``: encoded from the true
  action before the chunk, as in training, and decoded from the previously *decoded* action,
  as on a robot. Smoothness is the mean squared jerk (third difference) of the decoded
  episodes over that of the ground truth.
* Errors that matter per action space (:func:`chunk_errors`), per DoF and overall, in normalised
  and raw units: the per-step error; for delta actions (end-effector displacements per step,
  as teleoperation records them) the *integrated* error, that of the running sum of the decoded
  deltas over the chunk divided by ``T`` (the drift of the position the robot reaches, which
  smoothing jitter away hardly moves); the jerk of the decoded chunks over that of the true
  ones; for gripper DoFs, chunks decoded with the wrong number of open/close switches and the
  timing error of the switches they place right.
* Speed: encode and decode time per chunk at batch 1 and 256, all in the same run.
* Robustness: one token of each held-out encoding is replaced by a random id in the vocabulary;
  the fraction of chunks that no longer decode, and the error of those that do.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from rich.console import Console

from beast._config import ConfigMixin, bounded
from beast._io import write_json_atomic
from beast._plotting import pyplot
from beast.data import sliding_chunks, synthetic_episodes
from beast.experiments.compare_report import markdown_report, plot_dofs, print_summary
from beast.experiments.timing import median_seconds
from beast.normalization import RangeNormalizer
from beast.tokenizer import BeastTokenizer
from beast.tokenizer_registry import TOKENIZERS, tokenizer_spec

__all__ = ["CompareSettings", "chunk_errors", "heldout_errors", "nan_to_none", "run_compare"]


@dataclass
class CompareSettings(ConfigMixin):
    """Args:
    seq_len: steps per chunk ``T``.
    num_basis: BEAST control points per DoF to compare (one row each, with and without init_action).
    degree: BEAST's B-spline degree.
    bounds_margin: BEAST's control-point range margin (:class:`~beast.BeastConfig`).
    integrate: also a row per ``num_basis`` of BEAST fitting the running sum of the actions
        (``BeastConfig.integrate``); ``None``: for delta actions.
    tokenizers: the other registered tokenizers to compare (:mod:`beast.tokenizer_registry`; default
        every registered one but BEAST: ``binning``, ``fast`` and any registered since), one row each
        (and one with ``init_action`` for those that take it).
    stride: steps between consecutive sliding windows.
    gripper_dims: binary gripper DoFs (BEAST's switch encoding; the baselines treat them as any DoF).
    action_kind: ``"absolute"`` (positions) or ``"delta"`` (displacements per step: the integrated
        error is measured too); the command line takes it from the data's declared action space.
    tokenizer_settings: each compared tokenizer's own settings by its name, over its defaults
        (``{"fast": {"scale": 5.0}, "binning": {"vocab_size": 64}}``; FAST's are the paper's scale 10
        and 1024 BPE tokens): the fields of its config class but ``action_dim`` and ``seq_len``, as
        ``policy.tokenizer.<setting>`` sets them for a policy. ``beast compare fast.scale=5``.
    test_fraction: share of the episodes held out.
    timing_repeats: interleaved rounds per timing.
    seed: seed of the token substitutions.
    """

    seq_len: int = bounded(50, ge=2)
    num_basis: list[int] = field(default_factory=lambda: [5, 10, 15])
    degree: int = bounded(4, ge=0)
    bounds_margin: float = bounded(0.1, ge=0)
    integrate: bool | None = None
    tokenizers: list[str] | None = None
    stride: int = bounded(5, ge=1)
    gripper_dims: tuple[int, ...] = ()
    action_kind: Literal["absolute", "delta"] = "absolute"
    tokenizer_settings: dict[str, dict[str, Any]] = field(default_factory=dict)
    test_fraction: float = bounded(0.2, gt=0, lt=1)
    timing_repeats: int = bounded(15, ge=1)
    seed: int = bounded(0, ge=0)


def _split(episodes: list[np.ndarray], fraction: float) -> tuple[list[np.ndarray], list[np.ndarray]]:
    if len(episodes) == 1:  # one long episode: hold out its end
        ep = episodes[0]
        cut = int(len(ep) * (1 - fraction))
        return [ep[:cut]], [ep[cut:]]
    n_test = max(1, round(len(episodes) * fraction))
    return episodes[:-n_test], episodes[-n_test:]


class _Row:
    """One compared tokenizer: how to encode and decode a batch, and chunk by chunk with continuity."""

    def __init__(self, name: str, tok: Any, use_init: bool = False, variable_length: bool = False) -> None:
        self.name, self.tok, self.use_init, self.variable_length = name, tok, use_init, variable_length

    def encode(self, chunks: np.ndarray, init: np.ndarray | None = None) -> Any:
        return self.tok.encode(chunks, init) if self.use_init else self.tok.encode(chunks)

    def decode(self, tokens: Any, init: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Decoded chunks (B, T, D) and a validity mask (B,)."""
        if self.variable_length:
            return self.tok.decode(tokens, on_error="mask")
        out = self.tok.decode(tokens, init) if self.use_init else self.tok.decode(tokens)
        return out, np.ones(len(out), dtype=bool)

    def substitute(self, tokens: Any, rng: np.random.Generator) -> Any:
        """A copy of the encodings with one random token of each replaced by a random id."""
        vocab = self.tok.vocab_size
        if isinstance(tokens, list):
            out = [t.copy() for t in tokens]
            for t in out:
                t[rng.integers(len(t))] = rng.integers(vocab)
            return out
        out = tokens.copy()
        rows = np.arange(len(out))
        out[rows, rng.integers(0, out.shape[1], len(out))] = rng.integers(0, vocab, len(out))
        return out


def _episode_back_to_back(row: _Row, episode: np.ndarray, T: int) -> np.ndarray:
    """Decoded episode (K*T, D) of consecutive chunks after step 0; NaN where a chunk fails."""
    K = (len(episode) - 1) // T
    chunks = episode[1 : 1 + K * T].reshape(K, T, -1)
    if not row.use_init:
        decoded, _ = row.decode(row.encode(chunks))
        return decoded.reshape(K * T, -1)
    # Encoded from the true previous action, decoded from the previous decoded (executed) one.
    tokens = row.encode(chunks, episode[np.arange(K) * T])
    out, last = [], episode[0]
    for k in range(K):
        decoded, _ = row.decode(tokens[k], last)
        out.append(decoded)
        last = decoded[-1]
    return np.concatenate(out)


def tokenizer_options(settings: CompareSettings, name: str) -> dict[str, Any]:
    """The checked settings of compared tokenizer ``name``: ``settings.tokenizer_settings[name]`` over its defaults."""
    return tokenizer_spec(name, "tokenizers").check_settings(settings.tokenizer_settings.get(name, {}), name)


def compared_tokenizers(settings: CompareSettings) -> list[str]:
    """The registered tokenizers ``beast compare`` puts beside BEAST: ``settings.tokenizers``, or all of them."""
    names = settings.tokenizers if settings.tokenizers is not None else [n for n in TOKENIZERS if n != "beast"]
    for name in names:
        tokenizer_spec(name, "tokenizers")
    for name in settings.tokenizer_settings:
        tokenizer_spec(name, "tokenizer_settings")
        if name != "beast" and name not in names:
            raise ValueError(f"`tokenizer_settings` has settings for {name!r}, which is not compared ({list(names)}); "
                             f"add it (--tokenizer {name}) or leave its settings out")  # fmt: skip
        tokenizer_options(settings, name)  # unknown or mistyped settings fail before any fit
    return list(names)


def _jerk(x: np.ndarray) -> float:
    return float(np.nanmean(np.diff(x, n=3, axis=0) ** 2))


def _switches(states: np.ndarray) -> list[np.ndarray]:
    """Per chunk, the steps (1..T-1) at which a boolean (B, T) signal changes."""
    changed = states[:, 1:] != states[:, :-1]
    return [np.flatnonzero(row) + 1 for row in changed]


def chunk_errors(
    true: np.ndarray,
    decoded: np.ndarray,
    normalizer: RangeNormalizer,
    *,
    kind: Literal["absolute", "delta"] = "absolute",
    gripper_dims: tuple[int, ...] = (),
) -> dict[str, Any]:
    """How far decoded chunks are from the true ones, in the measures that move a robot.

    Parameters
    ----------
    true, decoded : ndarray, shape (B, T, D)
        Raw actions (B >= 1 chunks of T steps).
    normalizer : RangeNormalizer
        The per-DoF scale of the normalised errors (fitted on training actions).
    kind : {"absolute", "delta"}
        ``"delta"``: actions are displacements per step, and the integrated error is measured.
    gripper_dims : tuple of int
        Binary gripper DoFs: switch counts and timing; left out of the integrated error.

    Returns
    -------
    dict
        ``mse`` / ``mse_raw``: per-step mean squared error, normalised / raw units;
        ``integrated_mse`` / ``integrated_mse_raw`` (delta only, else NaN): mean over steps
        ``t`` of the squared running sum ``sum_{s<=t} (decoded_s - true_s) / T`` over the
        non-gripper DoFs, i.e. the drift of the reached position in units of a chunk's mean
        step; ``jerk_ratio``: mean squared third difference of the decoded chunks over that of the
        true ones (1: as smooth as the data; below 1: smoother); ``gripper_switch_count_errors``:
        share of chunks whose decoded gripper switches differently often than the true one;
        ``gripper_switch_timing_steps``: mean absolute timing error (steps) of the switches of
        the other chunks (NaN without switches); ``per_dof``: each of these per DoF (lists of D).
    """
    true = np.asarray(true, dtype=np.float64)
    decoded = np.asarray(decoded, dtype=np.float64)
    if true.shape != decoded.shape or true.ndim != 3 or len(true) == 0:
        raise ValueError(f"`true` and `decoded` expected equal shapes (B>=1, T, D), got {true.shape}, {decoded.shape}")
    T, D = true.shape[1:]
    err = decoded - true
    norm_err = err / normalizer.scale
    joint = [d for d in range(D) if d not in gripper_dims]
    per = {
        "mse": np.mean(norm_err**2, axis=(0, 1)),
        "mse_raw": np.mean(err**2, axis=(0, 1)),
        "integrated_mse": np.full(D, np.nan),
        "integrated_mse_raw": np.full(D, np.nan),
        "jerk_ratio": np.full(D, np.nan),
    }
    if kind == "delta" and joint:
        for key, e in (("integrated_mse", norm_err), ("integrated_mse_raw", err)):
            drift = np.cumsum(e[..., joint], axis=1) / T
            per[key][joint] = np.mean(drift**2, axis=(0, 1))
    if T > 3:
        true_jerk = np.mean(np.diff(true, n=3, axis=1) ** 2, axis=(0, 1))
        dec_jerk = np.mean(np.diff(decoded, n=3, axis=1) ** 2, axis=(0, 1))
        per["jerk_ratio"] = np.where(true_jerk > 0, dec_jerk / np.where(true_jerk > 0, true_jerk, 1), np.nan)
    count_errors, timing = np.full(D, np.nan), np.full(D, np.nan)
    for d in gripper_dims:
        centre = normalizer.unnormalize(np.zeros(D))[d]
        t_sw, d_sw = _switches(true[..., d] > centre), _switches(decoded[..., d] > centre)
        same = [len(a) == len(b) for a, b in zip(t_sw, d_sw, strict=True)]
        count_errors[d] = 1 - float(np.mean(same))
        gaps = [np.abs(a - b) for a, b, ok in zip(t_sw, d_sw, same, strict=True) if ok and len(a)]
        timing[d] = float(np.mean(np.concatenate(gaps))) if gaps else np.nan
    per["gripper_switch_count_errors"], per["gripper_switch_timing_steps"] = count_errors, timing
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns: NaN
        out: dict[str, Any] = {
            "mse": float(np.mean(norm_err**2)),
            "mse_raw": float(np.mean(err**2)),
            "integrated_mse": float(np.nanmean(per["integrated_mse"])) if kind == "delta" and joint else float("nan"),
            "integrated_mse_raw": float(np.nanmean(per["integrated_mse_raw"]))
            if kind == "delta" and joint
            else float("nan"),
            "jerk_ratio": float(np.nanmean(per["jerk_ratio"])),
            "gripper_switch_count_errors": float(np.nanmean(count_errors)) if gripper_dims else float("nan"),
            "gripper_switch_timing_steps": float(np.nanmean(timing)) if gripper_dims else float("nan"),
        }
    out["per_dof"] = {k: [float(x) for x in v] for k, v in per.items()}
    return out


def run_compare(
    episodes: list[np.ndarray],
    out_dir: str | Path,
    settings: CompareSettings | None = None,
    *,
    data_name: str = "built-in synthetic episodes",
    console: Console | None = None,
) -> dict:
    """Fit and measure every tokenizer; write compare.md, compare.json, compare.png and compare_dofs.png."""
    s = settings or CompareSettings()
    console = console or Console()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    T = s.seq_len
    D = episodes[0].shape[1]
    train_eps, test_eps = _split(episodes, s.test_fraction)
    test_eps = [ep for ep in test_eps if len(ep) > T]
    if not test_eps:
        raise ValueError(f"no held-out episode is longer than seq_len = {T} steps")
    train = sliding_chunks(train_eps, T, s.stride)
    test = sliding_chunks(test_eps, T, s.stride)
    norm = RangeNormalizer.fit(np.concatenate(train_eps), 0.01, 0.99)
    console.print(
        f"{data_name}: {len(train_eps)} training / {len(test_eps)} held-out episodes, "
        f"{len(train)} / {len(test)} chunks of {T} x {D}"
    )

    rows: list[_Row] = []
    with console.status("fitting tokenizers"):
        integrate = s.action_kind == "delta" if s.integrate is None else s.integrate
        extra = {k: v for k, v in s.tokenizer_settings.get("beast", {}).items() if k not in ("num_basis", "integrate")}
        for n in s.num_basis:
            kw = {**extra, "degree": s.degree, "gripper_dims": s.gripper_dims, "bounds_margin": s.bounds_margin}
            tok = BeastTokenizer(D, T, n, **kw).fit(train)
            rows += [_Row(f"BEAST N={n}", tok), _Row(f"BEAST N={n} + init_action", tok, use_init=True)]
            if integrate:
                tok = BeastTokenizer(D, T, n, integrate=True, **kw)
                rows.append(_Row(f"BEAST N={n} running sum", tok.fit(train)))
        for name in compared_tokenizers(s):
            spec = tokenizer_spec(name, "tokenizers")
            tok = spec.make(D, T, tokenizer_options(s, name)).fit(train)
            rows.append(_Row(spec.display, tok, variable_length=spec.variable_length))
            if spec.continuity:
                rows.append(_Row(f"{spec.display} + init_action", tok, use_init=True))

    rng = np.random.default_rng(s.seed)
    batch256 = test[np.arange(256) % len(test)]
    results = []
    for row in rows:
        tokens = row.encode(test, test[:, 0] if row.use_init else None)
        lengths = row.tok.token_lengths(tokens)
        decoded, valid = row.decode(tokens, test[:, 0] if row.use_init else None)
        err = norm.normalize(decoded[valid]) - norm.normalize(test[valid])
        errors = chunk_errors(test[valid], decoded[valid], norm, kind=s.action_kind, gripper_dims=s.gripper_dims)
        flawed, flawed_valid = row.decode(row.substitute(tokens, rng), test[:, 0] if row.use_init else None)
        flawed_err = norm.normalize(flawed[flawed_valid]) - norm.normalize(test[flawed_valid])
        jumps, jerk_ratio = [], []
        for ep in test_eps:
            dec = norm.normalize(_episode_back_to_back(row, ep, T))
            gt = norm.normalize(ep[1 : 1 + len(dec)])
            boundary = np.arange(T, len(dec), T)
            jumps.append(np.abs((dec[boundary] - dec[boundary - 1]) - (gt[boundary] - gt[boundary - 1])))
            jerk_ratio.append(_jerk(dec) / _jerk(gt))
        jumps = np.concatenate(jumps) if jumps else np.zeros((0, D))
        results.append(
            {
                "name": row.name,
                "tokens_mean": float(lengths.mean()),
                "tokens_min": int(lengths.min()),
                "tokens_max": int(lengths.max()),
                "compression_vs_binning": T * D / float(lengths.mean()),
                "mse": float(np.mean(err**2)),
                "mse_raw": errors["mse_raw"],
                "integrated_mse": errors["integrated_mse"],
                "integrated_mse_raw": errors["integrated_mse_raw"],
                "chunk_jerk_ratio": errors["jerk_ratio"],
                "gripper_switch_count_errors": errors["gripper_switch_count_errors"],
                "gripper_switch_timing_steps": errors["gripper_switch_timing_steps"],
                "per_dof": errors["per_dof"],
                "max_abs_err": float(np.abs(err).max()),
                "decode_failures_clean": float(1 - valid.mean()),
                "jump_mean": float(np.nanmean(jumps)) if jumps.size else float("nan"),
                "jump_max": float(np.nanmax(jumps)) if jumps.size else float("nan"),
                "jerk_ratio": float(np.nanmean(jerk_ratio)),
                "substitution_failures": float(1 - flawed_valid.mean()),
                "substitution_mse": float(np.mean(flawed_err**2)) if flawed_valid.any() else float("nan"),
            }
        )

    # No spinner here: its refresh thread would compete with the timed calls.
    console.print("timing encode and decode ...")
    timing = _time_rows([r for r in rows if not r.use_init], test[:1], batch256, s.timing_repeats)
    for res in results:
        res.update(timing[res["name"].replace(" + init_action", "")])

    payload = {
        "data": data_name,
        "settings": asdict(s),
        "episodes": {"train": len(train_eps), "test": len(test_eps)},
        "chunks": {"train": len(train), "test": len(test)},
        "rows": results,
    }
    payload = json.loads(json.dumps(nan_to_none(payload)))  # plain JSON (NaN: null), as a reader of the file gets it
    write_json_atomic(out / "compare.json", payload)
    (out / "compare.md").write_text(markdown_report(payload))
    print_summary(console, results, s.action_kind)
    _plot(out / "compare.png", rows, test_eps[0], norm, T)
    plot_dofs(out / "compare_dofs.png", results, s.action_kind)
    console.print(f"Wrote {out / 'compare.md'}, {out / 'compare.json'}, {out / 'compare.png'} and compare_dofs.png")
    return payload


def heldout_errors(
    tokenizer: Any,
    train: np.ndarray,
    test: np.ndarray,
    *,
    kind: Literal["absolute", "delta"] = "absolute",
    gripper_dims: tuple[int, ...] = (),
    others: tuple[str, ...] = ("fast",),
    max_fit_chunks: int = 20000,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """A fitted tokenizer and other registered ones (fitted on ``train``) measured on held-out chunks.

    What ``beast tokenizer fit`` prints beside its own figures so that a user can judge them.

    Parameters
    ----------
    tokenizer : BeastTokenizer or any fixed-length registered tokenizer
        Fitted (on any data); measured as it is.
    train, test : ndarray, shape (B, T, D)
        Raw chunks to fit the others on (at most ``max_fit_chunks`` of them, evenly spaced) and to
        measure every tokenizer on.
    kind, gripper_dims
        As in :func:`chunk_errors` (the errors are normalised by quantiles of ``train``).
    others : tuple of str
        Registered tokenizers to put beside it, fitted with their defaults (FAST: scale 10,
        1024 BPE tokens).
    seed : int
        Seed of the token substitutions.

    Returns
    -------
    list of dict
        One per tokenizer: ``name``, ``tokens_mean``, ``decode_failures`` (share of held-out
        chunks that do not decode), ``substitution_failures`` (share that no longer decode
        after one token is replaced by a random id) and the overall numbers of
        :func:`chunk_errors`.
    """
    T, D = train.shape[1:]
    norm = RangeNormalizer.fit(train.reshape(-1, D), 0.01, 0.99)
    fit_on = train[np.linspace(0, len(train) - 1, min(len(train), max_fit_chunks)).astype(int)]
    name = getattr(tokenizer, "num_basis", None)
    label = "BEAST" if name is None else f"BEAST N={name}"
    label += " running sum" if getattr(getattr(tokenizer, "config", None), "integrate", False) else ""
    rows = [_Row(label, tokenizer)]
    for other in others:
        spec = tokenizer_spec(other, "others")
        tok = spec.make(D, T, spec.check_settings({}, other)).fit(fit_on)
        rows.append(_Row(spec.display, tok, variable_length=spec.variable_length))
    rng = np.random.default_rng(seed)
    out = []
    for row in rows:
        tokens = row.encode(test)
        decoded, valid = row.decode(tokens)
        if valid.any():
            errors = chunk_errors(test[valid], decoded[valid], norm, kind=kind, gripper_dims=gripper_dims)
        else:  # nothing decoded: no error to measure
            errors = dict.fromkeys(("mse", "mse_raw", "integrated_mse", "integrated_mse_raw", "jerk_ratio"), np.nan)
        _, still = row.decode(row.substitute(tokens, rng))
        out.append(
            {
                "name": row.name,
                "tokens_mean": float(row.tok.token_lengths(tokens).mean()),
                "decode_failures": float(1 - valid.mean()),
                "substitution_failures": float(1 - still.mean()),
                **{k: v for k, v in errors.items() if k != "per_dof"},
            }
        )
    return out


def nan_to_none(value: Any) -> Any:
    """``value`` with every NaN float replaced by ``None`` (JSON has no NaN: a measure that does not apply)."""
    if isinstance(value, float) and np.isnan(value):
        return None
    if isinstance(value, dict):
        return {k: nan_to_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [nan_to_none(v) for v in value]
    return value


def _time_rows(rows: list[_Row], one: np.ndarray, many: np.ndarray, repeats: int) -> dict[str, dict[str, float]]:
    """Microseconds per chunk; batch 1 gets 10x the rounds (its calls are short and noisier).

    One timing block per tokenizer: FAST's Rust thread pool spins for a while after each call
    and, interleaved, would slow whatever runs next on a small machine.
    """
    timing: dict[str, dict[str, float]] = {row.name: {} for row in rows}
    for row in rows:
        for label, batch, rounds in (("1", one, 10 * repeats), ("256", many, repeats)):
            tokens = row.encode(batch)
            fns = {
                f"encode_us_b{label}": lambda row=row, batch=batch: row.encode(batch),
                f"decode_us_b{label}": lambda row=row, tokens=tokens: row.decode(tokens),
            }
            for metric, seconds in median_seconds(fns, rounds).items():
                timing[row.name][metric] = 1e6 * seconds / len(batch)
    return timing


def _plot(path: Path, rows: list[_Row], episode: np.ndarray, norm: RangeNormalizer, T: int) -> None:
    plt = pyplot("the comparison plot")
    shown = [r for r in rows if r.name.startswith("BEAST N=10") or not r.name.startswith("BEAST")]
    if not any(r.name.startswith("BEAST N=10") for r in rows):
        shown = rows[:2] + [r for r in rows if not r.name.startswith("BEAST")]
    boundary = T if len(episode) <= 2 * T + 1 else 2 * T
    window = slice(max(boundary - 10, 0), boundary + 10)
    steps = np.arange(1, len(episode))
    fig, axes = plt.subplots(2, len(shown), figsize=(4.2 * len(shown), 6.5), squeeze=False, constrained_layout=True)
    for i, row in enumerate(shown):
        dec = norm.normalize(_episode_back_to_back(row, episode, T))
        gt = norm.normalize(episode[1:])
        for j, d in enumerate((0, 1 % episode.shape[1])):
            ax = axes[j, i]
            ax.plot(steps[window], gt[window, d], "o", ms=3, color="tab:orange", label="ground truth")
            ax.plot(steps[: len(dec)][window], dec[window, d], ".-", color="tab:blue", lw=1.2, ms=4, label="decoded")
            ax.axvline(boundary + 0.5, color="gray", ls=":", lw=1)
            ax.set_title(f"{row.name}, DoF {d}", fontsize=9)
            ax.set_xlabel("step")
            if i == 0:
                ax.set_ylabel("normalised action")
            ax.legend(fontsize=7)
    fig.suptitle(f"One held-out episode decoded chunk by chunk (T = {T}), zoomed on a chunk boundary")
    fig.savefig(path, dpi=90)
    plt.close(fig)


def default_episodes(num_episodes: int = 64, num_steps: int = 400, action_dim: int = 7) -> list[np.ndarray]:
    """The built-in data: smooth 7-DoF episodes of 400 steps (ALOHA's length at 50 Hz)."""
    return synthetic_episodes(num_episodes, num_steps, action_dim, seed=0)
