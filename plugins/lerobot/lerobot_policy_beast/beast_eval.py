"""A LeRobot checkpoint of the plugin as a ``beast eval --checkpoint`` policy (the ``lerobot`` factory).

Every ``pretrained_model`` folder the plugin saves carries a ``policy.json`` (``"factory":
"lerobot"``, the entry point of ``beast.policy_factories`` that names :func:`load`, and what the
policy observes), so ``beast eval --checkpoint .../pretrained_model`` runs it in this
repository's harness, with LeRobot's processors, in an environment that has both.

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
    """``reset()`` and ``predict_chunk(obs) -> (n, D)`` raw actions for a plugin policy and its processors."""

    def __init__(self, checkpoint_dir: str | Path, *, device: str = "cpu", replan_every: int | None = None) -> None:
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors
        from lerobot.utils.import_utils import register_third_party_plugins

        from beast.policies import ChunkExecutor
        from beast.policies.pretrained import read_json_file

        register_third_party_plugins()
        check_lerobot_folder(checkpoint_dir)
        kind = read_json_file(Path(checkpoint_dir) / "config.json").get("type")
        self.policy = get_policy_class(kind).from_pretrained(str(checkpoint_dir))
        self.policy.config.device = device
        self.policy.to(device)
        self.pre, self.post = make_pre_post_processors(self.policy.config, pretrained_path=str(checkpoint_dir))
        self.executor = ChunkExecutor(
            self.policy.model, replan_every=replan_every or self.policy.config.n_action_steps,
            start_action=self.policy.start_action,
        )  # fmt: skip

    def reset(self) -> None:
        self.executor.reset()

    def predict_chunk(self, obs: dict[str, Any]) -> np.ndarray:
        """The next ``replan_every`` actions (raw units) for an observation of the ALOHA harness."""
        batch: dict[str, Any] = {"observation.state": torch.as_tensor(np.asarray(obs["qpos"], dtype=np.float32))}
        for key in self.policy.image_keys:
            frame = np.asarray(obs["images"][key.removeprefix("observation.images.")])
            batch[key] = torch.from_numpy(np.ascontiguousarray(frame)).permute(2, 0, 1).float() / 255.0
        if not self.policy.image_keys:
            batch["observation.environment_state"] = torch.as_tensor(np.asarray(obs["env_state"], dtype=np.float32))
        if obs.get("task") is not None:
            batch["task"] = str(obs["task"])
        self.policy.eval()
        with torch.no_grad():  # standardised; the executor continues each chunk from the last executed action
            chunk = self.executor.next_actions(self.policy.module_batch(self.pre(batch)))
        return self.post(chunk.float())[0].double().cpu().numpy()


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
    if temporal_ensemble_coeff is not None or match_velocity or inference_delay or strategy not in (None, "naive"):
        raise ValueError("`--temporal-ensemble`, `--match-velocity`, `--inference-delay` and `--strategy` are not "
                         "supported for LeRobot checkpoints")  # fmt: skip
    return LeRobotController(checkpoint_dir, device=device, replan_every=replan_every)
