"""A LeRobot checkpoint as a ``beast eval --checkpoint`` policy (the ``lerobot`` factory).

Every ``pretrained_model`` folder the plugin saves carries a ``policy.json`` (``"factory":
"lerobot"``, the entry point of ``beast.policy_factories`` that names :func:`load`, and what the
policy observes), so ``beast eval --checkpoint .../pretrained_model`` runs it in this
repository's harness, with LeRobot's processors, in an environment that has both. A folder of
LeRobot's own policies (``act``, ``diffusion``, ``vqbet``, ... as ``lerobot-train`` writes it, no
``policy.json``) is read the same way (``beast.policies.checkpoint``): the policy runs step by
step through its own ``select_action``, so it executes its chunks as LeRobot does
(``n_action_steps`` of each, or ACT's temporal ensembling), on the same episodes and seeds as
ours. ``--replan-every k`` sets ``n_action_steps = k``.

A folder is data here too: LeRobot would import any ``"class"`` a processor file names and
honour a ``trust_remote_code`` in the config, so :func:`check_lerobot_folder` refuses both
before LeRobot reads the folder (its registered steps, ``"registry_name"``, are what LeRobot
itself saves).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = ["LeRobotController", "check_lerobot_folder", "load"]


def check_lerobot_folder(checkpoint_dir: str | Path) -> None:
    """Refuse a LeRobot ``pretrained_model`` folder that would make LeRobot import or run code it names.

    Every step of its processor files (``*processor*.json``) must be a registered step
    (``"registry_name"``), not an import path (``"class"``), and its ``config.json`` must not ask
    for ``trust_remote_code``. Raises ``ValueError`` naming the file and the entry.
    """
    from beast.policies.pretrained import read_json_file

    folder = Path(checkpoint_dir)
    config = read_json_file(folder / "config.json", "a LeRobot policy config (JSON object)")
    if config.get("trust_remote_code"):
        raise ValueError(f"{folder / 'config.json'}: `trust_remote_code` is true; beast eval never runs code "
                         "a checkpoint brings (set it to false, or evaluate with LeRobot's own tools)")  # fmt: skip
    for path in sorted(folder.glob("*processor*.json")):
        steps = read_json_file(path, "a LeRobot processor description (JSON object)").get("steps", [])
        for i, step in enumerate(steps if isinstance(steps, list) else [steps]):
            if not (isinstance(step, dict) and isinstance(step.get("registry_name"), str)) or "class" in step:
                shown = step.get("class", step) if isinstance(step, dict) else step
                raise ValueError(f"{path}: step {i} expected a registered processor step (\"registry_name\"), got "
                                 f"{shown!r:.100}; a checkpoint never chooses code to import")  # fmt: skip


class LeRobotController:
    """``reset()`` and ``predict_chunk(obs) -> (n, D)`` raw actions for a LeRobot policy and its processors.

    A plugin policy predicts whole chunks through the package's :class:`~beast.policies.ChunkExecutor`
    (``replan_every`` actions of each, continued from the last executed action); any other LeRobot
    policy returns one action per call from its own ``select_action`` (``replan_every`` becomes its
    ``n_action_steps``; ``temporal_ensemble_coeff`` ACT's temporal ensembling).
    """

    def __init__(
        self,
        checkpoint_dir: str | Path,
        *,
        device: str = "cpu",
        replan_every: int | None = None,
        temporal_ensemble_coeff: float | None = None,
    ) -> None:
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors
        from lerobot.utils.import_utils import register_third_party_plugins

        from beast.policies import ChunkExecutor
        from beast.policies.pretrained import read_json_file

        register_third_party_plugins()
        check_lerobot_folder(checkpoint_dir)
        kind = read_json_file(Path(checkpoint_dir) / "config.json").get("type")
        if not isinstance(kind, str):
            raise ValueError(f"{Path(checkpoint_dir) / 'config.json'}: `type` expected a LeRobot policy type")
        try:
            policy_class = get_policy_class(kind)
        except (ValueError, KeyError, ImportError) as exc:  # unknown to this LeRobot, or its extra is missing
            raise ValueError(f"{checkpoint_dir}: LeRobot cannot build a {kind!r} policy here ({exc})") from None
        self.policy = policy_class.from_pretrained(str(checkpoint_dir))
        config = self.policy.config
        config.device = device
        self.native = not hasattr(self.policy, "start_action")  # LeRobot's own policy, not the plugin's
        if self.native:
            _set_execution(config, kind, replan_every, temporal_ensemble_coeff)
            self.policy = policy_class.from_pretrained(str(checkpoint_dir), config=config)  # rebuilt with them
        elif temporal_ensemble_coeff is not None:
            raise ValueError("`--temporal-ensemble-coeff` is not supported for the plugin's checkpoints")
        self.policy.to(device)
        self.pre, self.post = make_pre_post_processors(self.policy.config, pretrained_path=str(checkpoint_dir))
        self.image_keys = sorted(getattr(self.policy.config, "image_features", None) or {})
        self.env_state = getattr(self.policy.config, "env_state_feature", None) is not None
        if not self.native:
            self.executor = ChunkExecutor(
                self.policy.model, replan_every=replan_every or self.policy.config.n_action_steps,
                start_action=self.policy.start_action,
            )  # fmt: skip

    def reset(self) -> None:
        if self.native:
            self.policy.reset()
        else:
            self.executor.reset()

    def predict_chunk(self, obs: dict[str, Any]) -> np.ndarray:
        """The next actions (raw units) for an observation of the harness: a chunk's, or one (LeRobot's policies)."""
        batch: dict[str, Any] = {"observation.state": torch.as_tensor(np.asarray(obs["qpos"], dtype=np.float32))}
        for key in self.image_keys:
            frame = np.asarray(obs["images"][key.removeprefix("observation.images.")])
            batch[key] = torch.from_numpy(np.ascontiguousarray(frame)).permute(2, 0, 1).float() / 255.0
        if self.env_state if self.native else not self.image_keys:
            batch["observation.environment_state"] = torch.as_tensor(np.asarray(obs["env_state"], dtype=np.float32))
        if obs.get("task") is not None:
            batch["task"] = str(obs["task"])
        self.policy.eval()
        with torch.no_grad():
            if self.native:  # LeRobot's own queue: one action per step
                return self.post(self.policy.select_action(self.pre(batch)).float()).reshape(1, -1).double().numpy()
            # standardised; the executor continues each chunk from the last executed action
            chunk = self.executor.next_actions(self.policy.module_batch(self.pre(batch)))
        return self.post(chunk.float())[0].double().cpu().numpy()


def _set_execution(config: Any, kind: str, replan_every: int | None, temporal_ensemble_coeff: float | None) -> None:
    """``n_action_steps`` (and ACT's ``temporal_ensemble_coeff``) of a LeRobot policy config, checked."""
    if temporal_ensemble_coeff is not None:
        if not hasattr(config, "temporal_ensemble_coeff"):
            raise ValueError(f"`--temporal-ensemble-coeff` needs a policy with temporal ensembling (ACT), not {kind!r}")
        config.temporal_ensemble_coeff, config.n_action_steps = float(temporal_ensemble_coeff), 1
        return
    if replan_every is None:
        return
    limit = getattr(config, "chunk_size", None)
    if kind == "diffusion":
        limit = config.horizon - config.n_obs_steps + 1
    if limit is not None and not 1 <= replan_every <= limit:
        raise ValueError(f"`--replan-every` expected 1..{limit} for this {kind!r} checkpoint, got {replan_every}")
    config.n_action_steps = int(replan_every)


def load(
    checkpoint_dir: str,
    device: str = "cpu",
    replan_every: int | None = None,
    temporal_ensemble_coeff: float | None = None,
    match_velocity: bool | None = None,
    inference_delay: int | None = None,
    strategy: str | None = None,
) -> LeRobotController:
    """The factory ``policy.json`` names; ``beast eval`` passes its options."""
    if match_velocity or inference_delay or strategy not in (None, "naive"):
        raise ValueError("`--match-velocity`, `--inference-delay` and `--strategy` are not supported for LeRobot "
                         "checkpoints")  # fmt: skip
    return LeRobotController(
        checkpoint_dir, device=device, replan_every=replan_every, temporal_ensemble_coeff=temporal_ensemble_coeff
    )
