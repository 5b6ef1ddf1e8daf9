"""LIBERO's own command, registered with the benchmark (``register_benchmark(..., commands=...)``).

``beast libero-lerobot-config``: a LIBERO path configuration under which LeRobot's
``--env.type=libero`` runs on the offline assets. Importing this module imports no LIBERO code.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

__all__ = ["libero_lerobot_config"]


def libero_lerobot_config(
    out: Annotated[Path, typer.Argument(help="Folder to write (init_states/ and config.yaml).")],
    suites: Annotated[list[str] | None, typer.Option("--suite", help="Suite to write (repeatable) [all five].")] = None,
    show: Annotated[
        bool, typer.Option("--print-config", help="Print the resolved configuration (JSON) and exit without running.")
    ] = False,
) -> None:
    """A LIBERO path configuration under which LeRobot's --env.type=libero runs on the offline assets."""
    if show:
        typer.echo(json.dumps({"out": str(out), "suites": suites}, indent=2, sort_keys=True))
        return
    from beast.envs.libero import write_lerobot_config

    if out.exists() and not out.is_dir():
        raise ValueError(f"`OUT` expected a folder, got the file {out}")
    config = write_lerobot_config(out, suites) if suites else write_lerobot_config(out)
    typer.echo(f"wrote {config}; then: LIBERO_CONFIG_PATH={out.resolve()} lerobot-eval --env.type=libero ...")
