"""The ``beast`` command line: thin commands over the Python API, behind one error boundary.

Every argument, input file and config is checked before the first output is written. A user
error (a bad value, a missing or corrupt file, a missing optional extra) ends the command with
one line ``error: ...`` on stderr and exit code 2, without a traceback; ``beast --debug ...`` or
``BEAST_DEBUG=1`` shows the traceback too. Any other exception is a bug and keeps its traceback.
Commands that write a folder of results refuse a non-empty one unless ``--overwrite``, and a
failed command leaves nothing at its target.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import traceback
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table
from typer.core import TyperGroup

import beast
from beast._io import check_output_apart, exclusive_output, output_folder, write_json_atomic
from beast.errors import OPTIONAL_DEPENDENCIES, MissingDependencyError

console = Console()
USER_ERROR_EXIT = 2
_state = {"debug": False}

Overwrite = Annotated[bool, typer.Option(help="Replace the contents of a non-empty output folder.")]


def _debug_enabled() -> bool:
    return _state["debug"] or os.environ.get("BEAST_DEBUG", "").strip().lower() in ("1", "true", "yes", "on")


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def user_error_message(exc: BaseException) -> str | None:
    """The one-line message of an error the user can fix, or ``None`` for a bug (which keeps its traceback)."""
    if isinstance(exc, MissingDependencyError):
        return _one_line(exc)
    if isinstance(exc, ModuleNotFoundError):
        root = (exc.name or "").split(".")[0]
        if root in OPTIONAL_DEPENDENCIES:
            extra = OPTIONAL_DEPENDENCIES[root]
            return f"{root} is not installed; it comes with pip install 'beast-tokenizer[{extra}]'"
        return None
    if isinstance(exc, OSError):
        if exc.strerror and exc.filename:
            return f"{exc.strerror}: {exc.filename}"
        return _one_line(exc) or type(exc).__name__
    if isinstance(exc, (ValueError, TypeError, EOFError)):
        return _one_line(exc) or type(exc).__name__
    if type(exc).__name__ in ("SafetensorError", "UnpicklingError", "BadZipFile", "ArrowException", "HeaderTooLarge"):
        return _one_line(exc) or type(exc).__name__
    return None


def _report(exc: Exception) -> int | None:
    """Print a user error as one line on stderr and return its exit code; ``None`` for a bug."""
    if isinstance(exc, (typer.Exit, typer.Abort)):
        return None
    if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):  # click's usage errors (a bad option)
        ctx = getattr(exc, "ctx", None)
        hint = f" (see {ctx.command_path} --help)" if ctx is not None and exc.exit_code == 2 else ""
        message = _one_line(exc.format_message())
        if message:  # (an empty one: help was shown for a bare `beast`)
            typer.echo(f"error: {message}{hint}", err=True)
        return exc.exit_code
    message = user_error_message(exc)
    if message is None:
        return None
    if _debug_enabled():
        traceback.print_exc()
    typer.echo(f"error: {message}", err=True)
    return USER_ERROR_EXIT


def _quiet_hub_logs(args: Sequence[str]) -> None:
    """Hugging Face libraries log every retry of an unreachable hub on stderr; the error line says enough.

    ``--debug`` / ``BEAST_DEBUG`` brings their warnings back.
    """
    import logging

    quiet = not (_debug_enabled() or "--debug" in args)
    for name, variable in (("huggingface_hub", "HF_HUB_VERBOSITY"), ("transformers", "TRANSFORMERS_VERBOSITY")):
        if quiet:
            os.environ.setdefault(variable, "error")  # read when the library is imported
        logging.getLogger(name).setLevel(logging.ERROR if quiet else logging.WARNING)  # if it already is


def _one_line_warning(
    message: Warning | str, category: type[Warning], filename: str, lineno: int, file: Any = None, line: Any = None
) -> None:
    """Warnings of the package as one ``warning: ...`` line on stderr (others as Python prints them)."""
    from beast.action_space import MissingActionSpaceWarning
    from beast.tokenizer import GripperDataWarning

    if issubclass(category, (MissingActionSpaceWarning, GripperDataWarning)):
        typer.echo(f"warning: {_one_line(str(message))}", err=True)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


class _ErrorBoundary(TyperGroup):
    """The ``beast`` group: every user error becomes one ``error: ...`` line on stderr and a non-zero exit."""

    def main(self, args: Sequence[str] | None = None, prog_name: str | None = None, **extra: Any) -> Any:
        standalone = extra.pop("standalone_mode", True)
        _state["debug"] = False
        _quiet_hub_logs(sys.argv[1:] if args is None else args)
        try:
            with warnings.catch_warnings():
                warnings.showwarning = _one_line_warning
                result = super().main(args, prog_name, standalone_mode=False, **extra)
            code = result if isinstance(result, int) else 0
        except typer.Abort:
            typer.echo("error: aborted", err=True)
            code = 1
        except Exception as exc:
            code = _report(exc)
            if code is None:
                raise
        if code == 130:
            typer.echo("interrupted", err=True)
        if standalone:
            sys.exit(code)
        return code


app = typer.Typer(
    cls=_ErrorBoundary,
    add_completion=False,
    no_args_is_help=True,
    help="BEAST action tokenizer tools.",
    pretty_exceptions_enable=False,
)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``beast`` with ``argv`` (default ``sys.argv[1:]``) and return the exit code."""
    return app(args=list(sys.argv[1:] if argv is None else argv), prog_name="beast", standalone_mode=False)


def _version(value: bool) -> None:
    if value:
        console.print(f"beast-tokenizer {beast.__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
    debug: Annotated[
        bool, typer.Option("--debug", help="Show the traceback of errors too (or set BEAST_DEBUG=1).")
    ] = False,
) -> None:
    """BEAST: B-spline Encoded Action Sequence Tokenizer."""
    _state["debug"] = debug


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="Folder for demo.png and demo.json.")] = Path("outputs/demo"),
    num_basis: Annotated[int, typer.Option(help="Control points per DoF for the plots.")] = 10,
    seed: Annotated[int, typer.Option(help="Seed of the data and the simulated token noise.")] = 0,
    overwrite: Overwrite = False,
) -> None:
    """Fit BEAST on built-in smooth chunks; print tokens and errors; plot continuity."""
    from beast.experiments.demo import DemoSettings, run_demo

    settings = DemoSettings(num_basis=num_basis, seed=seed)
    with output_folder(out, overwrite=overwrite, name="--out") as folder:
        run_demo(folder, settings, console)


@app.command()
def compare(
    data: Annotated[
        Path | None,
        typer.Option(help="Episodes: .npy/.npz (episodes, steps, D) or one array per episode, ACT HDF5, or a folder."),
    ] = None,
    key: Annotated[str | None, typer.Option(help="Array name inside an .npz file.")] = None,
    seq_len: Annotated[int, typer.Option(help="Steps per chunk T.")] = 50,
    num_basis: Annotated[list[int] | None, typer.Option(help="BEAST control points per DoF (repeatable).")] = None,
    stride: Annotated[int, typer.Option(help="Steps between sliding windows.")] = 5,
    gripper_dims: Annotated[
        list[int] | None, typer.Option("--gripper-dim", help="A binary gripper DoF (repeatable).")
    ] = None,
    episodes: Annotated[int, typer.Option(help="Built-in data: number of episodes.")] = 64,
    steps: Annotated[int, typer.Option(help="Built-in data: steps per episode.")] = 400,
    timing_repeats: Annotated[int, typer.Option(help="Interleaved rounds per timing.")] = 15,
    tokenizers: Annotated[
        list[str] | None,
        typer.Option("--tokenizer", help="A registered tokenizer beside BEAST (repeatable) [every registered one]."),
    ] = None,
    out: Annotated[Path, typer.Option(help="Folder for compare.md, compare.json and compare.png.")] = Path(
        "outputs/compare"
    ),
    overwrite: Overwrite = False,
) -> None:
    """Compare BEAST with every registered tokenizer (Binning+AC, FAST, ...) on the same episodes.

    Tokens, error, continuity, speed and robustness, side by side.
    """
    from beast.data import load_episodes
    from beast.experiments.compare import CompareSettings, compared_tokenizers, default_episodes, run_compare

    settings = CompareSettings(
        seq_len=seq_len,
        num_basis=num_basis or [5, 10, 15],
        tokenizers=tokenizers,
        stride=stride,
        gripper_dims=tuple(gripper_dims or ()),
        timing_repeats=timing_repeats,
    )
    compared_tokenizers(settings)  # an unknown name: one error listing the registered ones
    if episodes < 1 or steps < 2:
        raise ValueError(f"`--episodes` and `--steps` expected >= 1 and >= 2, got {episodes}, {steps}")
    if data is None:
        eps, name = default_episodes(episodes, steps), f"built-in synthetic episodes ({episodes} x {steps} x 7)"
    else:
        eps, name = load_episodes(data, key), str(data)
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
) -> None:
    """The paper's toy task (§5.1): BEAST, BEAST (PD), Binning+AC and Binning with one transformer."""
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


@app.command("record-demos")
def record_demos(
    task: Annotated[
        str,
        typer.Option(
            help="A task or suite, BENCHMARK/NAME: aloha/transfer_cube, metaworld/pick-place-v3, "
            "metaworld/mt10 (transfer_cube, insertion, metaworld-mt10 ... too)."
        ),
    ] = "aloha/transfer_cube",
    suite: Annotated[str | None, typer.Option(help="The same as --task (kept for metaworld-mt10 ...).")] = None,
    episodes: Annotated[int, typer.Option(help="Successful episodes to keep per task.")] = 50,
    obs: Annotated[str, typer.Option(help="state or pixels.")] = "state",
    image_size: Annotated[
        str | None,
        typer.Option(help="HxW of the camera images (pixels) [the benchmark's: aloha 120x160, metaworld 128x128]."),
    ] = None,
    cameras: Annotated[
        list[str] | None, typer.Option("--camera", help="Camera to record (repeatable) [aloha top, metaworld corner2].")
    ] = None,
    noise: Annotated[float, typer.Option(help="ALOHA: uniform waypoint noise, metres.")] = 0.0,
    seed: Annotated[int, typer.Option(help="First episode seed; attempt k of a task uses seed + k.")] = 0,
    out: Annotated[Path | None, typer.Option(help="HDF5 file [data/<benchmark>_<name>.h5].")] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing --out file.")] = False,
) -> None:
    """Scripted expert demonstrations of any registered benchmark, kept when they succeed (one HDF5 file)."""
    from beast.envs.benchmark import canonical_name, resolve
    from beast.envs.recording import record_demonstrations

    name = suite or task
    bench, tasks, _ = resolve(name)
    size = _image_size(image_size) if image_size else None
    out = out or Path(f"data/{canonical_name(name).replace('/', '_')}.h5")
    if out.is_dir():
        raise ValueError(f"`--out` expected an HDF5 file name, got the folder {out}")
    if out.exists() and not overwrite:
        raise ValueError(f"`--out` {out} already exists; choose another file or pass --overwrite to replace it")
    if noise and not bench.takes_noise:
        raise ValueError(f"`--noise` applies to ALOHA's scripted demonstrations only; {bench.name} takes none")
    counts = record_demonstrations(bench, tasks, episodes, out, obs=obs, cameras=cameras, image_size=size, seed=seed,
                                   noise=noise, overwrite=overwrite, name="--out")  # fmt: skip
    kept = sum(c["kept"] for c in counts.values())
    attempts = sum(c["attempts"] for c in counts.values())
    failed = {t: c["attempts"] - c["kept"] for t, c in counts.items() if c["attempts"] > c["kept"]}
    console.print(f"{kept} of {attempts} expert episodes of {len(counts)} task(s) kept, failures discarded: "
                  f"{failed or 'none'}; {f'wrote {out}' if kept else 'nothing written'}")  # fmt: skip
    short = [t for t, c in counts.items() if c["kept"] < episodes]
    if short:
        where = f"kept in {out}" if kept else "nothing written"
        typer.echo(f"error: fewer than the {episodes} episodes asked for succeeded for {short} ({where})", err=True)
        raise typer.Exit(1)


def _observations_of(checkpoint: Path) -> dict:
    """What a trained policy observes (obs type, cameras, image size).

    From the ``observations`` entry of its ``policy.json`` when it has one (checkpoints of other
    tools, such as LeRobot's through the plugin), else from a ``beast train`` folder's config.json.
    """
    from beast._io import POLICY_FILE
    from beast.policies.checkpoint import read_policy_file
    from beast.policies.pretrained import read_json_file, read_run_config

    if "observations" in read_json_file(checkpoint / POLICY_FILE):
        return dict(read_policy_file(checkpoint).observations)
    if not (checkpoint / "config.json").is_file():
        return {}  # not a beast train folder: the policy.json factory decides, state observations
    cfg = read_run_config(checkpoint)["policy"]
    if cfg.get("obs") != "pixels":
        return {}
    return {"obs": "pixels", "cameras": tuple(cfg["cameras"]), "image_size": tuple(cfg["image_size"])}


@app.command("eval")
def eval_policy(
    policy: Annotated[str, typer.Option(help="Built-in policy: scripted (the experts) or mean-replay.")] = "scripted",
    checkpoint: Annotated[
        Path | None, typer.Option(help="Folder with a policy.json (trained policies); overrides --policy.")
    ] = None,
    task: Annotated[
        str, typer.Option(help="A task or suite, BENCHMARK/NAME: aloha/insertion, metaworld/mt10 (aliases too).")
    ] = "aloha/transfer_cube",
    suite: Annotated[str | None, typer.Option(help="The same as --task (kept for metaworld-mt10 ...).")] = None,
    episodes: Annotated[int, typer.Option(help="Episodes to run per task.")] = 50,
    seed: Annotated[int, typer.Option(help="First evaluation seed (demonstrations use 0, 1, ...).")] = 1000,
    steps_per_replan: Annotated[int | None, typer.Option(help="Actions executed per chunk [whole chunk].")] = None,
    temporal_ensemble: Annotated[
        float | None, typer.Option(help="Trained policies: ACT's temporal ensembling with this coefficient (0.01).")
    ] = None,
    match_velocity: Annotated[
        bool, typer.Option(help="Trained BEAST policies: continuous velocity at replanning too (C1).")
    ] = False,
    inference_delay: Annotated[
        int,
        typer.Option(
            help="Trained policies: control steps an inference takes; the next chunk is requested that many steps "
            "early and the current one runs meanwhile [0: instant]."
        ),
    ] = 0,
    latency_ms: Annotated[
        float | None, typer.Option(help="The delay as a measured latency, converted with the control rate.")
    ] = None,
    strategy: Annotated[
        str, typer.Option(help="At the switch to a new chunk: naive, ensemble, beast (BEAST policies) or rtc (flow).")
    ] = "naive",
    data: Annotated[Path | None, typer.Option(help="Demonstrations for mean-replay.")] = None,
    instruction: Annotated[
        str | None,
        typer.Option(
            help="Language-conditioned policies: the instruction (obs['task']) [each task's on Meta-World, "
            "else the policy's]."
        ),
    ] = None,
    workers: Annotated[int, typer.Option(help="Parallel worker processes.")] = 1,
    video: Annotated[int, typer.Option(help="Write mp4 videos of the first N episodes of each task.")] = 0,
    out: Annotated[Path, typer.Option(help="Folder for eval.json, eval.png (and videos/).")] = Path("outputs/eval"),
    overwrite: Overwrite = False,
) -> None:
    """Evaluate a policy on a task or suite of any benchmark: success per task with a 95% Wilson interval.

    Also the mean of each of the benchmark's groups, reward stages, smoothness and latency; on
    Meta-World every observation carries its task's instruction.
    """
    from functools import partial

    from beast.envs.benchmark import resolve
    from beast.envs.builtin import builtin_policy, load_policy, same_policy
    from beast.envs.evaluation import EvalProtocol, evaluate

    bench, tasks, _ = resolve(suite or task)
    check_output_apart(out, {"--checkpoint": checkpoint, "--data": data}, name="--out", may_be_inside=("--checkpoint",))
    sensing = {}
    try:
        chunks = EvalProtocol(
            steps_per_replan=steps_per_replan, inference_delay=inference_delay, latency_ms=latency_ms,
            strategy=strategy, temporal_ensemble=temporal_ensemble, match_velocity=match_velocity,
        )  # fmt: skip
    except (TypeError, ValueError) as exc:  # the options' names, as the user typed them
        raise type(exc)(re.sub(r"`(\w+)`", lambda m: f"`--{m.group(1).replace('_', '-')}`", str(exc))) from None
    if checkpoint is None and (chunks.for_trained_policies or instruction is not None):
        raise ValueError("`--temporal-ensemble`, `--match-velocity`, `--instruction`, `--inference-delay`, "
                         "`--latency-ms` and `--strategy` apply to trained policies only (--checkpoint); the built-in "
                         "policies take none of them")  # fmt: skip
    protocol = chunks.record(bench.control_hz)
    if checkpoint is not None:  # the policy replans itself; the harness executes what it returns
        make_one = partial(load_policy, str(checkpoint), **chunks.policy_options(bench.control_hz))
        _check_trained_for(checkpoint, bench)
        make_one()  # fail early on a bad checkpoint, before any worker starts or any file is written
        make, label, steps_per_replan = partial(same_policy, make_one), str(checkpoint), None
        sensing = _observations_of(checkpoint)
        if sensing.get("obs") == "pixels":
            sensing = {**sensing, "cameras": tuple(sensing["cameras"]), "image_size": tuple(sensing["image_size"])}
    else:
        if policy == "mean-replay" and data is None:
            raise ValueError("`--data` (demonstrations file) is required for the mean-replay policy")
        make = partial(builtin_policy, policy, benchmark=bench.name, data=str(data) if data else None,
                       steps_per_replan=steps_per_replan)  # fmt: skip
        make(tasks[0])  # fail early on bad arguments
        label = policy
    with output_folder(out, overwrite=overwrite, name="--out") as folder:
        result = evaluate(
            make, tasks, benchmark=bench.name, episodes=episodes, seed=seed, steps_per_replan=steps_per_replan,
            workers=workers, out_dir=folder, videos=video, instruction=instruction,
            protocol=protocol,
            **sensing,
        )  # fmt: skip
    if len(tasks) == 1:
        low, high = result["success_rate_95ci"]
        console.print(
            f"{label} on {bench.name}/{tasks[0]}: success {result['success_rate']:.0%} (95% CI {low:.0%}–{high:.0%}) "
            f"over {result['episodes']} episodes, {result['wall_seconds']:.1f} s; wrote {out / 'eval.json'}"
        )
    else:
        groups = ", ".join(f"{k} {v:.0%}" for k, v in result["groups"].items())
        console.print(
            f"{label} on {len(tasks)} {bench.name} tasks: average success {result['average']:.1%}"
            f"{f' ({groups})' if groups else ''} over {episodes} episodes per task, {result['wall_seconds']:.0f} s; "
            f"wrote {out / 'eval.json'} and eval.png"
        )


def _check_trained_for(checkpoint: Path, bench: Any) -> None:
    """Refuse a ``beast train`` checkpoint whose action space or size is not the benchmark's, before any episode."""
    from beast.policies.pretrained import read_run_config

    if not (checkpoint / "config.json").is_file():
        return
    try:
        cfg = read_run_config(checkpoint)["policy"]
    except (ValueError, KeyError, TypeError):
        return  # load_policy reports a damaged run folder
    space = cfg.get("action_space", {"kind": "absolute"}) if isinstance(cfg, dict) else {}
    dim = cfg.get("action_dim") if isinstance(cfg, dict) else None
    if dim != bench.action_dim or space.get("kind", "absolute") != bench.action_space.kind:
        raise ValueError(
            f"`--checkpoint` {checkpoint} was trained for {dim}-D {space.get('kind', 'absolute')} actions; "
            f"{bench.name} has {bench.action_dim}-D {bench.action_space.kind} actions"
        )


@app.command("train", context_settings={"allow_extra_args": True, "ignore_unknown_options": False})
def train_policy(
    ctx: typer.Context,
    policy: Annotated[
        str, typer.Option(help="A registered policy: act, beast-act, beast-d, beast-f, flow, ... (`beast policies`).")
    ],
    data: Annotated[Path, typer.Option(help="Demonstrations: ACT-layout HDF5 or a LeRobot v3 folder.")],
    out: Annotated[Path, typer.Option(help="Run folder (checkpoints, configs, metrics.csv, loss.png).")],
    steps: Annotated[int | None, typer.Option(help="Total optimiser steps (default: the preset's).")] = None,
    resume: Annotated[bool, typer.Option(help="Continue the run in --out from its newest checkpoint.")] = False,
    preset: Annotated[
        str, typer.Option(help="A preset of the policy: default, cpu, paper (`beast policies`).")
    ] = "default",
    config: Annotated[
        Path | None, typer.Option(help='JSON {"train": {...}, "policy": {...}} applied over the preset.')
    ] = None,
    overwrite: Annotated[bool, typer.Option(help="Start a new run in a non-empty --out, replacing it.")] = False,
    allow_data_change: Annotated[
        bool, typer.Option(help="With --resume: continue although the data differs from what the run recorded.")
    ] = False,
) -> None:
    """Train a policy; extra KEY=VALUE arguments override config fields (train.lr=1e-4 policy.num_basis=10).

    With --resume the run's saved configuration holds; KEY=VALUE may change only fields that do not
    change what it computes (train.steps, train.log_every, train.save_every, train.num_workers, ...).
    """
    import logging

    from beast.training import make_configs, train
    from beast.training.presets import parse_overrides, resume_changes

    if steps is not None and steps < 1:
        raise ValueError(f"`--steps` expected an int >= 1, got {steps}")
    policy_cfg = train_cfg = None
    changes: dict[str, Any] = {}
    if not resume:
        if allow_data_change:
            raise ValueError("`--allow-data-change` applies to --resume only")
        overrides = parse_overrides(policy, ctx.args)
        extra = _read_json_option(config, "--config") if config else None
        policy_cfg, train_cfg = make_configs(policy, preset=preset, config=extra, overrides=overrides)
    else:
        if overwrite:
            raise ValueError("`--overwrite` starts a new run in place of the old one and `--resume` continues it: "
                             "give one of them")  # fmt: skip
        from beast.policies.run_folder import read_run_config

        explicit = getattr(ctx.get_parameter_source("preset"), "name", None) == "COMMANDLINE"
        saved = read_run_config(out)
        changes = resume_changes(
            policy, saved, preset=preset if explicit else None,
            config=_read_json_option(config, "--config") if config else None,
            overrides={**parse_overrides(policy, ctx.args), **({"train.steps": steps} if steps is not None else {})},
        )  # fmt: skip
    check_output_apart(out, {"--data": data}, name="--out")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    result = train(
        policy, data, out, policy_config=policy_cfg, train_config=train_cfg, resume=resume, steps=steps,
        overwrite=overwrite, resume_changes=changes, allow_data_change=allow_data_change,
    )  # fmt: skip
    if changes:
        console.print(f"changed on resume: {', '.join(f'train.{k}={v}' for k, v in changes.items())}")
    if math.isnan(result.final_loss):  # resumed at its last step: no step ran
        console.print(f"{out} is already at step {result.step}: nothing to train")
        return
    console.print(
        f"trained {policy} to step {result.step} in {result.wall_seconds:.0f} s (final loss {result.final_loss:.4f}); "
        f"wrote {out} (metrics.csv, loss.png, checkpoints/)"
    )


@app.command()
def pipeline(
    out: Annotated[Path, typer.Option(help="Folder for demonstrations, the run and the evaluation.")] = Path(
        "outputs/pipeline"
    ),
    task: Annotated[str, typer.Option(help="transfer_cube or insertion.")] = "transfer_cube",
    demonstrations: Annotated[int, typer.Option(help="Scripted demonstrations to record.")] = 20,
    steps: Annotated[int, typer.Option(help="BEAST-ACT training steps.")] = 2000,
    eval_episodes: Annotated[int, typer.Option(help="Evaluation episodes.")] = 10,
    workers: Annotated[int, typer.Option(help="Evaluation processes.")] = 2,
) -> None:
    """Record demonstrations, train BEAST-ACT (CPU preset), evaluate it, write a video: the whole loop."""
    from beast.experiments.pipeline import PipelineSettings, run_pipeline

    settings = PipelineSettings(
        task=task, demonstrations=demonstrations, steps=steps, eval_episodes=eval_episodes, workers=workers
    )
    with exclusive_output(out, name="--out"):  # a second pipeline into the same folder is refused
        run_pipeline(out, settings, console)


@app.command("policies")
def list_policies() -> None:
    """The registered policies (name, what it predicts, presets, `bench-inference` rows) and checkpoint factories."""
    from rich.markup import escape

    from beast.policies import POLICIES
    from beast.policies.checkpoint import POLICY_FACTORY_GROUP, policy_factory_names

    for name, spec in sorted(POLICIES.items()):
        console.print(f"[bold]{name}[/bold]: {escape(spec.summary)}")
        console.print(
            f"    presets: {', '.join(sorted(spec.presets))}; bench-inference: {', '.join(spec.bench_variants())}"
        )
    console.print(f"checkpoint factories (the names a policy.json may give; entry points of {POLICY_FACTORY_GROUP}): "
                  f"{', '.join(policy_factory_names())}")  # fmt: skip


@app.command("bench-inference")
def bench_inference(
    policies: Annotated[
        str,
        typer.Option(
            help="Comma-separated rows the policies declare (`beast policies` lists them): act, beast-act, beast-d, "
            "beast-d-ar, binning-ar, beast-f, beast-f-ar, flow-k1, ..., beast-flow-k10 [the policies' default set]."
        ),
    ] = "",
    preset: Annotated[str, typer.Option(help="Policy sizes: cpu, default (the papers') or paper (BEAST-F).")] = "cpu",
    obs: Annotated[str, typer.Option(help="state or pixels (BEAST-F always pixels).")] = "state",
    action_dim: Annotated[int, typer.Option(help="Action (and joint) dimension D.")] = 14,
    chunk_size: Annotated[int | None, typer.Option(help="Override the presets' chunk length T.")] = None,
    num_basis: Annotated[int | None, typer.Option(help="Override the presets' N.")] = None,
    vlm: Annotated[str | None, typer.Option(help="BEAST-F: tiny, random-base, random-large, hub id or folder.")] = None,
    image_size: Annotated[str, typer.Option(help="HxW of the camera images with --obs pixels.")] = "120x160",
    batch_size: Annotated[int, typer.Option(help="Observations per call.")] = 1,
    repeats: Annotated[int, typer.Option(help="Timed calls per policy.")] = 10,
    device: Annotated[str, typer.Option(help="cpu or cuda.")] = "cpu",
    amp: Annotated[str, typer.Option(help="none or bf16 (autocast).")] = "none",
    threads: Annotated[int | None, typer.Option(help="CPU threads.")] = None,
    out: Annotated[Path, typer.Option(help="Folder for inference.json and inference.png.")] = Path(
        "outputs/bench_inference"
    ),
    overwrite: Overwrite = False,
) -> None:
    """Latency per chunk and throughput (actions/s) of every policy, timed side by side (random weights)."""
    from beast.experiments.inference import InferenceBenchSettings, default_rows, markdown, run_inference_benchmark

    h, w = _image_size(image_size)
    settings = InferenceBenchSettings(
        policies=tuple(p.strip() for p in policies.split(",") if p.strip()) or default_rows(), preset=preset, obs=obs,
        action_dim=action_dim, chunk_size=chunk_size, num_basis=num_basis, vlm=vlm, image_size=(h, w),
        batch_size=batch_size, repeats=repeats, device=device, amp=amp, threads=threads,
    )  # fmt: skip
    with output_folder(out, overwrite=overwrite, name="--out") as folder:
        result = run_inference_benchmark(settings, folder)
    typer.echo(markdown(result))
    console.print(f"wrote {out}/inference.json and inference.png")


@app.command("to-lerobot")
def to_lerobot(
    data: Annotated[Path, typer.Argument(help="HDF5 file written by beast record-demos.")],
    out: Annotated[Path, typer.Argument(help="Empty folder for the LeRobot v3 dataset.")],
    overwrite: Overwrite = False,
) -> None:
    """Convert recorded demonstrations to a LeRobot v3 folder (parquet + mp4 per camera)."""
    from beast.data.lerobot import hdf5_to_lerobot_v3

    if data.is_dir():
        what = "a LeRobot dataset already" if (data / "meta").is_dir() else "a folder"
        raise ValueError(f"`DATA` expected an HDF5 file written by beast record-demos, got {data}, which is {what}")
    if not data.is_file():
        raise ValueError(f"`DATA` expected an HDF5 file written by beast record-demos, got {data} (not found)")
    check_output_apart(out, {"DATA": data}, name="OUT")
    with output_folder(out, overwrite=overwrite, name="OUT") as folder:
        hdf5_to_lerobot_v3(data, folder)
    console.print(f"wrote {out}")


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
    threshold: Annotated[float, typer.Option(help="MSE bound in normalised units.")] = 1e-2,
    gripper_dims: Annotated[
        list[int] | None, typer.Option("--gripper-dim", help="A binary gripper DoF (repeatable).")
    ] = None,
    key: Annotated[str | None, typer.Option(help="Array name inside an .npz file.")] = None,
) -> None:
    """Smallest number of control points with reconstruction MSE under the threshold (paper appendix)."""
    from beast.data.episodes import load_array

    if data.is_dir() or data.suffix.lower() in (".h5", ".hdf5"):
        actions = _episode_windows(data, seq_len)
    else:
        actions = load_array(data, key)
    n, mse = beast.suggest_num_basis(
        actions, seq_len, degree=degree, threshold=threshold, gripper_dims=tuple(gripper_dims or ())
    )
    table = Table(title=f"Reconstruction MSE (normalised units) per N, threshold {threshold:g}")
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
        typer.Argument(help="Demonstrations (HDF5, a LeRobot v3 folder) or .npy/.npz actions (B, T, D) or (S, D)."),
    ],
    out: Annotated[Path, typer.Option(help="Folder for the processor (AutoProcessor-loadable).")],
    seq_len: Annotated[int | None, typer.Option(help="Steps per chunk T (required but for (B, T, D) arrays).")] = None,
    num_basis: Annotated[str, typer.Option(help="Control points per DoF N, or auto (beast suggest-n's pick).")] = "10",
    degree: Annotated[int, typer.Option(help="B-spline degree.")] = 4,
    gripper_dims: Annotated[
        list[int] | None, typer.Option("--gripper-dim", help="A binary gripper DoF (repeatable).")
    ] = None,
    push_to_hub: Annotated[str | None, typer.Option(help="Also upload it to this Hub repo (org/name).")] = None,
    private: Annotated[bool, typer.Option(help="With --push-to-hub: a private repo.")] = False,
    key: Annotated[str | None, typer.Option(help="Array name inside an .npz file.")] = None,
    overwrite: Overwrite = False,
) -> None:
    """Fit a BEAST tokenizer on data; print its reconstruction error; write it as an AutoProcessor folder."""
    import numpy as np

    from beast.data.episodes import load_array
    from beast.processing import BeastProcessor

    check_output_apart(out, {"DATA": data}, name="--out")
    if seq_len is not None and seq_len < 1:
        raise ValueError(f"`--seq-len` expected the chunk length, an int >= 1, got {seq_len}")
    if data.is_dir() or data.suffix.lower() in (".h5", ".hdf5"):
        chunks = _episode_windows(data, seq_len)
    else:
        chunks = _action_array(load_array(data, key), data, seq_len)
    grip = tuple(gripper_dims or ())
    for d in grip:
        if not -chunks.shape[2] <= d < chunks.shape[2]:
            raise ValueError(f"`--gripper-dim` expected a DoF of the data's {chunks.shape[2]}, got {d}")
    T, D = chunks.shape[1], chunks.shape[2]
    if num_basis == "auto":
        n, table = beast.suggest_num_basis(chunks, degree=degree, gripper_dims=grip)
        console.print("reconstruction MSE per N: " + ", ".join(f"{k}: {v:.3g}" for k, v in table.items()))
    elif num_basis.isdigit():
        n = int(num_basis)
    else:
        raise ValueError(f"`--num-basis` expected an int or 'auto', got {num_basis!r}")
    tok = beast.BeastTokenizer(D, T, n, degree=degree, gripper_dims=grip).fit(chunks)
    decoded = tok.decode(tok.encode(chunks))
    mse = float(np.mean((tok.normalizer.normalize(decoded) - tok.normalizer.normalize(chunks)) ** 2))
    report = {"data": str(data), "chunks": len(chunks), "mse": mse, "seq_len": T, "action_dim": D, "num_basis": n}
    with output_folder(out, overwrite=overwrite, name="--out") as folder:
        BeastProcessor(tok).save_pretrained(folder)
        write_json_atomic(folder / "fit_report.json", report)
        from beast.hub import tokenizer_card

        (folder / "README.md").write_text(tokenizer_card(tok, report))
    console.print(f"fitted BEAST (T {T}, D {D}, N {n}, {tok.num_tokens} tokens per chunk) on {len(chunks)} chunks of "
                  f"{data}: reconstruction MSE {mse:.3g} (normalised units); wrote {out}")  # fmt: skip
    if push_to_hub:
        url = tok.push_to_hub(push_to_hub, private=private, fit_report=report)
        console.print(f"pushed to {url}")


@tokenizer_app.command("info")
def tokenizer_info(
    source: Annotated[str, typer.Argument(help="A folder written by `beast tokenizer fit`, or a Hub repo id.")],
    revision: Annotated[str | None, typer.Option(help="Hub revision (branch, tag or commit).")] = None,
) -> None:
    """What a tokenizer folder or Hub repo holds: settings, what it was fitted on, whether AutoProcessor loads it."""
    import json as _json

    from beast.hub import resolve_folder
    from beast.processing import PROCESSOR_CONFIG

    folder = resolve_folder(source, revision=revision)
    tok = beast.BeastTokenizer.from_pretrained(folder)
    c = tok.config
    console.print(f"{source}: BEAST tokenizer, T {c.seq_len}, D {c.action_dim}, N {c.num_basis} "
                  f"({tok.num_tokens} tokens per chunk), degree {c.degree}, {c.vocab_size} bins, grippers "
                  f"{list(c.gripper_dims) or 'none'}, bounds {c.bounds}, fitted {tok.is_fitted}")  # fmt: skip
    report = folder / "fit_report.json"
    if report.is_file():
        r = _json.loads(report.read_text())
        console.print(f"fitted on {r.get('data')}: {r.get('chunks')} chunks, reconstruction MSE {r.get('mse'):.3g}")
    loadable = (folder / PROCESSOR_CONFIG).is_file()
    console.print("AutoProcessor.from_pretrained(..., trust_remote_code=True) loads it" if loadable else
                  "no processor_config.json: load it with BeastTokenizer.from_pretrained")  # fmt: skip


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

    from beast.data import load_demonstrations

    if seq_len is None or seq_len < 1:
        raise ValueError(f"`--seq-len` expected the chunk length (an int >= 1) for demonstrations, got {seq_len}")
    episodes = load_demonstrations(data)
    stride = max(1, seq_len // 10)
    windows = [ep.action[s : s + seq_len] for ep in episodes for s in range(0, len(ep.action) - seq_len + 1, stride)]
    if not windows:
        longest = max(len(ep.action) for ep in episodes)
        raise ValueError(f"`--seq-len` expected at most the longest episode of {data} ({longest} steps), got {seq_len}")
    console.print(f"{len(windows)} windows of {seq_len} steps from {len(episodes)} episodes (a start every {stride})")
    return np.stack(windows)


def _image_size(text: str) -> tuple[int, int]:
    """``HxW`` (such as ``120x160``) as positive ints."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() and int(p) > 0 for p in parts):
        raise ValueError(f"`--image-size` expected HxW with positive sides such as 120x160, got {text!r}")
    return int(parts[0]), int(parts[1])


def _read_json_option(path: Path, option: str) -> Any:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"`{option}` {path}: not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"`{option}` {path}: not valid JSON ({_one_line(exc)})") from None


def cli() -> None:
    """The ``beast`` console script."""
    sys.exit(main())


if __name__ == "__main__":
    cli()
