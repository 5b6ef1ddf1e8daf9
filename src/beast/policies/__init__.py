"""Policies built on BEAST, one folder each (LeRobot style: ``configuration_*.py`` + ``modeling_*.py``).

:data:`POLICIES` names every trainable policy; each folder registers its own
(:func:`register_policy`: config, module, tokenizer, presets, inference-benchmark rows).
``beast train --policy NAME``, ``beast policies``, :func:`~beast.training.make_configs`,
``beast bench-inference`` and :func:`from_pretrained` / :func:`load_trained_policy` (a run
folder of ``beast train``) read it.

* ``act``: ACT (Zhao et al. 2023), predicting T actions.
* ``beast-act``: the same network predicting N continuous BEAST tokens.
* ``beast-d``: BEAST-D, a small transformer predicting N·D discrete BEAST tokens in one
  bidirectional pass; ``decoding="autoregressive"`` is BEAST-AR, ``action_tokens="binning"``
  with it Binning-AR.
* ``beast-f``: BEAST-F, Florence-2 predicting the BEAST tokens in one bidirectional decoder
  pass (extra ``[vlm]``); the same variants.
* ``flow``: conditional flow matching generating the T actions of a chunk from noise.
* ``beast-flow``: the same network generating the N - 1 free continuous BEAST tokens.
"""

from beast.policies.executor import ChunkExecutor
from beast.policies.pretrained import from_pretrained, load_trained_policy, push_to_hub
from beast.policies.registry import (
    POLICIES,
    PolicySpec,
    build_policy,
    fit_tokenizer,
    load_policy_tokenizer,
    policy_spec,
    register_policy,
)

__all__ = [
    "POLICIES",
    "ChunkExecutor",
    "PolicySpec",
    "build_policy",
    "fit_tokenizer",
    "from_pretrained",
    "load_policy_tokenizer",
    "load_trained_policy",
    "policy_spec",
    "push_to_hub",
    "register_policy",
]
