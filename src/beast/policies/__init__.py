"""Policies built on BEAST, one folder each (LeRobot style: ``configuration_*.py`` + ``modeling_*.py``).

:data:`POLICIES` names every trainable policy; ``beast train --policy NAME`` and
:func:`load_trained_policy` go through it.

* ``act``: ACT (Zhao et al. 2023), predicting T actions.
* ``beast-act``: the same network predicting N continuous BEAST tokens.
* ``beast-d``: BEAST-D, a small transformer predicting N·D discrete BEAST tokens in one
  bidirectional pass; ``decoding="autoregressive"`` is BEAST-AR, ``action_tokens="binning"``
  with it Binning-AR.
* ``beast-f``: BEAST-F, Florence-2 predicting the BEAST tokens in one bidirectional decoder
  pass (extra ``[vlm]``); the same variants.
"""

from beast.policies.executor import ChunkExecutor
from beast.policies.registry import (
    POLICIES,
    PolicySpec,
    build_policy,
    fit_tokenizer,
    load_tokenizer,
    load_trained_policy,
    make_configs,
)

__all__ = [
    "POLICIES",
    "ChunkExecutor",
    "PolicySpec",
    "build_policy",
    "fit_tokenizer",
    "load_tokenizer",
    "load_trained_policy",
    "make_configs",
]
