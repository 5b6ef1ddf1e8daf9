"""The ``beast`` command line: thin commands over the Python API, behind one error boundary.

Every argument, input file and config is checked before the first output is written. A user
error (a bad value, a missing or corrupt file, a missing optional extra) ends the command with
one line ``error: ...`` on stderr and exit code 2, without a traceback; ``beast --debug ...`` or
``BEAST_DEBUG=1`` shows the traceback too. Any other exception is a bug and keeps its traceback.
Commands that write a folder of results refuse a non-empty one unless ``--overwrite``, and a
failed command leaves nothing at its target.

The app and the helpers every command shares are in :mod:`beast.cli._app`; the commands, one
module per group, register themselves on it when imported here (in this order in ``--help``).
"""

# isort: off
from beast.cli import tokenizer_commands  # noqa: F401  (each import registers its commands, in this order)
from beast.cli import sim_commands  # noqa: F401
from beast.cli import train_commands  # noqa: F401

# isort: on
from beast._registry import load_attribute
from beast.cli._app import app, cli, console, main, parse_key_values, print_config, user_error_message
from beast.envs.benchmark import benchmark_commands

for _path in benchmark_commands():  # each benchmark's own commands (LIBERO's libero-lerobot-config), after the rest
    _command = load_attribute(_path)
    app.command(_command.__name__.replace("_", "-"))(_command)

__all__ = ["app", "cli", "console", "main", "parse_key_values", "print_config", "user_error_message"]
