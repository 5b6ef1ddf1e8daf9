"""Headless matplotlib for the experiments' figures (extra ``[plot]``)."""

from __future__ import annotations

from typing import Any

from beast.errors import require


def pyplot(what: str) -> Any:
    """``matplotlib.pyplot`` on the file-only Agg backend, or a clear error naming the extra."""
    matplotlib = require("matplotlib", what)
    matplotlib.use("Agg")
    return require("matplotlib.pyplot", what)
