"""``python -m beast.cli``: the ``beast`` command line."""

from beast.cli import cli

cli()
