"""Baseline action tokenizers of the paper: per-step and chunk binning (OpenVLA) and FAST."""

from beast.baselines.binning import BinningConfig, BinningTokenizer
from beast.baselines.fast import FastConfig, FastTokenizer

__all__ = ["BinningConfig", "BinningTokenizer", "FastConfig", "FastTokenizer"]
