"""Running a chunk-predicting policy step by step: replanning, continuity and temporal ensembling."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import nn

from beast.action_space import hold_action, start_action
from beast.data.chunks import move_batch

__all__ = ["ChunkExecutor"]


class ChunkExecutor:
    """Turns a model that predicts action chunks into a controller, for one robot or a batch of them.

    Every ``replan_every`` steps it predicts a chunk of T actions from the current observation
    and executes its first ``replan_every`` actions. The last executed action is passed to the
    model as ``init_action`` (before the first, the action space's start action: the pose for
    absolute actions, zero motion for deltas): BEAST fixes its first control point there, so
    consecutive chunks join without a jump. With ``temporal_ensemble_coeff`` it predicts at every
    step and executes the average of all predictions for the current step, weighted by
    ``exp(-coeff * i)`` with ``i = 0`` for the oldest (ACT's temporal ensembling).

    Two ways in: :meth:`predict_chunk` / :meth:`select_action` take one observation dict of
    NumPy arrays (the evaluation harness, a robot's control loop); :meth:`next_actions` /
    :meth:`select_action_batch` take a batch of tensors in the model's input format
    (``qpos`` (B, J), ``env_state`` or ``images``, ``task``), as the LeRobot plugin does. Both run
    the same code.

    Parameters
    ----------
    model : nn.Module
        Has ``config`` (``chunk_size``, ``obs``, ``cameras``, ``image_size``, ``action_space``) and
        ``predict_action_chunk(batch, init_action, return_valid=True) -> ((B, T, D), (B,))``: raw
        actions and whether each chunk is valid. An invalid chunk (a FAST sequence that does not
        decode) is never executed: the executor holds still for that chunk instead
        (:func:`~beast.action_space.hold_action` of the last executed or start action) and counts
        it in :attr:`invalid_chunks`.
    replan_every : int, optional
        Actions executed per chunk; default the whole chunk.
    temporal_ensemble_coeff : float, optional
        Enables temporal ensembling (implies replanning every step).
    match_velocity : bool
        Also pass the velocity of the last two executed actions as ``init_velocity``
        (``model.config.control_hz``): BEAST then fixes its second control point too, so the
        velocity is continuous across chunks (C1) as well as the position.
    start_action : callable, optional
        ``start_action(batch) -> (B, D)``: the action before the first of an episode, in the
        model's action units (default: :func:`~beast.action_space.start_action` of the config's
        action space on ``batch["qpos"]``; the LeRobot plugin passes its standardised one).

    It follows the evaluation harness's ``Policy`` protocol (``reset``, ``predict_chunk``) and
    LeRobot's ``select_action`` (one action per call, for a robot's control loop). An
    observation is a dict with ``qpos``, ``env_state`` or ``images[camera]`` (H, W, 3) uint8, and
    optionally ``task``: the instruction for language-conditioned policies.
    """

    def __init__(
        self,
        model: nn.Module,
        *,
        replan_every: int | None = None,
        temporal_ensemble_coeff: float | None = None,
        match_velocity: bool = False,
        start_action: Callable[[dict[str, Any]], torch.Tensor] | None = None,
    ) -> None:
        cfg = model.config
        if replan_every is not None and not 1 <= replan_every <= cfg.chunk_size:
            raise ValueError(f"`replan_every` expected in [1, {cfg.chunk_size}], got {replan_every}")
        if temporal_ensemble_coeff is not None and not math.isfinite(temporal_ensemble_coeff):
            raise ValueError(f"`temporal_ensemble_coeff` expected a finite number, got {temporal_ensemble_coeff}")
        self.model = model.eval()
        self.replan_every = 1 if temporal_ensemble_coeff is not None else (replan_every or cfg.chunk_size)
        self.temporal_ensemble_coeff = temporal_ensemble_coeff
        self.match_velocity = match_velocity
        self.start_action = start_action or self._start_action
        self.invalid_chunks = 0  # over the executor's life, across episodes
        self.reset()

    @property
    def device(self) -> torch.device:
        """Where the model is (observations of the NumPy path go there)."""
        return next(self.model.parameters()).device

    def reset(self) -> None:
        """Forget the previous episode (call at every reset of the environment)."""
        self.last_action: torch.Tensor | None = None  # (B, D) float64, the last executed actions
        self._velocity: torch.Tensor | None = None  # (B, D) of the last two executed actions, units per second
        self._queue: deque[torch.Tensor] = deque()  # (B, D) actions still to execute
        self._served: deque[torch.Tensor] = deque(maxlen=2)  # (B, D) the last two select_action returned
        self._history: deque[tuple[int, torch.Tensor]] = deque()  # (start step, chunk) for ensembling
        self._t = 0

    def _start_action(self, batch: dict[str, Any]) -> torch.Tensor:
        cfg = self.model.config
        return start_action(cfg.action_space, batch["qpos"], cfg.action_dim)

    def _batch(self, obs: dict[str, Any]) -> dict[str, torch.Tensor]:
        cfg = self.model.config
        qpos = np.asarray(obs["qpos"], dtype=np.float32)
        if qpos.shape != (cfg.state_dim,):
            raise ValueError(f"`obs['qpos']` expected shape ({cfg.state_dim},), got {qpos.shape}")
        batch = {"qpos": torch.from_numpy(qpos)[None]}
        if cfg.obs == "state":
            env = np.asarray(obs["env_state"], dtype=np.float32)
            if env.shape != (cfg.env_state_dim,):
                raise ValueError(f"`obs['env_state']` expected shape ({cfg.env_state_dim},), got {env.shape}")
            batch["env_state"] = torch.from_numpy(env)[None]
        else:
            images = obs.get("images", {})
            frames = []
            for cam in cfg.cameras:
                if cam not in images:
                    raise ValueError(f"`obs['images']` expected camera {cam!r}, got {sorted(images)}")
                frame = np.asarray(images[cam])
                want = (*cfg.image_size, 3)
                if frame.shape != want:
                    raise ValueError(f"`obs['images'][{cam!r}]` expected shape {want}, got {frame.shape}")
                frames.append(frame)
            batch["images"] = torch.from_numpy(np.stack(frames)).permute(0, 3, 1, 2)[None]  # (1, C, 3, H, W)
        if obs.get("task") is not None:
            batch["task"] = [str(obs["task"])]
        return move_batch(batch, self.device)

    def predict_chunks(self, batch: dict[str, Any]) -> torch.Tensor:
        """(B, T, D) float64: the model's whole chunks from the last executed actions (or the start), nothing executed.

        Invalid chunks are replaced by holding still (see the class docstring).
        """
        cfg = self.model.config
        B = len(batch["qpos"])
        if self.last_action is not None and len(self.last_action) != B:
            self.reset()  # another number of robots: a new episode for all of them
        init = self.last_action
        if init is None:  # nothing executed yet: the action space decides (the pose, or zero motion)
            init = self.start_action(batch).to(batch["qpos"].device, torch.float64)
        kwargs = {"init_action": init.float()}
        if self.match_velocity and self._velocity is not None:
            kwargs["init_velocity"] = self._velocity.float()
        chunks, valid = self.model.predict_action_chunk(batch, **kwargs, return_valid=True)
        chunks = chunks.to(torch.float64)
        if not bool(valid.all()):
            self.invalid_chunks += int((~valid).sum())
            hold = hold_action(cfg.action_space, init.clone())  # (B, D)
            chunks[~valid] = hold[~valid, None, :]
        return chunks

    def next_actions(self, batch: dict[str, Any]) -> torch.Tensor:
        """The actions to execute now for a batch of observations, (B, replan_every, D) (one step when ensembling).

        ``batch`` is in the model's input format (tensors on any device). Returns float64 on the
        executor's device, in the model's action units.
        """
        chunk = self.predict_chunks(batch)  # (B, T, D)
        if self.temporal_ensemble_coeff is None:
            out = chunk[:, : self.replan_every]
        else:
            T = chunk.shape[1]
            self._history.append((self._t, chunk))
            while self._history and self._history[0][0] + T <= self._t:
                self._history.popleft()
            preds = torch.stack([c[:, self._t - start] for start, c in self._history])  # (K, B, D), oldest first
            weights = torch.exp(
                -self.temporal_ensemble_coeff * torch.arange(len(preds), dtype=torch.float64, device=preds.device)
            )
            out = ((weights[:, None, None] * preds).sum(0) / weights.sum())[:, None]
        self.commit(out)
        return out

    def commit(self, actions: torch.Tensor) -> None:
        """Record that ``actions`` (B, k, D), in the model's action units, were executed (k >= 1), in order.

        The next chunk then continues from the last of them (and, with ``match_velocity``, from the
        velocity of the last two). :meth:`next_actions` calls it on what it returns; a caller that runs
        whole chunks itself (LeRobot's chunk runners, which call ``predict_action_chunk`` and execute
        its first ``n_action_steps`` actions) calls it with the part it executes. Actions still queued
        for :meth:`select_action` are dropped.
        """
        if actions.ndim != 3 or actions.shape[1] < 1:
            raise ValueError(f"`actions` expected shape (B, k >= 1, D), got {tuple(actions.shape)}")
        actions = actions.to(torch.float64)
        if self.last_action is not None and len(self.last_action) != len(actions):
            self.reset()
        self._queue.clear()  # whatever was planned before these is superseded
        self._served.clear()
        self._t += actions.shape[1]
        previous = actions[:, -2] if actions.shape[1] > 1 else self.last_action
        if self.match_velocity and previous is not None:
            self._velocity = (actions[:, -1] - previous) * self.model.config.control_hz
        self.last_action = actions[:, -1]

    def select_action_batch(self, batch: dict[str, Any]) -> torch.Tensor:
        """One action per robot (B, D) for this control step, replanning when the current chunk is used up."""
        if not self._queue:
            if self._served:  # what was executed, also when the queue was cleared before its end (LeRobot's drop)
                self.last_action = self._served[-1]
                if self.match_velocity and len(self._served) == 2:
                    self._velocity = (self._served[1] - self._served[0]) * self.model.config.control_hz
            self._queue.extend(self.next_actions(batch).unbind(1))
        action = self._queue.popleft()
        self._served.append(action)
        return action

    def predict_chunk(self, obs: dict[str, Any]) -> np.ndarray:
        """The next actions to execute, (replan_every, D) raw actions (one row when ensembling)."""
        return self.next_actions(self._batch(obs))[0].cpu().numpy()

    def select_action(self, obs: dict[str, Any]) -> np.ndarray:
        """One action (D,) for this control step, replanning when the current chunk is used up."""
        return self.select_action_batch(self._batch(obs))[0].cpu().numpy()
