"""``beast train``: one training loop for every policy, resumable, single- or multi-process.

(One module above 500 lines, for a reason: the loop, its exact resume and its distributed set-up
share the run's state step by step, and are read together; the run folder's files are in
:mod:`beast.policies.run_folder`, the data loading in :mod:`beast.data.loader`.)

Multi-GPU and multi-node runs go through ``torchrun`` (PyTorch's DDP launcher): started by
``torchrun --nproc_per_node K -m beast.cli train ...``, each process trains on its own
batches, gradients are averaged by ``DistributedDataParallel``, and rank 0 writes the files.

Data: batches are read and assembled by DataLoader workers (``train.num_workers``); camera
frames are decoded into memory when they fit ``train.image_cache_gb``, else read per batch.

Reproducibility: the batch of step ``s`` (:class:`beast.data.loader.StepBatchSampler`: epoch
permutations sharded across ranks, augmentation seeded by the step) and the random numbers of
the model (dropout, the CVAE sample) depend only on ``(seed, s, rank)``, so a resumed run
continues exactly like an uninterrupted one on the same device, with any number of workers.
"""

from __future__ import annotations

import json
import logging
import math
import os
import shutil
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch import nn

from beast import _arrays as xp
from beast._io import check_output_target, exclusive_output
from beast._progress import JobProgress
from beast.data import ChunkDataset, cache_images, load_demonstrations, read_action_space
from beast.data.chunks import move_batch
from beast.data.episodes import camera_names
from beast.data.fingerprint import data_fingerprint, fingerprint_changes
from beast.data.loader import StepBatchSampler, default_workers, make_loader, unwrap_worker_error
from beast.errors import MissingDependencyError
from beast.policies.base import backbone_split
from beast.policies.registry import POLICIES, build_policy, fit_tokenizer, load_policy_tokenizer
from beast.policies.run_folder import (
    CONFIG_FILE,
    LOSS_PLOT,
    TOKENIZER_DIR,
    latest_checkpoint,
    load_training_state,
    load_weights,
    read_json_file,
    read_metrics,
    read_run_config,
    save_checkpoint,
    update_train_config,
    write_metrics,
    write_new_run,
)
from beast.training.config import TrainConfig
from beast.training.step import adamw_options, autocast_for, lr_factor, train_step

__all__ = ["RESUMABLE_FIELDS", "TrainResult", "lr_factor", "train"]

logger = logging.getLogger(__name__)

VAL_SAMPLES = 256


@dataclass
class TrainResult:
    out_dir: Path
    step: int
    final_loss: float
    wall_seconds: float
    history: list[dict[str, float]] = field(default_factory=list)


def _param_groups(model: nn.Module, cfg: TrainConfig, *, legacy: bool = False) -> list[dict[str, Any]]:
    """AdamW's groups: ``lr`` for the network, ``lr_backbone`` for its backbones (:func:`backbone_split`).

    ``legacy``: the rule of runs made before it (only a top-level ``backbone``), so that their
    ``optimizer.pt`` still loads on resume.
    """
    if legacy:
        backbone = [p for n, p in model.named_parameters() if n.startswith("backbone.")]
        rest = [p for n, p in model.named_parameters() if not n.startswith("backbone.")]
    else:
        backbone, rest = backbone_split(model.named_parameters())
    groups = [{"params": rest, "lr": cfg.lr, "base_lr": cfg.lr}]
    if backbone:
        groups.append({"params": backbone, "lr": cfg.lr_backbone, "base_lr": cfg.lr_backbone})
    return groups


def plot_losses(rows: list[dict[str, float]], path: Path) -> bool:
    """Loss curve PNG from the metrics rows; ``False`` when matplotlib is not installed."""
    try:
        from beast._plotting import pyplot

        plt = pyplot("the loss curve")
    except MissingDependencyError:
        return False
    fig, ax = plt.subplots(figsize=(7, 4))
    steps = [r["step"] for r in rows]
    for key in ("loss", "l1", "val_l1"):
        pts = [(r["step"], r[key]) for r in rows if key in r]
        if pts:
            ax.plot(*zip(*pts, strict=True), label=key, marker="o" if key.startswith("val") else None)
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_title(f"training loss ({int(max(steps, default=0))} steps)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def train(
    policy: str,
    data: str | Path,
    out_dir: str | Path,
    *,
    policy_config: Any = None,
    train_config: TrainConfig | None = None,
    resume: bool = False,
    steps: int | None = None,
    progress: bool = True,
    overwrite: bool = False,
    resume_changes: Mapping[str, Any] | None = None,
    allow_data_change: bool = False,
) -> TrainResult:
    """Train ``policy`` on the demonstrations ``data`` into ``out_dir``.

    Parameters
    ----------
    policy : str
        A name of :data:`beast.policies.POLICIES`.
    data : path
        ACT-layout HDF5 (file or folder) or a LeRobot v3 folder.
    out_dir : path
        Run folder (layout: :mod:`beast.policies.run_folder`); must not hold a run unless ``resume``.
    policy_config, train_config
        From :func:`beast.training.make_configs`. The data's dimensions (joint, object-pose,
        action, image sizes), its action space and its instructions replace those fields of
        ``policy_config``.
    resume : bool
        Continue the run in ``out_dir`` from its newest checkpoint with its saved configs.
    steps : int, optional
        Total steps (with ``resume``: extend or shorten the saved schedule's end).
    overwrite : bool
        A new run into a non-empty ``out_dir`` replaces its contents (refused otherwise).
    resume_changes : mapping, optional
        With ``resume``: training-config fields to change that do not change what the run
        computes (:data:`RESUMABLE_FIELDS`: logging, checkpointing, workers, threads); any other
        field raises ``ValueError`` naming it.
    allow_data_change : bool
        With ``resume``: continue although the data's fingerprint
        (:func:`~beast.data.fingerprint.data_fingerprint`, recorded by the new run) differs.
        Data of other dimensions (joints, object pose, actions, images) is refused either way.

    Everything (configs, data, tokenizer, model) is checked before the first file is written.
    A new run that fails before its first checkpoint removes what it wrote; after that the
    newest checkpoint stays, and ``resume=True`` continues from it. The run folder is locked
    while it is written (:func:`~beast._io.exclusive_output`): a second ``train`` into it is
    refused, naming the first one's pid.
    """
    out = Path(out_dir)
    rank = int(os.environ.get("RANK", 0))
    if resume_changes and not resume:
        raise ValueError("`resume_changes` applies to resume=True only; a new run takes them in train_config")
    with exclusive_output(out, name="out_dir") if rank == 0 else nullcontext():
        return _train(
            policy, data, out, policy_config, train_config, resume, steps, progress, overwrite,
            dict(resume_changes or {}), allow_data_change,
        )  # fmt: skip


# Training-config fields a resumed run may change: none of them changes what the run computes.
RESUMABLE_FIELDS = frozenset(
    {"steps", "stop_at", "log_every", "save_every", "val_every", "keep_checkpoints", "num_workers",
     "prefetch_factor", "num_threads", "image_cache", "image_cache_gb"}
)  # fmt: skip


def _train(
    policy: str,
    data: str | Path,
    out: Path,
    policy_config: Any,
    train_config: TrainConfig | None,
    resume: bool,
    steps: int | None,
    progress: bool,
    overwrite: bool,
    resume_changes: dict[str, Any],
    allow_data_change: bool,
) -> TrainResult:
    rank, world = int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1))
    local_rank = int(os.environ.get("LOCAL_RANK", 0))
    policy_config, cfg = _resolve_configs(policy, out, policy_config, train_config, resume, steps, overwrite)
    if resume_changes:
        refused = sorted(set(resume_changes) - RESUMABLE_FIELDS)
        if refused:
            raise ValueError(
                f"--resume continues with the run's saved configuration; {', '.join(f'train.{k}' for k in refused)} "
                f"would change what it computes. Fields that may change on resume: "
                f"{', '.join(f'train.{k}' for k in sorted(RESUMABLE_FIELDS))}"
            )
        cfg = TrainConfig.from_dict({**cfg.to_dict(), **resume_changes}, source="resume_changes")
    fingerprint = data_fingerprint(data) if rank == 0 else None
    if resume and rank == 0:
        saved = read_run_config(out).get("data_fingerprint")
        changes = fingerprint_changes(saved, fingerprint) if isinstance(saved, dict) else []
        if changes and not allow_data_change:
            raise ValueError(
                f"`data` {data} is not the data {out} was trained on so far ({'; '.join(changes)}): resume with "
                "that data, or pass allow_data_change=True (--allow-data-change) to continue on this"
            )
    if cfg.num_threads:
        torch.set_num_threads(cfg.num_threads)
    device = xp.available_device(cfg.device, local_rank, argument="train.device")
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
    if device.type == "cuda":
        torch.cuda.set_device(device)
    run = _prepare_data(data, policy_config, cfg, resume)
    state = _build_state(run, cfg, out, resume, device)
    if state.start == 0 and not resume and rank == 0:  # a new run: its files, before the first step
        if overwrite and out.is_dir():
            shutil.rmtree(out)
        write_new_run(
            out, policy_config=run.policy_config, train_config=cfg, data=data, tokenizer=state.tokenizer,
            episodes={"train": len(run.train_set.episodes), "val": cfg.val_episodes}, stats=state.stats,
            data_fingerprint=fingerprint,
        )  # fmt: skip
    if resume and rank == 0 and (steps is not None or resume_changes or allow_data_change):
        update_train_config(out, cfg, data_fingerprint=fingerprint)
    return _loop(policy, run, state, cfg, out, device, rank, world, fresh=not resume, progress=progress)


def _resolve_configs(
    policy: str,
    out: Path,
    policy_config: Any,
    train_config: TrainConfig | None,
    resume: bool,
    steps: int | None,
    overwrite: bool,
) -> tuple[Any, TrainConfig]:
    """The policy and training configs of a new run (checked) or of the run being resumed (read back)."""
    if resume:
        saved = read_run_config(out)
        if saved["policy"]["type"] != policy:
            raise ValueError(f"`policy` expected {saved['policy']['type']!r} to resume {out}, got {policy!r}")
        spec = POLICIES[policy]
        policy_config = spec.config_class.from_dict(saved["policy"], source=str(out / CONFIG_FILE))
        train_config = TrainConfig.from_dict(saved["train"], source=str(out / CONFIG_FILE))
    else:
        if (out / CONFIG_FILE).exists() and not overwrite:
            raise ValueError(f"`out_dir` {out} already holds a run: pass resume=True (--resume) or another folder")
        check_output_target(out, overwrite=overwrite, name="out_dir")
        spec = POLICIES[policy] if policy in POLICIES else None
        if spec is None:
            raise ValueError(f"`policy` expected one of {sorted(POLICIES)}, got {policy!r}")
        if policy_config is None or train_config is None:
            raise ValueError("`policy_config` and `train_config` are required for a new run (see make_configs)")
    if not isinstance(train_config, TrainConfig):
        raise TypeError(f"`train_config` expected a TrainConfig, got {type(train_config).__name__}")
    if not isinstance(policy_config, spec.config_class):
        raise TypeError(f"`policy_config` expected a {spec.config_class.__name__}, got {type(policy_config).__name__}")
    cfg = train_config if steps is None else TrainConfig.from_dict({**train_config.to_dict(), "steps": steps})
    return policy_config, cfg


@dataclass
class _Data:
    """What a run trains on: the policy config completed from the data, the train and validation samples."""

    policy_config: Any
    train_set: ChunkDataset
    val_set: ChunkDataset | None


def _prepare_data(data: str | Path, policy_config: Any, cfg: TrainConfig, resume: bool) -> _Data:
    """Load the episodes, split off the validation ones, and fill the data's fields into a new run's config."""
    cameras = policy_config.cameras if policy_config.obs == "pixels" else ()
    _check_cameras(data, cameras)
    episodes = load_demonstrations(data, cameras=cameras, images="lazy")
    # What the actions are: stored with the run once, then read from it (the data may not say).
    action_space = policy_config.action_space if resume else read_action_space(data)
    if cameras:  # pixel policies never read the object pose (tasks with different poses can then mix)
        episodes = [replace(ep, env_state=None) for ep in episodes]
        if cfg.image_cache != "lazy":
            limit = cfg.image_cache_gb if cfg.image_cache == "auto" else None
            cached = cache_images(episodes, limit)
            logger.info("camera frames %s", "decoded into memory" if cached else "read lazily per batch")
    if resume:  # the run's data, or data of its sizes: nothing else fits its model
        first = episodes[0]
        sizes = {"state_dim": first.qpos.shape[1], "env_state_dim": 0 if first.env_state is None else
                 first.env_state.shape[1], "action_dim": first.action.shape[1]}  # fmt: skip
        if cameras:
            sizes["image_size"] = tuple(first.images[cameras[0]].shape[1:3])
        trained = {k: getattr(policy_config, k) for k in sizes}
        if trained != sizes:
            show = lambda d: ", ".join(f"{k} {v}" for k, v in d.items())  # noqa: E731
            raise ValueError(
                f"`data` {data} has {show(sizes)}; the run was trained on {show(trained)}: resume it with its own data"
            )
    if cfg.val_episodes >= len(episodes):
        raise ValueError(f"`val_episodes` expected < {len(episodes)} episodes in {data}, got {cfg.val_episodes}")
    split = len(episodes) - cfg.val_episodes
    train_set = ChunkDataset(episodes[:split], policy_config.chunk_size, cameras=cameras, action_space=action_space)
    val_set = None
    if cfg.val_episodes:
        val_set = ChunkDataset(episodes[split:], policy_config.chunk_size, cameras=cameras, action_space=action_space)
    if cameras and cfg.random_shift:
        h, w = train_set.image_size
        if cfg.random_shift > min(h, w) // 4:
            raise ValueError(
                f"`train.random_shift` expected at most {min(h, w) // 4} pixels (a quarter of the {h}x{w} images of "
                f"{data}), got {cfg.random_shift}"
            )
    if policy_config.obs == "state" and train_set.env_state_dim == 0:
        have = camera_names(data)
        hint = (
            f"train on its cameras instead: policy.obs=pixels policy.cameras={json.dumps(have)}"
            if have
            else "it has no cameras either, so record the object pose with the demonstrations"
        )
        raise ValueError(
            f"`data` {data}: policy.obs='state' reads the object pose (LeRobot feature "
            f"`observation.environment_state`, HDF5 `observations/env_state`), which these episodes lack; {hint}"
        )
    if not resume:
        changes = dict(
            state_dim=train_set.state_dim,
            env_state_dim=train_set.env_state_dim,
            action_dim=train_set.action_dim,
            action_space=action_space,
        )
        if cameras:
            changes["image_size"] = train_set.image_size
        changes.update(policy_config.language_from_data(train_set.tasks))
        policy_config = policy_config.updated(**changes)
    return _Data(policy_config, train_set, val_set)


@dataclass
class _State:
    """What the loop updates, built new or restored from the newest checkpoint."""

    model: nn.Module
    tokenizer: Any
    stats: dict[str, dict[str, Any]]
    optimizer: torch.optim.Optimizer
    scaler: torch.amp.GradScaler
    autocast: Any
    scale_loss: bool
    ema: Any = None
    start: int = 0
    seconds_before: float = 0.0


def _build_state(run: _Data, cfg: TrainConfig, out: Path, resume: bool, device: torch.device) -> _State:
    """Tokenizer (fitted, or the run's), model, EMA, optimiser and loss scaler; restored when resuming."""
    torch.manual_seed(cfg.seed)
    config = run.policy_config
    tokenizer = load_policy_tokenizer(config, out / TOKENIZER_DIR) if resume else fit_tokenizer(config, run.train_set)
    model = build_policy(config, tokenizer)
    stats = run.train_set.stats()
    model.set_normalization(stats)
    model.to(device)
    ema = None
    if cfg.ema_decay is not None:
        from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

        ema = AveragedModel(model, multi_avg_fn=get_ema_multi_avg_fn(cfg.ema_decay), use_buffers=True)
    optimizer = torch.optim.AdamW(
        _param_groups(model, cfg), betas=cfg.betas, weight_decay=cfg.weight_decay, **adamw_options(cfg)
    )
    autocast, scale_loss = autocast_for(cfg.amp, device)
    scaler = torch.amp.GradScaler(device.type, enabled=scale_loss)
    state = _State(model, tokenizer, stats, optimizer, scaler, autocast, scale_loss, ema)
    ckpt = latest_checkpoint(out) if resume else None
    if ckpt is not None:  # a run killed before its first checkpoint starts again from step 0
        load_weights(model, ckpt / "model.safetensors")
        opt_state = load_training_state(ckpt / "optimizer.pt", device)
        saved = [len(g["params"]) for g in opt_state["optimizer"].get("param_groups", [])]
        if saved != [len(g["params"]) for g in optimizer.param_groups]:  # a run made with the older grouping
            legacy = _param_groups(model, cfg, legacy=True)
            if saved == [len(g["params"]) for g in legacy]:
                optimizer = torch.optim.AdamW(
                    legacy, betas=cfg.betas, weight_decay=cfg.weight_decay, **adamw_options(cfg)
                )
                state.optimizer = optimizer
        optimizer.load_state_dict(opt_state["optimizer"])
        if opt_state.get("scaler"):
            scaler.load_state_dict(opt_state["scaler"])
        resumed = read_json_file(ckpt / "trainer_state.json")
        if ema is not None:
            load_weights(ema.module, ckpt / "ema.safetensors")
            ema.n_averaged.fill_(resumed.get("ema_n_averaged", 0))
        state.start, state.seconds_before = resumed["step"], resumed.get("train_seconds", 0.0)
    return state


def _loop(
    policy: str,
    run: _Data,
    state: _State,
    cfg: TrainConfig,
    out: Path,
    device: torch.device,
    rank: int,
    world: int,
    *,
    fresh: bool,
    progress: bool,
) -> TrainResult:
    """Steps ``state.start .. cfg.steps``: batches, optimiser updates, logging, validation, checkpoints."""
    model, optimizer, scaler, ema, start = state.model, state.optimizer, state.scaler, state.ema, state.start
    train_set, val_set = run.train_set, run.val_set
    net: nn.Module = model
    if world > 1:
        net = nn.parallel.DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None)
    history = read_metrics(out, start) if rank == 0 else []
    n_params = sum(p.numel() for p in model.parameters())
    logger.info("%s: %.2fM parameters, %d train samples, world size %d", policy, n_params / 1e6, len(train_set), world)

    def save(step: int) -> None:
        if rank != 0:
            return
        extra = {
            "ema_n_averaged": int(ema.n_averaged) if ema is not None else 0,
            "world_size": world,
            "train_seconds": state.seconds_before + time.perf_counter() - t0,  # over every resume
        }
        save_checkpoint(
            out, step, model, optimizer, extra, ema=ema.module if ema is not None else None,
            scaler_state=scaler.state_dict() if state.scale_loss else None, keep=cfg.keep_checkpoints,
        )  # fmt: skip

    end = cfg.steps if cfg.stop_at is None else min(cfg.stop_at, cfg.steps)  # the schedule still spans cfg.steps
    sampler = StepBatchSampler(
        len(train_set), cfg.batch_size, cfg.seed, start, end, rank=rank, world_size=world
    )  # fmt: skip
    workers = cfg.num_workers if cfg.num_workers is not None else default_workers(train_set)
    loader = make_loader(
        train_set, sampler, seed=cfg.seed, num_workers=workers, pin_memory=device.type == "cuda",
        prefetch_factor=cfg.prefetch_factor, shift=cfg.random_shift,
    )  # fmt: skip
    bar = JobProgress(f"train {policy}", cfg.steps, start=start, enabled=progress and rank == 0)
    window: dict[str, list[float]] = {}
    t0, last_log_time, last_log_step = time.perf_counter(), time.perf_counter(), start
    loss_value = float("nan")
    with _discard_unless_checkpointed(out, enabled=fresh and rank == 0), _worker_errors_unwrapped():
        for step, batch in zip(range(start, end), loader, strict=True):
            loss, info, grad_norm = train_step(state, net, move_batch(batch, device), cfg, step, rank)
            factor = lr_factor(step, cfg)
            loss_value = float(loss.detach())
            if not math.isfinite(loss_value):
                raise FloatingPointError(f"loss became {loss_value} at step {step + 1}; the last checkpoint is intact")
            for k, v in {"loss": loss_value, **info, "grad_norm": float(grad_norm)}.items():
                window.setdefault(k, []).append(v)
            done = step + 1
            if done % cfg.log_every == 0 or done == end:
                row = {k: float(np.mean(v)) for k, v in window.items()}
                if world > 1:
                    means = torch.tensor(list(row.values()), dtype=torch.float64, device=device)
                    dist.all_reduce(means)
                    row = dict(zip(row, (means / world).tolist(), strict=True))
                now = time.perf_counter()
                row.update(step=done, lr=cfg.lr * factor, steps_per_s=(done - last_log_step) / (now - last_log_time))
                last_log_time, last_log_step, window = now, done, {}
                if val_set is not None and (done % cfg.val_every == 0 or done == end):
                    row["val_l1"] = _validate(model, val_set, device, state.autocast, cfg.seed)
                history.append(row)
                if rank == 0:
                    write_metrics(out, history)
                info = f"loss {row['loss']:.4f}  {row['steps_per_s']:.1f} steps/s"
                bar.update(done, info + (f"  val_l1 {row['val_l1']:.4f}" if "val_l1" in row else ""))
            if done % cfg.save_every == 0 or done == end:
                save(done)
    bar.close()
    wall = time.perf_counter() - t0
    if rank == 0 and history:
        plot_losses(history, out / LOSS_PLOT)
    if world > 1:
        dist.barrier()
    return TrainResult(out, end, loss_value, wall, history)


def _check_cameras(data: str | Path, cameras: tuple[str, ...]) -> None:
    """Every camera a pixel policy asks for is in ``data``, or one error naming the ones it has."""
    if not cameras:
        return
    have = camera_names(data)
    missing = [c for c in cameras if c not in have]
    if missing:
        fix = f"set policy.cameras to some of {json.dumps(have)}" if have else "record demonstrations with cameras"
        raise ValueError(
            f"`data` {data}: policy.cameras {list(cameras)} includes {missing}, which it lacks (it has "
            f"{have or 'no cameras'}); {fix}"
        )


@torch.no_grad()
def _validate(model: nn.Module, val_set: ChunkDataset, device: torch.device, autocast: Any, seed: int) -> float:
    """Mean L1 of the predicted chunks on fixed held-out samples (eval mode, fixed CVAE noise).

    The policy's ``l1_actions`` when it reports one (BEAST: decoded actions, whatever the
    training loss), else its reconstruction ``l1``.
    """
    model.eval()
    rows = np.random.default_rng([seed, 2**31]).permutation(len(val_set))[:VAL_SAMPLES]
    state = torch.random.get_rng_state()
    torch.manual_seed(seed)
    values = []
    for part in np.array_split(rows, max(1, len(rows) // 64)):
        batch = move_batch(val_set.batch(part), device)
        with autocast:
            _, info = model(batch)
        values.append(info.get("l1_actions", info["l1"]) * len(part))
    torch.random.set_rng_state(state)
    return float(sum(values) / len(rows))


@contextmanager
def _worker_errors_unwrapped() -> Iterator[None]:
    """A DataLoader worker's error as the worker raised it (its file and frame), not PyTorch's wrapper."""
    try:
        yield
    except Exception as exc:
        original = unwrap_worker_error(exc)
        if original is exc:
            raise
        raise original from None


@contextmanager
def _discard_unless_checkpointed(out: Path, *, enabled: bool) -> Iterator[None]:
    """A new run that fails before its first checkpoint leaves no run folder behind."""
    try:
        yield
    except BaseException:
        if enabled and latest_checkpoint(out) is None:
            shutil.rmtree(out, ignore_errors=True)
        raise
