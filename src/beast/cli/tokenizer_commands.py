"""``beast demo``, ``compare``, ``toy``, ``suggest-n`` and ``beast tokenizer fit | info``: the tokenizer's commands."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

import beast
from beast._io import check_output_apart, output_folder, write_json_atomic
from beast.cli._app import (
    KEY_VALUE_SETTINGS,
    Overwrite,
    PrintConfig,
    app,
    command_params,
    console,
    fields_command,
    parse_key_values,
    print_config,
    tokenizer_sections,
)


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="Folder for demo.png and demo.json.")] = Path("outputs/demo"),
    num_basis: Annotated[int, typer.Option(help="Control points per DoF for the plots.")] = 10,
    seed: Annotated[int, typer.Option(help="Seed of the data and the simulated token noise.")] = 0,
    overwrite: Overwrite = False,
    show: PrintConfig = False,
) -> None:
    """Fit BEAST on built-in smooth chunks; print tokens and errors; plot continuity."""
    if show:
        print_config(command_params(locals()))
        return
    from beast.experiments.demo import DemoSettings, run_demo

    settings = DemoSettings(num_basis=num_basis, seed=seed)
    with output_folder(out, overwrite=overwrite, name="--out") as folder:
        run_demo(folder, settings, console)


def _compare_fields() -> list[tuple[str, dict[str, type], Any]]:
    from beast.experiments.compare import CompareSettings

    return [(" compare.* (or bare):", {"compare": CompareSettings}, None), *tokenizer_sections("{name}")]


@app.command(context_settings=KEY_VALUE_SETTINGS, cls=fields_command(_compare_fields))
def compare(
    ctx: typer.Context,
    data: Annotated[
        Path | None,
        typer.Option(
            help="Episodes: .npy/.npz (episodes, steps, D) or one array per episode, HDF5 (ACT's or robomimic's "
            "layout: robomimic, robosuite, LIBERO), a LeRobot v3 folder, or a folder of HDF5 files."
        ),
    ] = None,
    key: Annotated[str | None, typer.Option(help="Array name inside an .npz file.")] = None,
    seq_len: Annotated[int, typer.Option(help="Steps per chunk T.")] = 50,
    num_basis: Annotated[list[int] | None, typer.Option(help="BEAST control points per DoF (repeatable).")] = None,
    degree: Annotated[int, typer.Option(help="BEAST's B-spline degree.")] = 4,
    bounds_margin: Annotated[float, typer.Option(help="BEAST's control-point range margin (BeastConfig).")] = 0.1,
    integrate: Annotated[
        bool | None,
        typer.Option(
            "--integrate/--no-integrate",
            help="Also BEAST fitting the running sum of the actions (BeastConfig.integrate) [with delta actions].",
        ),
    ] = None,
    stride: Annotated[int, typer.Option(help="Steps between sliding windows.")] = 5,
    gripper_dims: Annotated[
        list[int] | None, typer.Option("--gripper-dim", help="A binary gripper DoF (repeatable).")
    ] = None,
    episodes: Annotated[int, typer.Option(help="Built-in data: number of episodes.")] = 64,
    steps: Annotated[int, typer.Option(help="Built-in data: steps per episode.")] = 400,
    timing_repeats: Annotated[int, typer.Option(help="Interleaved rounds per timing.")] = 15,
    action_kind: Annotated[
        str | None,
        typer.Option(
            help="absolute or delta (displacements per step: adds the integrated error) [the data's declared "
            "action space; absolute if it declares none]."
        ),
    ] = None,
    tokenizers: Annotated[
        list[str] | None,
        typer.Option("--tokenizer", help="A registered tokenizer beside BEAST (repeatable) [every registered one]."),
    ] = None,
    out: Annotated[Path, typer.Option(help="Folder for compare.md, compare.json and compare.png.")] = Path(
        "outputs/compare"
    ),
    overwrite: Overwrite = False,
    show: PrintConfig = False,
) -> None:
    """Compare BEAST with every registered tokenizer (Binning+AC, FAST, ...) on the same episodes.

    Tokens, error, continuity, speed and robustness, side by side. Extra KEY=VALUE arguments set a
    field of the settings (stride=3, test_fraction=0.3) or a compared tokenizer's own setting
    (fast.scale=5, binning.vocab_size=64, beast.gripper_encoding=segments): the settings a policy's
    policy.tokenizer.<setting> takes.
    """
    import numpy as np

    from beast.data import load_episodes
    from beast.experiments.compare import CompareSettings, compared_tokenizers, default_episodes, run_compare
    from beast.tokenizer_registry import TOKENIZERS

    sections: dict[str, Any] = {"compare": CompareSettings}
    sections |= {n: (lambda key, n=n: TOKENIZERS[n].setting_type(key, n)) for n in TOKENIZERS}
    given = parse_key_values(ctx.args, sections, default="compare", command="compare")
    if action_kind not in (None, "absolute", "delta"):
        raise ValueError(f"`--action-kind` expected 'absolute' or 'delta', got {action_kind!r}")
    if episodes < 1 or steps < 2:
        raise ValueError(f"`--episodes` and `--steps` expected >= 1 and >= 2, got {episodes}, {steps}")
    if data is None:
        eps, name = default_episodes(episodes, steps), f"built-in synthetic episodes ({episodes} x {steps} x 7)"
        declared = None
    else:
        eps, name = load_episodes(data, key), str(data)
        declared = declared_action_space(data)
    declared_grip = declared.gripper_dims if declared else ()
    grip = tuple(gripper_dims) if gripper_dims else binary_dims(np.concatenate(eps), declared_grip)
    kind = action_kind or (declared.kind if declared else "absolute")
    settings = CompareSettings(
        seq_len=seq_len,
        num_basis=num_basis or [5, 10, 15],
        degree=degree,
        bounds_margin=bounds_margin,
        integrate=integrate,
        tokenizers=tokenizers,
        stride=stride,
        gripper_dims=grip,
        action_kind=kind,
        timing_repeats=timing_repeats,
    )
    fields = dict(given.pop("compare", {}))
    beast_rows = {k: given["beast"].pop(k) for k in ("degree", "gripper_dims", "bounds_margin", "integrate")
                  if k in given.get("beast", {})}  # BEAST's rows take these as the command's own options  # fmt: skip
    if "num_basis" in given.get("beast", {}):
        beast_rows["num_basis"] = [given["beast"].pop("num_basis")]
    tokenizer_settings = {name: {**settings.tokenizer_settings.get(name, {}), **values}
                          for name, values in given.items() if values}  # fmt: skip
    settings = CompareSettings.from_dict({**settings.to_dict(), **beast_rows, **fields,
                                          "tokenizer_settings": tokenizer_settings})  # fmt: skip
    compared_tokenizers(settings)  # an unknown name: one error listing the registered ones
    if show:
        print_config({"data": None if data is None else str(data), "out": str(out), "settings": settings})
        return
    if declared is not None:
        console.print(f"{data} declares {declared.kind} actions with gripper DoFs {list(declared.gripper_dims)}; "
                      f"measuring {kind} actions with gripper DoFs {list(grip)}")  # fmt: skip
    check_output_apart(out, {"--data": data}, name="--out")
    with output_folder(out, overwrite=overwrite, name="--out") as folder:
        run_compare(eps, folder, settings, data_name=name, console=console)


@app.command()
def toy(
    quick: Annotated[bool, typer.Option(help="Small run (the test suite's): 400 chunks, 150 steps per model.")] = False,
    seed: Annotated[int, typer.Option(help="Seed of data, initialisation and batches.")] = 0,
    out: Annotated[Path, typer.Option(help="Folder for results.json and toy.png.")] = Path("outputs/toy"),
    steps: Annotated[int | None, typer.Option(help="Training steps per model [8000].")] = None,
    num_train: Annotated[int | None, typer.Option(help="Training chunks [2000].")] = None,
    num_test: Annotated[int | None, typer.Option(help="Three-chunk test sequences [200].")] = None,
    num_basis: Annotated[int | None, typer.Option(help="BEAST control points [5].")] = None,
    batch_size: Annotated[int | None, typer.Option(help="Batch size [32].")] = None,
    lr: Annotated[float | None, typer.Option(help="Peak AdamW learning rate [1e-3].")] = None,
    d_model: Annotated[int | None, typer.Option(help="Transformer width [64].")] = None,
    n_layer: Annotated[int | None, typer.Option(help="Transformer blocks [4].")] = None,
    n_head: Annotated[int | None, typer.Option(help="Attention heads [4].")] = None,
    dropout: Annotated[float | None, typer.Option(help="Dropout [0].")] = None,
    threads: Annotated[int | None, typer.Option(help="torch CPU threads [2].")] = None,
    overwrite: Overwrite = False,
    show: PrintConfig = False,
) -> None:
    """The paper's toy task (§5.1): BEAST, BEAST (PD), Binning+AC and Binning with one transformer."""
    if show:
        print_config(command_params(locals()))
        return
    from dataclasses import replace

    from beast.experiments.toy import ToySettings, run_toy

    settings = ToySettings.quick(seed) if quick else ToySettings(seed=seed)
    given = dict(
        steps=steps,
        num_train=num_train,
        num_test=num_test,
        num_basis=num_basis,
        batch_size=batch_size,
        lr=lr,
        d_model=d_model,
        n_layer=n_layer,
        n_head=n_head,
        dropout=dropout,
        threads=threads,
    )
    settings = replace(settings, **{k: v for k, v in given.items() if v is not None})
    with output_folder(out, overwrite=overwrite, name="--out") as folder:
        run_toy(folder, settings, console)


@app.command("suggest-n")
def suggest_n(
    data: Annotated[
        Path,
        typer.Argument(
            help=".npy (or .npz) of raw actions, shape (B, T, D) or (S, D); or demonstrations (HDF5, a LeRobot v3 "
            "folder): windows of --seq-len steps inside each episode."
        ),
    ],
    seq_len: Annotated[int | None, typer.Option(help="Steps per chunk; required for (S, D) data.")] = None,
    degree: Annotated[int, typer.Option(help="B-spline degree.")] = 4,
    threshold: Annotated[
        float | None, typer.Option(help="MSE bound in normalised units [1e-2 per step; 1e-4 integrated].")
    ] = None,
    metric: Annotated[
        str, typer.Option(help="per_step, or integrated (delta actions: the drift of the reached position).")
    ] = "per_step",
    integrate: Annotated[
        bool, typer.Option(help="Fit the running sum of the actions (BeastConfig.integrate).")
    ] = False,
    gripper_dims: Annotated[
        list[int] | None, typer.Option("--gripper-dim", help="A binary gripper DoF (repeatable).")
    ] = None,
    key: Annotated[str | None, typer.Option(help="Array name inside an .npz file.")] = None,
    show: PrintConfig = False,
) -> None:
    """Smallest number of control points with reconstruction MSE under the threshold (paper appendix)."""
    if show:
        print_config(command_params(locals()))
        return
    from beast.data.episodes import load_array

    if data.is_dir() or data.suffix.lower() in (".h5", ".hdf5"):
        actions = _episode_windows(data, seq_len)
    else:
        actions = load_array(data, key)
    if metric not in ("per_step", "integrated"):
        raise ValueError(f"`--metric` expected 'per_step' or 'integrated', got {metric!r}")
    options = {"integrate": True} if integrate else {}
    n, mse = beast.suggest_num_basis(actions, seq_len, degree=degree, threshold=threshold, metric=metric,
                                     gripper_dims=tuple(gripper_dims or ()), **options)  # fmt: skip
    shown = threshold if threshold is not None else (1e-2 if metric == "per_step" else 1e-4)
    table = Table(title=f"Reconstruction {metric.replace('_', '-')} MSE (normalised units) per N, threshold {shown:g}")
    table.add_column("N", justify="right")
    table.add_column("MSE", justify="right")
    for k, v in mse.items():
        table.add_row(str(k), f"{v:.3g}", style="bold green" if k == n else None)
    console.print(table)
    console.print(f"suggested num_basis: [bold]{n}[/bold]")


tokenizer_app = typer.Typer(
    help="BEAST tokenizers as Hugging Face processors (AutoProcessor): fit one on demonstrations, inspect one.",
    no_args_is_help=True,
)
app.add_typer(tokenizer_app, name="tokenizer")


@tokenizer_app.command("fit")
def tokenizer_fit(
    data: Annotated[
        Path,
        typer.Argument(
            help="Demonstrations (HDF5 in ACT's or robomimic's layout, a LeRobot v3 folder) or .npy/.npz actions "
            "(B, T, D) or (S, D)."
        ),
    ],
    out: Annotated[Path, typer.Option(help="Folder for the processor (AutoProcessor-loadable).")],
    seq_len: Annotated[int | None, typer.Option(help="Steps per chunk T (required but for (B, T, D) arrays).")] = None,
    num_basis: Annotated[str, typer.Option(help="Control points per DoF N, or auto (beast suggest-n's pick).")] = "10",
    degree: Annotated[int, typer.Option(help="B-spline degree.")] = 4,
    gripper_dims: Annotated[
        list[int] | None,
        typer.Option("--gripper-dim", help="A binary gripper DoF (repeatable) [the data's declared two-valued ones]."),
    ] = None,
    action_kind: Annotated[
        str | None,
        typer.Option(help="absolute or delta (adds the integrated error) [the data's declared kind, else absolute]."),
    ] = None,
    integrate: Annotated[
        bool, typer.Option(help="Fit the running sum of the actions, for delta actions (BeastConfig.integrate).")
    ] = False,
    bounds_margin: Annotated[
        float, typer.Option(help="Widen each control point's fitted range by this fraction a side (BeastConfig).")
    ] = 0.1,
    compare: Annotated[
        bool, typer.Option(help="Measure it and FAST on held-out episodes (the last 20%) side by side.")
    ] = True,
    push_to_hub: Annotated[str | None, typer.Option(help="Also upload it to this Hub repo (org/name).")] = None,
    private: Annotated[bool, typer.Option(help="With --push-to-hub: a private repo.")] = False,
    key: Annotated[str | None, typer.Option(help="Array name inside an .npz file.")] = None,
    overwrite: Overwrite = False,
    show: PrintConfig = False,
) -> None:
    """Fit a BEAST tokenizer on data; print its error beside FAST's on held-out episodes; write a processor folder."""
    if show:
        print_config(command_params(locals()))
        return
    import numpy as np

    from beast.data.episodes import load_array
    from beast.experiments.compare import nan_to_none
    from beast.processing import BeastProcessor

    check_output_apart(out, {"DATA": data}, name="--out")
    if seq_len is not None and seq_len < 1:
        raise ValueError(f"`--seq-len` expected the chunk length, an int >= 1, got {seq_len}")
    if action_kind not in (None, "absolute", "delta"):
        raise ValueError(f"`--action-kind` expected 'absolute' or 'delta', got {action_kind!r}")
    if data.is_dir() or data.suffix.lower() in (".h5", ".hdf5"):
        by_episode = _windows_by_episode(data, seq_len)
        chunks = np.concatenate(by_episode)
    else:
        chunks = _action_array(load_array(data, key), data, seq_len)
        by_episode = [chunks]
    declared = declared_action_space(data)
    T, D = chunks.shape[1], chunks.shape[2]
    if gripper_dims:
        grip = tuple(gripper_dims)
    else:
        grip = binary_dims(chunks, declared.gripper_dims if declared else ())
    for d in grip:
        if not -D <= d < D:
            raise ValueError(f"`--gripper-dim` expected a DoF of the data's {D}, got {d}")
    kind = action_kind or (declared.kind if declared else "absolute")
    if num_basis == "auto":  # with --integrate: the running-sum tokenizer, judged by the drift it leaves
        options = {"integrate": True, "metric": "integrated"} if integrate else {}
        n, table = beast.suggest_num_basis(chunks, degree=degree, gripper_dims=grip, **options)
        label = "integrated (drift)" if integrate else "reconstruction"
        console.print(f"{label} MSE per N: " + ", ".join(f"{k}: {v:.3g}" for k, v in table.items()))
    elif num_basis.isdigit():
        n = int(num_basis)
    else:
        raise ValueError(f"`--num-basis` expected an int or 'auto', got {num_basis!r}")
    tok = beast.BeastTokenizer(
        D, T, n, degree=degree, gripper_dims=grip, integrate=integrate, bounds_margin=bounds_margin
    ).fit(chunks)
    decoded = tok.decode(tok.encode(chunks))
    mse = float(np.mean((tok.normalizer.normalize(decoded) - tok.normalizer.normalize(chunks)) ** 2))
    report = {"data": str(data), "chunks": len(chunks), "mse": mse, "seq_len": T, "action_dim": D, "num_basis": n,
              "degree": degree, "integrate": integrate, "bounds_margin": bounds_margin,
              "gripper_dims": list(tok.gripper_dims),
              "action_kind": kind}  # fmt: skip
    if compare:
        report["heldout"] = _heldout_report(tok, by_episode, kind, grip)
    with output_folder(out, overwrite=overwrite, name="--out") as folder:
        BeastProcessor(tok).save_pretrained(folder)
        write_json_atomic(folder / "fit_report.json", nan_to_none(report))
        from beast.hub import tokenizer_card

        (folder / "README.md").write_text(tokenizer_card(tok, report))
    console.print(f"fitted BEAST (T {T}, D {D}, N {n}, {tok.num_tokens} tokens per chunk, {kind} actions, grippers "
                  f"{list(tok.gripper_dims) or 'none'}) on {len(chunks)} chunks of {data}: reconstruction MSE "
                  f"{mse:.3g} (normalised units); wrote {out}")  # fmt: skip
    if push_to_hub:
        url = tok.push_to_hub(push_to_hub, private=private, fit_report=report)
        console.print(f"pushed to {url}")


def binary_dims(chunks: Any, candidates: tuple[int, ...]) -> tuple[int, ...]:
    """The ``candidates`` DoFs of (B, T, D) ``chunks`` that take at most two values (binary grippers)."""
    import numpy as np

    flat = chunks.reshape(-1, chunks.shape[-1])
    return tuple(int(d) for d in candidates if d < flat.shape[1] and len(np.unique(flat[:, d])) <= 2)


def _heldout_report(tok: Any, by_episode: list[Any], kind: str, grip: tuple[int, ...]) -> dict[str, Any]:
    """BEAST refitted on the first 80 % of the episodes and FAST beside it, on the last 20 %; printed as a table."""
    import numpy as np

    from beast.experiments.compare import heldout_errors

    if len(by_episode) >= 2:
        n_test = max(1, round(0.2 * len(by_episode)))
        train, test, split = np.concatenate(by_episode[:-n_test]), np.concatenate(by_episode[-n_test:]), "episodes"
        held = f"the last {n_test} of {len(by_episode)} episodes"
    else:  # one array of chunks: its last 20 %
        chunks = by_episode[0]
        cut = max(1, int(0.8 * len(chunks)))
        train, test, split = chunks[:cut], chunks[cut:], "chunks"
        held = f"the last {len(chunks) - cut} of {len(chunks)} chunks"
    if len(test) == 0:
        return {"skipped": "too few chunks to hold any out"}
    rows = heldout_errors(beast.BeastTokenizer.from_config(tok.config).fit(train), train, test, kind=kind,
                          gripper_dims=grip)  # fmt: skip
    table = Table(title=f"Held out ({held}; fitted on the rest), normalised units")
    for name in ("tokenizer", "tokens / chunk", "per-step MSE", *(["integrated MSE"] if kind == "delta" else []),
                 "jerk / true", "decode failures"):  # fmt: skip
        table.add_column(name, justify="right")
    for r in rows:
        cells = [r["name"], f"{r['tokens_mean']:.1f}", f"{r['mse']:.2e}"]
        cells += [f"{r['integrated_mse']:.2e}"] if kind == "delta" else []
        table.add_row(*cells, f"{r['jerk_ratio']:.2f}", f"{r['decode_failures']:.1%}")
    console.print(table)
    if kind == "delta":
        console.print("integrated MSE: of the running sum of the decoded deltas over a chunk, divided by T (the "
                      "drift of the reached position; see docs/tokenizer.md)")  # fmt: skip
    return {"split": split, "held_out": held, "rows": rows}


@tokenizer_app.command("info")
def tokenizer_info(
    source: Annotated[str, typer.Argument(help="A folder written by `beast tokenizer fit`, or a Hub repo id.")],
    revision: Annotated[str | None, typer.Option(help="Hub revision (branch, tag or commit).")] = None,
    show: PrintConfig = False,
) -> None:
    """What a tokenizer folder or Hub repo holds: settings, what it was fitted on, whether AutoProcessor loads it."""
    if show:
        print_config(command_params(locals()))
        return
    import beast.processing
    from beast.hub import check_processor_files, resolve_folder
    from beast.policies.run_folder import read_json_file

    folder = resolve_folder(source, revision=revision)
    tok = beast.BeastTokenizer.from_pretrained(folder)
    c = tok.config
    console.print(f"{source}: BEAST tokenizer, T {c.seq_len}, D {c.action_dim}, N {c.num_basis} "
                  f"({tok.num_tokens} tokens per chunk), degree {c.degree}, {c.vocab_size} bins, grippers "
                  f"{list(c.gripper_dims) or 'none'}, bounds {c.bounds}, fitted {tok.is_fitted}")  # fmt: skip
    report = folder / "fit_report.json"
    if report.is_file():
        r = read_json_file(report, "a fit report (JSON object)")
        mse = r.get("mse")
        mse = f"{mse:.3g}" if isinstance(mse, (int, float)) and not isinstance(mse, bool) else "unknown"
        console.print(f"fitted on {r.get('data')}: {r.get('chunks')} chunks, reconstruction MSE {mse}")
    # What AutoProcessor would build, built the same way (its remote module only imports beast.processing):
    # a damaged processor_config.json or processing_beast.py is one error naming the file.
    processor = check_processor_files(folder)
    if processor is None:
        console.print("no processor_config.json: load it with BeastTokenizer.from_pretrained")
        return
    getattr(beast.processing, processor).from_pretrained(folder)
    console.print("AutoProcessor.from_pretrained(..., trust_remote_code=True) loads it")


def declared_action_space(data: Path) -> Any:
    """The action space demonstrations declare (HDF5, LeRobot v3), or ``None`` for arrays and undeclared data."""
    import warnings

    from beast.action_space import MissingActionSpaceWarning
    from beast.data import read_action_space

    if not (data.is_dir() or data.suffix.lower() in (".h5", ".hdf5")):
        return None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MissingActionSpaceWarning)
        space = read_action_space(data)
    return None if any(issubclass(w.category, MissingActionSpaceWarning) for w in caught) else space


def _action_array(array: Any, path: Path, seq_len: int | None) -> Any:
    """(B, T, D) float64 chunks from an array file's (B, T, D) chunks or (S, D) consecutive actions, or one error."""
    import numpy as np

    from beast.data.episodes import sliding_chunks

    if array.dtype.kind not in "iufb":
        raise ValueError(f"{path}: expected an array of numbers (actions), got dtype {array.dtype}")
    if array.ndim not in (2, 3) or 0 in array.shape:
        hint = "; one DoF over time is (S, 1): save a.reshape(-1, 1)" if array.ndim == 1 else ""
        raise ValueError(f"{path}: expected actions (B, T, D) or (S, D), got shape {array.shape}{hint}")
    x = np.asarray(array, dtype=np.float64)
    if not np.isfinite(x).all():
        bad = ~np.isfinite(x)
        raise ValueError(f"{path}: expected finite actions, got {int(bad.sum())} NaN or inf "
                         f"(first at index {tuple(int(i) for i in np.argwhere(bad)[0])})")  # fmt: skip
    if x.ndim == 3:
        if seq_len is not None and seq_len != x.shape[1]:
            raise ValueError(f"`--seq-len` {seq_len} does not apply to {path}: it holds chunks of {x.shape[1]} steps "
                             f"{x.shape}; leave --seq-len out, or save consecutive actions (S, D)")  # fmt: skip
        return x
    if seq_len is None:
        raise ValueError(f"`--seq-len` expected the chunk length for the consecutive actions {x.shape} of {path}")
    if len(x) < seq_len:
        raise ValueError(f"`--seq-len` expected at most the {len(x)} actions of {path}, got {seq_len}")
    return sliding_chunks([x], seq_len, stride=max(1, seq_len // 10))


def _episode_windows(data: Path, seq_len: int | None) -> Any:
    """(B, T, D) windows of ``seq_len`` actions inside each demonstration, a start every ``T // 10`` steps."""
    import numpy as np

    return np.concatenate(_windows_by_episode(data, seq_len))


def _windows_by_episode(data: Path, seq_len: int | None) -> list[Any]:
    """Per demonstration (that has ``seq_len`` steps), its (W, T, D) windows, a start every ``T // 10`` steps."""
    from beast.data import load_episodes, sliding_chunks

    if seq_len is None or seq_len < 1:
        raise ValueError(f"`--seq-len` expected the chunk length (an int >= 1) for demonstrations, got {seq_len}")
    episodes = load_episodes(data)
    stride = max(1, seq_len // 10)
    windows = [sliding_chunks([ep], seq_len, stride) for ep in episodes if len(ep) >= seq_len]
    if not windows:
        longest = max(len(ep) for ep in episodes)
        raise ValueError(f"`--seq-len` expected at most the longest episode of {data} ({longest} steps), got {seq_len}")
    total = sum(len(w) for w in windows)
    console.print(f"{total} windows of {seq_len} steps from {len(episodes)} episodes (a start every {stride})")
    return windows
