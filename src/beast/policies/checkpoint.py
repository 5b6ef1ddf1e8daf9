"""Policies from checkpoint folders: ``policy.json`` names a registered factory, never code.

A checkpoint folder (a ``beast train`` run, a LeRobot ``pretrained_model`` saved by the
plugin, or any folder a tool writes for ``beast eval --checkpoint``) carries a ``policy.json``::

    {"factory": "beast", "kwargs": {}, "observations": {"obs": "state"}}

``factory`` is the *name* of a factory registered here; a file never chooses a module to import
or a callable to run. The names come from two places, both chosen by whoever installed the
software, never by a file:

* this package: ``beast`` (:func:`beast.policies.load_trained_policy`, a ``beast train`` run);
* installed packages, through the entry-point group ``beast.policy_factories`` (the LeRobot
  plugin declares ``lerobot``); an entry point is imported only when a folder names it;
* :func:`register_policy_factory` in the Python code that evaluates (a user's own).

A LeRobot ``pretrained_model`` folder that ``lerobot-train`` wrote (LeRobot's own ``act``,
``diffusion``, ... : a ``config.json`` with a policy ``type`` and its ``input_features``, and no
``policy.json``) is read as naming the ``lerobot`` factory, which the LeRobot plugin installs;
what it observes comes from its input features. Its ``type`` then picks one of the policy classes
LeRobot itself registers, never a module.

Anything else (``"os:system"``, ``"subprocess:run"``, any ``module:callable``) is refused
before anything is imported, with the list of the factories there are. ``kwargs`` must be
arguments the factory declares, JSON values only, and never ``checkpoint_dir`` (the folder
itself is always passed). Folders written before the registry name their factory as an import
path; the two this project wrote (``beast.policies:load_trained_policy`` and
``lerobot_policy_beast.beast_eval:load``) are read as the names ``beast`` and ``lerobot`` — by
string comparison, not by import.
"""

from __future__ import annotations

import importlib.metadata as md
import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from beast._config import MAX_IMAGE_SIDE
from beast._io import POLICY_FILE
from beast._registry import LazyRegistry

__all__ = [
    "POLICY_FACTORY_GROUP",
    "PolicyFile",
    "check_checkpoint_fits",
    "checkpoint_observations",
    "load_policy",
    "policy_factory_names",
    "read_policy_file",
    "register_policy_factory",
]

POLICY_FACTORY_GROUP = "beast.policy_factories"

# Factories registered in code: name -> callable, or "module:attribute" of this package (imported when used).
_FACTORIES: LazyRegistry[Callable[..., Any] | str] = LazyRegistry(
    "POLICY_FACTORIES", lambda: _FACTORIES.add("beast", "beast.policies.pretrained:load_trained_policy")
)
# What folders written before the registry name (compared as strings, never imported).
_LEGACY_NAMES = {"beast.policies:load_trained_policy": "beast", "lerobot_policy_beast.beast_eval:load": "lerobot"}
_NAME_CHARS = set("abcdefghijklmnopqrstuvwxyz0123456789_-.")


def register_policy_factory(name: str, factory: Callable[..., Any]) -> None:
    """Make ``factory`` the policy factory that ``policy.json`` files name ``name``.

    ``factory(checkpoint_dir=..., **kwargs)`` must return an object with ``reset()`` and
    ``predict_chunk(obs) -> (n, D)`` raw actions; ``beast eval`` passes the options it takes
    (``replan_every``, ``device``, ``inference_delay``, ...). Registering a name again replaces
    it. Installed packages declare theirs as entry points of the group
    :data:`POLICY_FACTORY_GROUP` instead, so ``beast eval`` finds them without any import.
    """
    if not isinstance(name, str) or not name or not set(name) <= _NAME_CHARS:
        raise ValueError(f"`name` expected a lower-case name (letters, digits, '_', '-', '.'), got {name!r}")
    if not callable(factory):
        raise TypeError(f"`factory` expected a callable, got {type(factory).__name__}")
    _FACTORIES.add(name, factory)


def _entry_points() -> dict[str, md.EntryPoint]:
    return {ep.name: ep for ep in md.entry_points(group=POLICY_FACTORY_GROUP)}


def policy_factory_names() -> list[str]:
    """The factory names a ``policy.json`` may give: this package's, installed packages' and registered ones."""
    return sorted({*_FACTORIES, *_entry_points()})


def _factory(name: str) -> Callable[..., Any]:
    """The callable registered as ``name`` (already checked to be a known name)."""
    if name not in _FACTORIES:
        return _entry_points()[name].load()
    return _FACTORIES.resolve(name)  # this package's own "module:attribute" is imported on first use


@dataclass(frozen=True)
class PolicyFile:
    """A checked ``policy.json``: the factory's registered name, its keyword arguments, what the policy observes.

    Attributes
    ----------
    factory : str
        A name of :func:`policy_factory_names`.
    kwargs : dict
        JSON values for arguments the factory declares.
    observations : dict
        ``{}`` (state observations, or not declared) or ``{"obs": "pixels", "cameras": (...),
        "image_size": (H, W)}``.
    """

    factory: str
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    observations: Mapping[str, Any] = field(default_factory=dict)


def _json_value(value: Any) -> bool:
    if value is None or isinstance(value, (bool, int, str)):
        return True
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, list):
        return all(_json_value(v) for v in value)
    return False


def _observations(value: Any, path: Path) -> dict[str, Any]:
    if value is None:
        return {}
    bad = ValueError(
        f'{path}: `observations` expected {{"obs": "state"}} or {{"obs": "pixels", "cameras": [names], '
        f'"image_size": [H, W]}}, got {value!r:.120}'
    )
    if not isinstance(value, dict) or value.get("obs", "state") not in ("state", "pixels"):
        raise bad
    if value.get("obs", "state") == "state":
        return {}
    cameras, size = value.get("cameras"), value.get("image_size")
    if not (isinstance(cameras, list) and cameras and all(isinstance(c, str) and c for c in cameras)):
        raise bad
    sides_ok = isinstance(size, list) and len(size) == 2
    if not (sides_ok and all(isinstance(s, int) and not isinstance(s, bool) and 0 < s <= MAX_IMAGE_SIDE for s in size)):
        raise bad
    return {"obs": "pixels", "cameras": tuple(cameras), "image_size": tuple(size)}


def read_policy_file(checkpoint: str | Path) -> PolicyFile:
    """The checked ``policy.json`` of a checkpoint folder; nothing is imported.

    Raises
    ------
    ValueError
        The file is missing or not JSON, names no registered factory (the message lists them),
        or its ``kwargs`` / ``observations`` are not what the factory takes.
    """
    from beast.policies.run_folder import read_json_file

    folder = Path(checkpoint)
    if not folder.is_dir():
        raise ValueError(f"`checkpoint` expected a folder with a {POLICY_FILE}, got {folder} (no folder)")
    path = folder / POLICY_FILE
    if not path.is_file():
        lerobot = _lerobot_folder(folder)
        if lerobot is not None:
            return lerobot
        raise ValueError(f"`checkpoint` {folder} expected a {POLICY_FILE} naming a policy factory (not found)")
    spec = read_json_file(path, "a policy description (JSON object)")
    name = spec.get("factory")
    name = _LEGACY_NAMES.get(name, name) if isinstance(name, str) else name
    known = policy_factory_names()
    if not isinstance(name, str) or name not in known:
        hint = (" (an import path: a checkpoint never chooses code to run; register the factory with "
                f"register_policy_factory or the entry-point group {POLICY_FACTORY_GROUP!r})"
                if isinstance(name, str) and ":" in name else "")  # fmt: skip
        if name == "lerobot":
            hint = (" (a LeRobot policy saved by the LeRobot plugin: evaluating it needs the plugin in this "
                    "environment, pip install -e plugins/lerobot)")  # fmt: skip
        raise ValueError(f"{path}: `factory` expected a registered policy factory ({', '.join(known)}), "
                         f"got {name!r:.80}{hint}")  # fmt: skip
    kwargs = spec.get("kwargs", {})
    if not isinstance(kwargs, dict) or not all(isinstance(k, str) and _json_value(v) for k, v in kwargs.items()):
        raise ValueError(f"{path}: `kwargs` expected a JSON object of plain values, got {kwargs!r:.80}")
    if "checkpoint_dir" in kwargs:
        raise ValueError(f"{path}: `kwargs` may not set checkpoint_dir (the folder itself is always passed)")
    return PolicyFile(name, dict(kwargs), _observations(spec.get("observations"), path))


def _lerobot_folder(folder: Path) -> PolicyFile | None:
    """A LeRobot ``pretrained_model`` folder (no ``policy.json``) as the ``lerobot`` factory's; else ``None``."""
    from beast.policies.run_folder import read_json_file

    config_path = folder / "config.json"
    if not config_path.is_file():
        return None
    try:
        config = read_json_file(config_path, "a LeRobot policy config (JSON object)")
    except ValueError as exc:  # no policy.json and a damaged config.json: name the damaged file
        raise ValueError(f"`checkpoint` {folder} has no {POLICY_FILE}, and {exc}") from None
    features = config.get("input_features")
    if not (isinstance(config.get("type"), str) and isinstance(features, dict)):
        return None  # a beast train folder, or something else: the caller says what is missing
    if "lerobot" not in policy_factory_names():
        raise ValueError(f"`checkpoint` {folder} is a LeRobot {config['type']!r} checkpoint: evaluating it needs the "
                         "LeRobot plugin in this environment (pip install -e plugins/lerobot)")  # fmt: skip
    cameras, sizes = [], set()
    for key, spec in features.items():
        if isinstance(spec, dict) and spec.get("type") == "VISUAL":
            if not key.startswith("observation.images."):
                raise ValueError(f"{config_path}: the camera feature {key!r} expected a name observation.images.<cam>")
            shape = spec.get("shape")
            if not (isinstance(shape, list) and len(shape) == 3 and all(isinstance(v, int) for v in shape)):
                raise ValueError(f"{config_path}: `input_features.{key}.shape` expected [3, H, W], got {shape!r:.60}")
            cameras.append(key.removeprefix("observation.images."))
            sizes.add((shape[1], shape[2]))
    if len(sizes) > 1:
        raise ValueError(f"{config_path}: cameras of different sizes {sorted(sizes)} are not supported by beast eval")
    observations = {"obs": "pixels", "cameras": tuple(cameras), "image_size": sizes.pop()} if cameras else {}
    return PolicyFile("lerobot", {}, observations)


def load_policy(checkpoint: str | Path, **overrides: Any) -> Any:
    """Build the policy of a checkpoint folder through the factory its ``policy.json`` names.

    Parameters
    ----------
    checkpoint : str or Path
        The folder (checked by :func:`read_policy_file`; links out of it are refused).
    **overrides
        Options for the factory (``replan_every``, ``device``, ...); ``None`` values are left
        out. An option the factory does not take raises ``ValueError`` naming it.

    Returns
    -------
    policy
        An object with ``reset()`` and ``predict_chunk(obs)``.
    """
    from beast._io import check_contained

    folder = check_contained(Path(checkpoint))
    spec = read_policy_file(folder)
    factory = _factory(spec.factory)
    params = inspect.signature(factory).parameters
    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    kwargs = {**spec.kwargs, **{k: v for k, v in overrides.items() if v is not None}}
    if "checkpoint_dir" not in params and not takes_any:
        raise TypeError(f"the {spec.factory!r} policy factory expected a `checkpoint_dir` argument")
    unknown = sorted(k for k in kwargs if k not in params) if not takes_any else []
    if unknown:
        raise ValueError(f"{folder / POLICY_FILE}: the {spec.factory!r} policy factory takes no {unknown} "
                         f"(it takes {sorted(k for k in params if k != 'checkpoint_dir')})")  # fmt: skip
    policy = factory(checkpoint_dir=str(folder), **kwargs)
    if not (callable(getattr(policy, "reset", None)) and callable(getattr(policy, "predict_chunk", None))):
        raise TypeError(f"the {spec.factory!r} policy factory returned {type(policy).__name__}, "
                        "which has no reset()/predict_chunk()")  # fmt: skip
    return policy


def checkpoint_observations(checkpoint: str | Path) -> dict[str, Any]:
    """What a checkpoint's policy observes: ``{}`` (state), or ``obs="pixels"`` with ``cameras`` and ``image_size``.

    From the ``observations`` entry of its ``policy.json`` when it has one (checkpoints of other
    tools, such as LeRobot's through the plugin), else from a ``beast train`` folder's ``config.json``.
    """
    from beast.policies.run_folder import CONFIG_FILE, read_json_file, read_run_config

    folder = Path(checkpoint)
    if not (folder / POLICY_FILE).is_file() or "observations" in read_json_file(folder / POLICY_FILE):
        return dict(read_policy_file(folder).observations)  # a LeRobot folder, or a declared policy.json
    if not (folder / CONFIG_FILE).is_file():
        return {}  # not a beast train folder: the policy.json factory decides, state observations
    cfg = read_run_config(folder)["policy"]
    if cfg.get("obs") != "pixels":
        return {}
    return {"obs": "pixels", "cameras": tuple(cfg["cameras"]), "image_size": tuple(cfg["image_size"])}


def check_checkpoint_fits(checkpoint: str | Path, action_dim: int, action_kind: str, where: str) -> None:
    """Refuse a ``beast train`` checkpoint trained for other actions than ``where``'s (``action_dim``, ``action_kind``).

    Other folders (LeRobot's, a damaged run) pass: their factory reports what does not fit.
    """
    from beast.policies.run_folder import CONFIG_FILE, read_run_config

    folder = Path(checkpoint)
    if not (folder / CONFIG_FILE).is_file():
        return
    try:
        cfg = read_run_config(folder)["policy"]
    except (ValueError, KeyError, TypeError):
        return  # load_policy reports a damaged run folder
    space = cfg.get("action_space", {"kind": "absolute"}) if isinstance(cfg, dict) else {}
    dim = cfg.get("action_dim") if isinstance(cfg, dict) else None
    kind = space.get("kind", "absolute") if isinstance(space, dict) else space
    if dim != action_dim or kind != action_kind:
        raise ValueError(
            f"`--checkpoint` {folder} was trained for {dim}-D {kind} actions; {where} has {action_dim}-D "
            f"{action_kind} actions"
        )
