"""Headless matplotlib for the experiments' figures (extra ``[plot]``)."""

from __future__ import annotations

from typing import Any


def pyplot(what: str) -> Any:
    """``matplotlib.pyplot`` on the file-only Agg backend, or a clear error naming the extra."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise RuntimeError(f"{what} needs matplotlib: pip install 'beast-tokenizer[plot]'") from exc
    return plt
