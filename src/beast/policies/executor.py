"""Running a chunk-predicting policy: the one chunk request, and the schedules on top of it.

:func:`request_chunk` is the single place where a chunk is asked for: the start action and
velocity it continues, the committed prefix under an inference delay, BEAST's correction or RTC
guidance, and the hold that replaces a chunk that does not decode. :class:`ChunkExecutor` runs the
schedules on top of it (every-k replanning, temporal ensembling, asynchronous with a delay); the
evaluation harness, ``load_trained_policy``, the LeRobot plugin (``select_action`` and
``predict_action_chunk``) and ``pi0_beast`` all go through them.

Time convention: velocities are in action units per second (``control_hz``), and a chunk of
``chunk_size`` actions spans ``chunk_size / control_hz`` seconds.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from typing import Any, Literal, get_args

import numpy as np
import torch
from torch import nn

from beast.action_space import hold_action, start_action
from beast.data.chunks import move_batch
from beast.policies.base import capabilities_of

__all__ = ["STRATEGIES", "ChunkExecutor", "Strategy", "request_chunk"]

Strategy = Literal["naive", "ensemble", "beast", "rtc"]  # what happens at the switch to a new chunk (the one list)
STRATEGIES: tuple[str, ...] = get_args(Strategy)


def request_chunk(
    model: Any,
    batch: dict[str, Any],
    init_action: torch.Tensor,
    *,
    init_velocity: torch.Tensor | None = None,
    committed: torch.Tensor | None = None,
    previous: torch.Tensor | None = None,
    strategy: str = "naive",
    leftover: torch.Tensor | None = None,
    motionless: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """One chunk from ``model``: ``(chunks (B, T, D) float64, valid (B,))``, in the model's action units.

    Parameters
    ----------
    model
        Has ``config`` (``chunk_size``, ``control_hz``, ``action_space``), ``predict_action_chunk(batch,
        init_action=, return_valid=True, ...)`` and, optionally, ``capabilities``
        (:class:`~beast.policies.base.ChunkCapabilities`: a ``tokenizer`` that continues chunks for
        ``strategy="beast"``, guidance for ``"rtc"``, the delay it reads committed actions for).
    batch : dict
        The observations, in the model's input format.
    init_action : (B, D)
        The action the chunk continues (its first control point for BEAST): the last executed
        one, or the action space's start action before the first.
    init_velocity : (B, D), optional
        Units per second: the model also matches it at the start (C1, ``match_velocity``).
    committed : (B, d, D), optional
        Actions that run while this inference takes (the inference delay): a network trained for
        delay reads them, and ``strategy="beast"`` makes the chunk pass through the last of them,
        with its velocity, at its step ``d``.
    previous : (B, D), optional
        The executed action before ``init_action`` (``committed`` empty) or before the committed ones
        (``d == 1``): what the velocity at the switch is measured from where ``committed`` has fewer
        than two actions. Without it (and fewer than two committed) the correction is C0 only.
    strategy : {"naive", "ensemble", "beast", "rtc"}
        ``beast`` corrects the decoded chunk (:meth:`~beast.BeastTokenizer.continue_actions`);
        ``rtc`` guides the sampling towards ``leftover`` (the previous chunk from this step on).
    motionless : (B, D), optional
        Zero motion in the model's action units (delta actions), for the hold; default zeros.

    Returns
    -------
    chunks, valid
        A chunk that does not decode (``valid`` False) is replaced by holding still
        (:func:`~beast.action_space.hold_action` of ``init_action``): it is never executed.
    """
    cfg = model.config
    steps = 0 if committed is None else int(committed.shape[1])
    kwargs: dict[str, Any] = {"init_action": init_action.float()}
    if init_velocity is not None:
        kwargs["init_velocity"] = init_velocity.float()
    if capabilities_of(model).max_delay and committed is not None:  # trained for delay: reads what is committed
        kwargs["committed"] = committed.float()
    if strategy == "rtc" and steps and leftover is not None:
        kwargs["guide"] = (leftover.float(), steps)  # the leftover, its first `steps` committed
    chunks, valid = model.predict_action_chunk(batch, **kwargs, return_valid=True)
    chunks = chunks.to(torch.float64)
    if strategy == "beast":  # C0 and C1 at the switch: through the last committed action, with its velocity
        last = init_action if not steps else committed[:, -1]
        before = committed[:, -2] if steps >= 2 else previous
        if steps or before is not None:  # (the first chunk of an episode has nothing to continue)
            velocity = None if before is None else (last - before) * cfg.control_hz
            chunks = model.tokenizer.continue_actions(
                chunks, last.to(torch.float64), init_velocity=velocity, init_step=steps,
                duration=cfg.chunk_size / cfg.control_hz,
            )  # fmt: skip
    valid = valid.to(chunks.device)
    if not bool(valid.all()):
        hold = hold_action(cfg.action_space, init_action.to(torch.float64).clone(),
                           None if motionless is None else motionless.to(chunks.device, torch.float64))  # fmt: skip
        chunks[~valid] = hold[~valid, None, :]
    return chunks, valid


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
        ACT's temporal ensembling with this coefficient, a prediction every step: the same as
        ``strategy="ensemble", ensemble_coeff=coeff, replan_every=1`` (one switch; this name is
        kept as its alias).
    match_velocity : bool
        Also pass the velocity of the last two executed actions as ``init_velocity``
        (``model.config.control_hz``): BEAST then fixes its second control point too, so the
        velocity is continuous across chunks (C1) as well as the position.
    start_action : callable, optional
        ``start_action(batch) -> (B, D)``: the action before the first of an episode, in the
        model's action units (default: :func:`~beast.action_space.start_action` of the config's
        action space on ``batch["qpos"]``; the LeRobot plugin passes its standardised one).
    inference_delay : int
        Control steps an inference takes (0: instant). As on a robot that computes the next
        chunk while the current one runs: the request is made ``inference_delay`` steps before
        the current chunk's ``replan_every`` actions run out, from the observation of that step,
        and the new chunk takes over when they have run out; the ``inference_delay`` actions in
        between are the current chunk's (committed). The episode's first chunk is waited for.
        A new chunk runs from its step ``inference_delay`` for ``replan_every`` actions, or to its end
        (whole chunks: ``chunk_size - inference_delay``). Needs :meth:`select_action` (one action
        per step) and ``inference_delay`` below both that and ``replan_every``.
    strategy : {"naive", "ensemble", "beast", "rtc"}
        What happens at the switch (docs/results/realtime.md): ``naive`` executes the new chunk
        from its step ``inference_delay`` on; ``ensemble`` executes the average of every arrived
        chunk's prediction for the step, weights ``exp(-ensemble_coeff * i)``, ``i = 0`` the
        oldest (ACT's temporal ensembling, any policy); ``beast`` corrects a BEAST chunk so that
        it continues the committed actions exactly, position and velocity at the switch, by the
        least change to its control points (:meth:`~beast.BeastTokenizer.continue_actions`);
        ``rtc`` (Flow, BEAST-Flow) inpaints the committed actions while sampling (guided flow,
        as real-time chunking). A policy trained for delay (``config.max_delay > 0``, ACT and
        BEAST-ACT) also reads the committed actions (``predict_action_chunk(..., committed=)``),
        with any strategy; ``inference_delay`` must then be at most its ``max_delay``.
    ensemble_coeff : float
        The ``ensemble`` strategy's coefficient (ACT's 0.01).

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
        inference_delay: int = 0,
        strategy: str = "naive",
        ensemble_coeff: float = 0.01,
    ) -> None:
        cfg = model.config
        if replan_every is not None and not 1 <= replan_every <= cfg.chunk_size:
            raise ValueError(f"`replan_every` expected in [1, {cfg.chunk_size}], got {replan_every}")
        if temporal_ensemble_coeff is not None and not math.isfinite(temporal_ensemble_coeff):
            raise ValueError(f"`temporal_ensemble_coeff` expected a finite number, got {temporal_ensemble_coeff}")
        self.model = model.eval()
        if temporal_ensemble_coeff is not None:  # the alias of strategy="ensemble", replanning every step
            if strategy not in ("naive", "ensemble"):
                raise ValueError(f"`temporal_ensemble_coeff` is strategy='ensemble'; it does not combine with "
                                 f"strategy={strategy!r}")  # fmt: skip
            strategy, ensemble_coeff, replan_every = "ensemble", temporal_ensemble_coeff, 1
        self.replan_every = replan_every or cfg.chunk_size
        self.temporal_ensemble_coeff = temporal_ensemble_coeff
        self.match_velocity = match_velocity
        self.start_action = start_action or self._start_action
        self.invalid_chunks = 0  # over the executor's life, across episodes
        self._setup_asynchronous(inference_delay, strategy, ensemble_coeff)
        self.reset()

    def _setup_asynchronous(self, delay: int, strategy: str, coeff: float) -> None:
        cfg = self.model.config
        if strategy not in STRATEGIES:
            raise ValueError(f"`strategy` expected one of {STRATEGIES}, got {strategy!r}")
        if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
            raise ValueError(f"`inference_delay` expected an int >= 0 (control steps), got {delay!r}")
        self.inference_delay, self.strategy, self.ensemble_coeff = delay, strategy, float(coeff)
        self.asynchronous = delay > 0 or strategy != "naive"
        if not self.asynchronous:
            return
        K, T = self.replan_every, cfg.chunk_size
        if not delay < min(K, T - delay):
            raise ValueError(
                f"`inference_delay` expected < replan_every = {K} and < chunk_size / 2 = {T / 2:g} (a chunk must "
                f"have actions left after the delay), got {delay}"
            )
        can = capabilities_of(self.model)  # what the policy declares (ChunkPolicy.capabilities)
        if strategy == "beast" and not can.continuation:
            name = type(self.model).__name__
            raise ValueError("strategy 'beast' needs a policy that decodes BEAST splines (BEAST-ACT, BEAST-D, "
                             f"BEAST-Flow, BEAST-F), got {name} without a BEAST tokenizer")  # fmt: skip
        if can.max_delay and delay > can.max_delay:
            raise ValueError(f"`inference_delay` expected <= the policy's max_delay = {can.max_delay} (the delay it "
                             f"was trained for), got {delay}")  # fmt: skip
        if strategy == "rtc" and not can.guidance:
            raise ValueError(f"strategy 'rtc' needs a flow policy (Flow, BEAST-Flow), got {type(self.model).__name__}")

    @property
    def queued_actions(self) -> deque[torch.Tensor]:
        """The actions computed and not yet served, (B, D) each, oldest first (what LeRobot's queue tools read).

        The executor's own queue: a caller may clear it (LeRobot drops what is left at a reset), and
        the next :meth:`select_action` then plans from what was served last.
        """
        return self._queue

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
        self._t = 0
        # asynchronous execution: (origin step, chunk (B, T, D)); chunk[:, i] is the action of step origin + i
        self._active: tuple[int, torch.Tensor] | None = None
        self._pending: tuple[int, torch.Tensor] | None = None
        self._arrived: deque[tuple[int, torch.Tensor]] = deque()
        self._next_request = 0
        self._previous: torch.Tensor | None = None  # the executed action before last_action
        self.switch_steps: list[int] = []  # steps at which a new chunk took over
        self.request_seconds: list[float] = []  # wall time of every inference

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
        start = self.start_action(batch).to(torch.float64)  # the pose, or zero motion: the action space decides
        if self.last_action is not None and len(self.last_action) != len(start):
            self.reset()  # another number of robots: a new episode for all of them
        init = self.last_action if self.last_action is not None else start
        velocity = self._velocity if self.match_velocity else None
        begun = time.perf_counter()
        chunks, valid = request_chunk(self.model, batch, init, init_velocity=velocity, motionless=start)
        self.request_seconds.append(time.perf_counter() - begun)
        self.invalid_chunks += int((~valid).sum())
        return chunks

    def next_actions(self, batch: dict[str, Any]) -> torch.Tensor:
        """The actions to execute now for a batch of observations, (B, replan_every, D).

        ``batch`` is in the model's input format (tensors on any device). Returns float64 on the
        executor's device, in the model's action units. With a strategy or a delay (ensembling
        included) the executor runs one step at a time: one action, from :meth:`select_action_batch`.
        """
        if self.asynchronous:
            if self.inference_delay or self.replan_every != 1:
                raise ValueError("with `inference_delay` or a `strategy` the executor runs one step at a time: "
                                 "call select_action")  # fmt: skip
            return self.select_action_batch(batch)[:, None]
        out = self.predict_chunks(batch)[:, : self.replan_every]  # (B, replan_every, D)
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
        if self.asynchronous:
            return self._step_asynchronous(batch)
        if not self._queue:
            if self._served:  # what was executed, also when the queue was cleared before its end (LeRobot's drop)
                self.last_action = self._served[-1]
                if self.match_velocity and len(self._served) == 2:
                    self._velocity = (self._served[1] - self._served[0]) * self.model.config.control_hz
            if self._t:
                self.switch_steps.append(self._t)
            self._queue.extend(self.next_actions(batch).unbind(1))
        action = self._queue.popleft()
        self._served.append(action)
        return action

    # ------------------------------------------------------------------ asynchronous execution
    def wants_observation(self) -> bool:
        """Whether the next :meth:`select_action` call reads its observation (it asks for a chunk then)."""
        if not self.asynchronous:
            return not self._queue
        return self._active is None or self._t == self._next_request

    def _step_asynchronous(self, batch: dict[str, Any]) -> torch.Tensor:
        t, K, D, T = self._t, self.replan_every, self.inference_delay, self.model.config.chunk_size
        if self._active is None or (self.last_action is not None and len(self.last_action) != len(batch["qpos"])):
            self.reset()
            t = self._t
            self._active = (t, self._request(batch, None))  # the first chunk is waited for
            self._arrived.append(self._active)
            self._next_request = t + min(K, T) - D  # D steps before its executed part runs out
        elif t == self._next_request:
            origin, active = self._active
            committed = active[:, t - origin : t - origin + D]  # what runs while this inference takes
            self._pending = (t, self._request(batch, committed))
        if self._pending is not None and t == self._pending[0] + D:
            self._active, self._pending = self._pending, None
            self._arrived.append(self._active)
            self.switch_steps.append(t)
            self._next_request = t + min(K, T - D) - D  # it runs from its step D: at most T - D actions
        origin, chunk = self._active
        action = chunk[:, t - origin]
        if self.strategy == "ensemble":
            T = chunk.shape[1]
            action = _ensemble(self._arrived, t, T, self.ensemble_coeff)
        self._t += 1
        self._previous, self.last_action = self.last_action, action
        return action

    def _request(self, batch: dict[str, Any], committed: torch.Tensor | None) -> torch.Tensor:
        """(B, T, D) float64: a chunk from this observation, continuing what ran (per strategy: what is committed)."""
        begun = time.perf_counter()
        start = self.start_action(batch).to(torch.float64)
        init = self.last_action if self.last_action is not None else start
        velocity = None
        if self.match_velocity and self._previous is not None:
            velocity = (init - self._previous) * self.model.config.control_hz
        steps = 0 if committed is None else committed.shape[1]
        leftover = None
        if self._active is not None:
            origin, active = self._active
            leftover = active[:, self._t - origin :]
        chunks, valid = request_chunk(
            self.model, batch, init, init_velocity=velocity, committed=committed,
            previous=self._previous if not steps else init, strategy=self.strategy, leftover=leftover,
            motionless=start,
        )  # fmt: skip
        self.invalid_chunks += int((~valid).sum())
        self.request_seconds.append(time.perf_counter() - begun)
        return chunks

    def predict_chunk(self, obs: dict[str, Any]) -> np.ndarray:
        """The next actions to execute, (replan_every, D) raw actions (one row when ensembling every step)."""
        return self.next_actions(self._batch(obs))[0].cpu().numpy()

    def select_action(self, obs: dict[str, Any]) -> np.ndarray:
        """One action (D,) for this control step, replanning when the current chunk is used up."""
        return self.select_action_batch(self._batch(obs))[0].cpu().numpy()


def _ensemble(chunks: deque[tuple[int, torch.Tensor]], t: int, horizon: int, coeff: float) -> torch.Tensor:
    """ACT's temporal ensembling at step ``t``: (B, D), the mean of every chunk's prediction for ``t``, weighted
    ``exp(-coeff * i)`` with ``i = 0`` the oldest; ``chunks`` holds (origin step, (B, T, D)), oldest first, and loses
    those that no longer cover ``t``."""
    while chunks and t - chunks[0][0] >= horizon:
        chunks.popleft()
    preds = torch.stack([c[:, t - origin] for origin, c in chunks])  # (K, B, D), oldest first
    weights = torch.exp(-coeff * torch.arange(len(preds), dtype=preds.dtype, device=preds.device))
    return (weights[:, None, None] * preds).sum(0) / weights.sum()
