"""The simulated benchmarks' commands: ``record-demos``, ``render-demos``, ``eval``, ``to-lerobot``, LIBERO's config."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Any

import typer

from beast._config import renamed_value
from beast._io import check_output_apart, output_folder
from beast.cli._app import (
    KEY_VALUE_SETTINGS,
    Overwrite,
    PrintConfig,
    _image_size,
    app,
    command_params,
    console,
    fields_command,
    parse_key_values,
    print_config,
)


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
    workers: Annotated[
        int | None, typer.Option(help="Tasks recorded side by side, in processes [the cores available].")
    ] = None,
    show: PrintConfig = False,
) -> None:
    """Scripted expert demonstrations of any registered benchmark, kept when they succeed (one HDF5 file).

    The file is the same for any --workers: the tasks' episodes are collected in the suite's order.
    """
    from beast.envs.benchmark import canonical_name, resolve
    from beast.envs.episode import available_cores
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
    if workers is None:
        workers = max(1, min(available_cores(), len(tasks)))
    if show:
        print_config({"benchmark": bench.name, "tasks": tasks, "episodes": episodes, "obs": obs, "cameras": cameras,
                      "image_size": size, "noise": noise, "seed": seed, "out": str(out),
                      "workers": workers})  # fmt: skip
        return
    counts = record_demonstrations(bench.name, tasks, episodes, out, obs=obs, cameras=cameras, image_size=size,
                                   seed=seed, noise=noise, overwrite=overwrite, name="--out",
                                   workers=workers)  # fmt: skip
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


@app.command("render-demos")
def render_demos(
    data: Annotated[Path, typer.Argument(help="A record-demos state recording with simulator states (LIBERO).")],
    out: Annotated[Path, typer.Option(help="The HDF5 file to write, with images.")],
    image_size: Annotated[str | None, typer.Option(help="HxW of the camera images [libero 128x128].")] = None,
    cameras: Annotated[
        list[str] | None, typer.Option("--camera", help="Camera to render (repeatable) [libero image, image2].")
    ] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing --out file.")] = False,
    workers: Annotated[
        int | None, typer.Option(help="Episodes rendered side by side, in processes [the cores available].")
    ] = None,
    show: PrintConfig = False,
) -> None:
    """Camera images for a state recording, rendered from its recorded simulator states (no physics is run).

    The file is the same for any --workers.
    """
    if show:
        print_config(command_params(locals()))
        return
    from beast.envs.recording import render_demonstrations

    if out.is_dir():
        raise ValueError(f"`--out` expected an HDF5 file name, got the folder {out}")
    if out.exists() and not overwrite:
        raise ValueError(f"`--out` {out} already exists; choose another file or pass --overwrite to replace it")
    from beast.envs.episode import available_cores

    size = _image_size(image_size) if image_size else None
    count = render_demonstrations(data, out, cameras=cameras, image_size=size,
                                  workers=available_cores() if workers is None else workers)  # fmt: skip
    console.print(f"rendered {count} episodes of {data}; wrote {out}")


def _eval_fields() -> list[tuple[str, dict[str, type], Any]]:
    from beast.envs.evaluation import EvalProtocol

    return [(" protocol.* (or bare):", {"protocol": EvalProtocol}, None)]


@app.command("eval", context_settings=KEY_VALUE_SETTINGS, cls=fields_command(_eval_fields))
def eval_policy(
    ctx: typer.Context,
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
    replan_every: Annotated[int | None, typer.Option(help="Actions executed per chunk [whole chunk].")] = None,
    temporal_ensemble_coeff: Annotated[
        float | None, typer.Option(help="Trained policies: ACT's temporal ensembling with this coefficient (0.01).")
    ] = None,
    steps_per_replan: Annotated[int | None, typer.Option(hidden=True, help="The old name of --replan-every.")] = None,
    temporal_ensemble: Annotated[
        float | None, typer.Option(hidden=True, help="The old name of --temporal-ensemble-coeff.")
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
    workers: Annotated[
        int | None,
        typer.Option(help="Parallel episode processes, each reusing its environment [the cores available]."),
    ] = None,
    video: Annotated[int, typer.Option(help="Write mp4 videos of the first N episodes of each task.")] = 0,
    out: Annotated[Path, typer.Option(help="Folder for eval.json, eval.png (and videos/).")] = Path("outputs/eval"),
    overwrite: Overwrite = False,
    show: PrintConfig = False,
) -> None:
    """Evaluate a policy on a task or suite of any benchmark: success per task with a 95% Wilson interval.

    Also the mean of each of the benchmark's groups, reward stages, smoothness and latency; on
    Meta-World every observation carries its task's instruction. Extra KEY=VALUE arguments set the
    execution protocol's fields (protocol.strategy=beast, inference_delay=3): what the options
    above set, by the protocol's own names.
    """
    from functools import partial

    from beast.envs.benchmark import resolve
    from beast.envs.builtin import builtin_policy, load_policy, same_policy
    from beast.envs.episode import available_cores
    from beast.envs.evaluation import EvalProtocol, evaluate
    from beast.policies.checkpoint import check_checkpoint_fits, checkpoint_observations

    given = parse_key_values(ctx.args, {"protocol": EvalProtocol}, default="protocol", command="eval")
    replan_every = renamed_value("--steps-per-replan", steps_per_replan, "--replan-every", replan_every)
    temporal_ensemble_coeff = renamed_value("--temporal-ensemble", temporal_ensemble, "--temporal-ensemble-coeff",
                                            temporal_ensemble_coeff)  # fmt: skip
    bench, tasks, _ = resolve(suite or task)
    if workers is None:  # the cores, but never more processes than episodes
        workers = max(1, min(available_cores(), len(tasks) * max(episodes, 1)))
    check_output_apart(out, {"--checkpoint": checkpoint, "--data": data}, name="--out", may_be_inside=("--checkpoint",))
    sensing = {}
    options = dict(replan_every=replan_every, inference_delay=inference_delay, latency_ms=latency_ms, strategy=strategy,
                   temporal_ensemble_coeff=temporal_ensemble_coeff, match_velocity=match_velocity)  # fmt: skip
    try:
        chunks = EvalProtocol(**options)
    except (TypeError, ValueError) as exc:  # the options' names, as the user typed them
        raise type(exc)(re.sub(r"`(\w+)`", lambda m: f"`--{m.group(1).replace('_', '-')}`", str(exc))) from None
    if given.get("protocol"):
        try:
            chunks = EvalProtocol(**{**options, **given["protocol"]})
        except (TypeError, ValueError) as exc:
            raise type(exc)(re.sub(r"`(\w+)`", r"`protocol.\1`", str(exc))) from None
        replan_every = chunks.replan_every
    if checkpoint is None and (chunks.for_trained_policies or instruction is not None):
        raise ValueError("`--temporal-ensemble-coeff`, `--match-velocity`, `--instruction`, `--inference-delay`, "
                         "`--latency-ms` and `--strategy` apply to trained policies only (--checkpoint); the built-in "
                         "policies take none of them")  # fmt: skip
    if show:
        print_config({"task": f"{bench.name}/{tasks[0]}" if len(tasks) == 1 else suite or task, "tasks": tasks,
                      "policy": None if checkpoint else policy, "checkpoint": None if checkpoint is None else
                      str(checkpoint), "episodes": episodes, "seed": seed, "workers": workers, "video": video,
                      "instruction": instruction, "data": None if data is None else str(data), "out": str(out),
                      "protocol": chunks})  # fmt: skip
        return
    protocol = chunks.record(bench.control_hz)
    if checkpoint is not None:  # the policy replans itself; the harness executes what it returns
        make_one = partial(load_policy, str(checkpoint), **chunks.policy_options(bench.control_hz))
        check_checkpoint_fits(checkpoint, bench.action_dim, bench.action_space.kind, bench.name)
        make_one()  # fail early on a bad checkpoint, before any worker starts or any file is written
        make, label, replan_every = partial(same_policy, make_one), str(checkpoint), None
        sensing = checkpoint_observations(checkpoint)
    else:
        if policy == "mean-replay" and data is None:
            raise ValueError("`--data` (demonstrations file) is required for the mean-replay policy")
        make = partial(builtin_policy, policy, benchmark=bench.name, data=str(data) if data else None,
                       replan_every=replan_every)  # fmt: skip
        make(tasks[0])  # fail early on bad arguments
        label = policy
    with output_folder(out, overwrite=overwrite, name="--out") as folder:
        result = evaluate(
            make, tasks, benchmark=bench.name, episodes=episodes, seed=seed, replan_every=replan_every,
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


@app.command("to-lerobot")
def to_lerobot(
    data: Annotated[Path, typer.Argument(help="HDF5 file written by beast record-demos.")],
    out: Annotated[Path, typer.Argument(help="Empty folder for the LeRobot v3 dataset.")],
    overwrite: Overwrite = False,
    show: PrintConfig = False,
) -> None:
    """Convert recorded demonstrations to a LeRobot v3 folder (parquet + mp4 per camera)."""
    if show:
        print_config(command_params(locals()))
        return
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
