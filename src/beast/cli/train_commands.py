"""``beast train``, ``pipeline``, ``policies`` and ``bench-inference``: the policies' commands."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from beast._io import check_output_apart, exclusive_output, output_folder
from beast.cli._app import (
    KEY_VALUE_SETTINGS,
    Overwrite,
    PrintConfig,
    _image_size,
    _read_json_option,
    app,
    command_params,
    console,
    fields_command,
    parse_key_values,
    print_config,
    tokenizer_sections,
)


def _train_fields() -> list[tuple[str, dict[str, type], Any]]:
    from beast.policies.config import PolicyConfig
    from beast.training.config import TrainConfig

    every_policy = " policy.* (of every policy; `beast policies --fields NAME` lists one policy's):"
    return [(" train.*:", {"train": TrainConfig}, None), (every_policy, {"policy": PolicyConfig}, None),
            *tokenizer_sections("policy.tokenizer")]  # fmt: skip


def _bench_fields() -> list[tuple[str, dict[str, type], Any]]:
    from beast.experiments.inference import InferenceBenchSettings

    return [(" bench.* (or bare):", {"bench": InferenceBenchSettings}, None)]


@app.command("train", context_settings=KEY_VALUE_SETTINGS, cls=fields_command(_train_fields))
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
    show: PrintConfig = False,
) -> None:
    """Train a policy; extra KEY=VALUE arguments override config fields (train.lr=1e-4 policy.tokenizer.num_basis=10).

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
        if show:  # the fields set from the data (dimensions, action space, tasks) are set when training starts
            print_config({"policy": policy_cfg, "train": train_cfg})
            return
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
    if show:
        print_config({"resume": str(out), "changes": changes})
        return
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
    show: PrintConfig = False,
) -> None:
    """Record demonstrations, train BEAST-ACT (CPU preset), evaluate it, write a video: the whole loop."""
    if show:
        print_config(command_params(locals()))
        return
    from beast.experiments.pipeline import PipelineSettings, run_pipeline

    settings = PipelineSettings(
        task=task, demonstrations=demonstrations, steps=steps, eval_episodes=eval_episodes, workers=workers
    )
    with exclusive_output(out, name="--out"):  # a second pipeline into the same folder is refused
        run_pipeline(out, settings, console)


@app.command("policies")
def list_policies(
    fields: Annotated[
        str | None,
        typer.Option(help="A policy: list its config's fields (policy.FIELD=...), defaults and docs instead."),
    ] = None,
) -> None:
    """The registered policies (name, what it predicts, presets, `bench-inference` rows) and checkpoint factories."""
    from rich.markup import escape

    from beast.policies import POLICIES
    from beast.policies.checkpoint import POLICY_FACTORY_GROUP, policy_factory_names

    if fields is not None:
        from beast._config import field_types, fields_help
        from beast.policies.registry import policy_spec
        from beast.tokenizer_registry import SHAPE_FIELDS, TOKENIZERS

        if fields not in POLICIES:
            raise ValueError(f"`--fields` expected one of {sorted(POLICIES)}, got {fields!r}")
        config_class = policy_spec(fields).config_class
        typer.echo(f"policy.* of {fields} (FIELD = default  what it is):")
        typer.echo("\n".join(fields_help({"policy": config_class}, exclude=("tokenizer",))))
        if "tokenizer" in field_types(config_class):
            typer.echo(f"  policy.tokenizer = {config_class().tokenizer.name}  a registered tokenizer: "
                       f"{', '.join(sorted(TOKENIZERS))} (policy.tokenizer=NAME), with its settings:")  # fmt: skip
            own = getattr(config_class, "tokenizer_defaults", None)
            for heading, classes, defaults in tokenizer_sections("policy.tokenizer", own):
                typer.echo(heading)
                typer.echo("\n".join(fields_help(classes, exclude=SHAPE_FIELDS, defaults=defaults)))
        return

    for name, spec in sorted(POLICIES.items()):
        console.print(f"[bold]{name}[/bold]: {escape(spec.summary)}")
        console.print(
            f"    presets: {', '.join(sorted(spec.presets))}; bench-inference: {', '.join(spec.bench_variants())}"
        )
    console.print(f"checkpoint factories (the names a policy.json may give; entry points of {POLICY_FACTORY_GROUP}): "
                  f"{', '.join(policy_factory_names())}")  # fmt: skip


@app.command("bench-inference", context_settings=KEY_VALUE_SETTINGS, cls=fields_command(_bench_fields))
def bench_inference(
    ctx: typer.Context,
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
    show: PrintConfig = False,
) -> None:
    """Latency per chunk and throughput (actions/s) of every policy, timed side by side (random weights).

    Extra KEY=VALUE arguments set any field of the benchmark's settings (repeats=5, batch_size=8).
    """
    from beast.experiments.inference import InferenceBenchSettings, default_rows, markdown, run_inference_benchmark

    h, w = _image_size(image_size)
    settings = InferenceBenchSettings(
        policies=tuple(p.strip() for p in policies.split(",") if p.strip()) or default_rows(), preset=preset, obs=obs,
        action_dim=action_dim, chunk_size=chunk_size, num_basis=num_basis, vlm=vlm, image_size=(h, w),
        batch_size=batch_size, repeats=repeats, device=device, amp=amp, threads=threads,
    )  # fmt: skip
    given = parse_key_values(ctx.args, {"bench": InferenceBenchSettings}, default="bench", command="bench-inference")
    if given.get("bench"):
        settings = InferenceBenchSettings.from_dict({**settings.to_dict(), **given["bench"]})
    if show:
        print_config({"settings": settings, "out": str(out)})
        return
    with output_folder(out, overwrite=overwrite, name="--out") as folder:
        result = run_inference_benchmark(settings, folder)
    typer.echo(markdown(result))
    console.print(f"wrote {out}/inference.json and inference.png")


def _train_bench_fields() -> list[tuple[str, dict[str, type], Any]]:
    from beast.experiments.train_bench import TrainBenchSettings

    return [(" bench.* (or bare):", {"bench": TrainBenchSettings}, None)]


@app.command("bench-train", context_settings=KEY_VALUE_SETTINGS, cls=fields_command(_train_bench_fields))
def bench_train(
    ctx: typer.Context,
    data: Annotated[Path, typer.Option(help="Demonstrations to train on (as beast train --data).")],
    policies: Annotated[str, typer.Option(help="Comma-separated policies.")] = "act,beast-act,beast-d,flow",
    preset: Annotated[str, typer.Option(help="The policies' preset.")] = "cpu",
    steps: Annotated[int, typer.Option(help="Timed steps per candidate and round.")] = 20,
    rounds: Annotated[int, typer.Option(help="Rounds (each candidate's median is reported).")] = 3,
    threads: Annotated[int, typer.Option(help="torch CPU threads.")] = 1,
    out: Annotated[Path, typer.Option(help="Folder for train_bench.json and train_bench.png.")] = Path(
        "outputs/bench_train"
    ),
    overwrite: Overwrite = False,
    show: PrintConfig = False,
) -> None:
    """Training steps per second of each policy on DATA, with each speed-up (bf16, fused AdamW) on and off.

    The candidates take turns round by round in one process. Extra KEY=VALUE arguments set any
    field of the benchmark's settings (warmup=5; variants as JSON) or, as policy.FIELD=... and
    train.FIELD=..., a field of every candidate's configs.
    """
    from beast.experiments.train_bench import TrainBenchSettings, markdown, run_train_benchmark

    config_items = [a for a in ctx.args if a.split("=", 1)[0].startswith(("policy.", "train."))]
    from beast.experiments.train_bench import policy_has_field
    from beast.training.presets import parse_overrides

    names = [p.strip() for p in policies.split(",") if p.strip()]
    overrides = {}
    for item in config_items:  # typed by the first policy that has the field (bench-train checks the rest)
        owner = next((n for n in names if policy_has_field(n, item.split("=", 1)[0])), names[0] if names else "act")
        overrides.update(parse_overrides(owner, [item]))
    given = parse_key_values([a for a in ctx.args if a not in config_items], {"bench": TrainBenchSettings},
                             default="bench", command="bench-train")  # fmt: skip
    settings = TrainBenchSettings.from_dict({
        "data": str(data), "policies": [p.strip() for p in policies.split(",") if p.strip()], "preset": preset,
        "steps": steps, "rounds": rounds, "threads": threads, "overrides": overrides, **given.get("bench", {}),
    })  # fmt: skip
    if show:
        print_config({"settings": settings, "out": str(out)})
        return
    with output_folder(out, overwrite=overwrite, name="--out") as folder:
        result = run_train_benchmark(settings, folder)
    typer.echo(markdown(result))
    console.print(f"wrote {out}/train_bench.json and train_bench.png")


@app.command("study")
def study(
    file: Annotated[Path, typer.Argument(help="The study file (JSON): arms, seeds, suite, budget, evaluation sets.")],
    arms: Annotated[str | None, typer.Option(help="Comma-separated arms to run (default: all).")] = None,
    show: PrintConfig = False,
) -> None:
    """Train and evaluate every arm x seed of a study, resuming from its results file; see beast.experiments.study."""
    import logging

    from beast.experiments.study import StudySettings, run_study, summary

    settings = StudySettings.from_file(file)
    if show:
        print_config({"settings": settings, "curve_steps": settings.curve_steps})
        return
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    chosen = [a.strip() for a in arms.split(",") if a.strip()] if arms else None
    try:
        result = run_study(settings, arms=chosen)
    except RuntimeError as exc:  # runs that failed, each named with its log; the others are recorded
        typer.echo(f"error: {' '.join(str(exc).split())}", err=True)
        raise typer.Exit(1) from None
    for row in summary(result["runs"]):
        interval = "" if row["seed_ci95"] is None else " ({:.0%}-{:.0%} across seeds)".format(*row["seed_ci95"])
        console.print(f"{row['arm']}: {row['mean']:.1%}{interval}, {row['seeds']} seed(s)")
    console.print(f"wrote {settings.results}")
