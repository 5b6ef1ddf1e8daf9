"""The ``beast`` app and what every command shares: the error boundary, KEY=VALUE, --print-config, options.

The command modules (:mod:`beast.cli.tokenizer_commands`, ...) import from here and register
their commands on :data:`app`; :mod:`beast.cli` imports them (and says what the error boundary
guarantees). Nothing here imports a command module.
"""

from __future__ import annotations

import json
import os
import sys
import traceback
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from typer.core import TyperCommand, TyperGroup

import beast
from beast.errors import OPTIONAL_DEPENDENCIES, MissingDependencyError

console = Console()
USER_ERROR_EXIT = 2
_state = {"debug": False}

Overwrite = Annotated[bool, typer.Option(help="Replace the contents of a non-empty output folder.")]


def _debug_enabled() -> bool:
    return _state["debug"] or os.environ.get("BEAST_DEBUG", "").strip().lower() in ("1", "true", "yes", "on")


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def user_error_message(exc: BaseException) -> str | None:
    """The one-line message of an error the user can fix, or ``None`` for a bug (which keeps its traceback)."""
    if isinstance(exc, MissingDependencyError):
        return _one_line(exc)
    if isinstance(exc, ModuleNotFoundError):
        root = (exc.name or "").split(".")[0]
        if root in OPTIONAL_DEPENDENCIES:
            extra = OPTIONAL_DEPENDENCIES[root]
            return f"{root} is not installed; it comes with pip install 'beast-tokenizer[{extra}]'"
        return None
    if isinstance(exc, OSError):
        if exc.strerror and exc.filename:
            return f"{exc.strerror}: {exc.filename}"
        return _one_line(exc) or type(exc).__name__
    if isinstance(exc, (ValueError, TypeError, EOFError)):
        return _one_line(exc) or type(exc).__name__
    if type(exc).__name__ in ("SafetensorError", "UnpicklingError", "BadZipFile", "ArrowException", "HeaderTooLarge"):
        return _one_line(exc) or type(exc).__name__
    return None


def _report(exc: Exception) -> int | None:
    """Print a user error as one line on stderr and return its exit code; ``None`` for a bug."""
    if isinstance(exc, (typer.Exit, typer.Abort)):
        return None
    if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):  # click's usage errors (a bad option)
        ctx = getattr(exc, "ctx", None)
        hint = f" (see {ctx.command_path} --help)" if ctx is not None and exc.exit_code == 2 else ""
        message = _one_line(exc.format_message())
        if message:  # (an empty one: help was shown for a bare `beast`)
            typer.echo(f"error: {message}{hint}", err=True)
        return exc.exit_code
    message = user_error_message(exc)
    if message is None:
        return None
    if _debug_enabled():
        traceback.print_exc()
    typer.echo(f"error: {message}", err=True)
    return USER_ERROR_EXIT


def _quiet_hub_logs(args: Sequence[str]) -> None:
    """Hugging Face libraries log every retry of an unreachable hub on stderr; the error line says enough.

    ``--debug`` / ``BEAST_DEBUG`` brings their warnings back.
    """
    import logging

    quiet = not (_debug_enabled() or "--debug" in args)
    for name, variable in (("huggingface_hub", "HF_HUB_VERBOSITY"), ("transformers", "TRANSFORMERS_VERBOSITY")):
        if quiet:
            os.environ.setdefault(variable, "error")  # read when the library is imported
        logging.getLogger(name).setLevel(logging.ERROR if quiet else logging.WARNING)  # if it already is


def _one_line_warning(
    message: Warning | str, category: type[Warning], filename: str, lineno: int, file: Any = None, line: Any = None
) -> None:
    """Warnings of the package as one ``warning: ...`` line on stderr (others as Python prints them)."""
    from beast._config import RenamedFieldWarning
    from beast.action_space import MissingActionSpaceWarning
    from beast.tokenizer import GripperDataWarning

    if issubclass(category, (MissingActionSpaceWarning, GripperDataWarning, RenamedFieldWarning)):
        typer.echo(f"warning: {_one_line(str(message))}", err=True)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


class _ErrorBoundary(TyperGroup):
    """The ``beast`` group: every user error becomes one ``error: ...`` line on stderr and a non-zero exit."""

    def main(self, args: Sequence[str] | None = None, prog_name: str | None = None, **extra: Any) -> Any:
        standalone = extra.pop("standalone_mode", True)
        _state["debug"] = False
        _quiet_hub_logs(sys.argv[1:] if args is None else args)
        try:
            with warnings.catch_warnings():
                warnings.showwarning = _one_line_warning
                result = super().main(args, prog_name, standalone_mode=False, **extra)
            code = result if isinstance(result, int) else 0
        except typer.Abort:
            typer.echo("error: aborted", err=True)
            code = 1
        except Exception as exc:
            code = _report(exc)
            if code is None:
                raise
        if code == 130:
            typer.echo("interrupted", err=True)
        if standalone:
            sys.exit(code)
        return code


app = typer.Typer(
    cls=_ErrorBoundary,
    add_completion=False,
    no_args_is_help=True,
    help="BEAST action tokenizer tools.",
    pretty_exceptions_enable=False,
)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``beast`` with ``argv`` (default ``sys.argv[1:]``) and return the exit code."""
    return app(args=list(sys.argv[1:] if argv is None else argv), prog_name="beast", standalone_mode=False)


def _version(value: bool) -> None:
    if value:
        console.print(f"beast-tokenizer {beast.__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
    debug: Annotated[
        bool, typer.Option("--debug", help="Show the traceback of errors too (or set BEAST_DEBUG=1).")
    ] = False,
) -> None:
    """BEAST: B-spline Encoded Action Sequence Tokenizer."""
    _state["debug"] = debug


def _image_size(text: str) -> tuple[int, int]:
    """``HxW`` (such as ``120x160``) as positive ints no larger than the renderers hold."""
    from beast.envs.benchmark import check_image_size

    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() and int(p) > 0 for p in parts):
        raise ValueError(f"`--image-size` expected HxW with positive sides such as 120x160, got {text!r}")
    return check_image_size((int(parts[0]), int(parts[1])), "--image-size")


def _read_json_option(path: Path, option: str) -> Any:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"`{option}` {path}: not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"`{option}` {path}: not valid JSON ({_one_line(exc)})") from None


PrintConfig = Annotated[
    bool, typer.Option("--print-config", help="Print the resolved configuration (JSON) and exit without running.")
]
KEY_VALUE_SETTINGS = {"allow_extra_args": True, "ignore_unknown_options": False}


def fields_command(sections: Any, note: str = "") -> type[TyperCommand]:
    """A command class whose ``--help`` ends with its KEY=VALUE fields, made from the config classes.

    ``sections()`` returns ``[(heading, {prefix: config class}, defaults), ...]`` (``defaults``:
    ``{field: value}`` shown instead of the class's, or ``None``); each field is listed as
    ``prefix.field = default  doc`` with the doc of the class docstring
    (:func:`beast._config.field_docs`). It runs only when help is shown, so the configs' imports
    do not slow the command down.
    """

    class _FieldsCommand(TyperCommand):
        @property  # type: ignore[override]
        def epilog(self) -> str:
            from beast._config import fields_help

            lines = ["KEY=VALUE fields (FIELD = default  what it is):", "", "\b"]
            from beast.tokenizer_registry import SHAPE_FIELDS

            for heading, classes, defaults in sections():
                exclude = SHAPE_FIELDS if defaults is not None else ()
                body = fields_help(classes, exclude=exclude, defaults=defaults)
                if body:
                    lines += [heading, *body]
            if note:
                lines += ["", note]
            return "\n".join(lines)

        @epilog.setter
        def epilog(self, value: Any) -> None:  # click sets it in __init__; the property makes it
            pass

    return _FieldsCommand


def tokenizer_sections(
    prefix: str, defaults: dict[str, dict[str, Any]] | None = None
) -> list[tuple[str, dict[str, type], dict[str, Any]]]:
    """Each registered tokenizer's settings under ``prefix`` (``policy.tokenizer``; ``{name}`` for its name).

    ``defaults`` (``{tokenizer: {setting: value}}``) are an owner's starting values over the
    registered ones (a policy's ``tokenizer_defaults``).
    """
    from beast.tokenizer_registry import TOKENIZERS

    out = []
    for name in TOKENIZERS:
        config_class = getattr(TOKENIZERS[name].tokenizer_class, "config_class", None)
        if config_class is not None:
            where = prefix.replace("{name}", name)
            shown = {**TOKENIZERS[name].defaults, **(defaults or {}).get(name, {})}
            out.append((f" {where}.* with tokenizer {name}:", {where: config_class}, shown))
    return out


def parse_key_values(
    items: Sequence[str], sections: dict[str, Any], *, default: str, command: str
) -> dict[str, dict[str, Any]]:
    """``KEY=VALUE`` arguments of a command as ``{section: {field: typed value}}``: one mechanism for every command.

    Parameters
    ----------
    items : sequence of str
        ``section.field=value`` or a bare ``field=value`` (a field of the ``default`` section).
    sections : dict
        Section name to its config dataclass, or to a callable ``(field) -> annotation`` that
        raises ``ValueError`` naming an unknown field (a tokenizer's settings).
    default : str
        The section bare fields belong to.
    command : str
        The command, for the error of a malformed item.

    Values are parsed as ``beast train`` parses them (:func:`beast._config.parse_value`); an
    unknown section or field is one ``ValueError`` naming the dotted path and the known names.
    """
    from beast._config import field_types, parse_value

    out: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ValueError(f"`beast {command}` expected KEY=VALUE arguments such as {default}.FIELD=1, got {item!r}")
        section, _, name = key.rpartition(".")
        section = section or default
        if section not in sections:
            raise ValueError(f"`{key}`: unknown section {section!r}; known: {sorted(sections)}")
        owner = sections[section]
        if isinstance(owner, type):
            new = getattr(owner, "renamed_fields", {}).get(name)
            if new is not None:  # an old name, read for one release
                from beast._config import renamed

                renamed(name, new, section)
                name = new
            types = field_types(owner)
            if name not in types:
                raise ValueError(f"`{key}`: unknown field {name!r} of {section}; known: {sorted(types)}")
            tp = types[name]
        else:
            tp = owner(name)
        out.setdefault(section, {})[name] = parse_value(text, tp)
    return out


def print_config(config: Any) -> None:
    """``--print-config``: the resolved configuration as indented JSON on stdout (paths as text)."""
    from beast._config import _plain
    from beast._io import strict_json

    typer.echo(json.dumps(strict_json(_plain(config)), indent=2, sort_keys=True, default=str))


def command_params(params: dict[str, Any]) -> dict[str, Any]:
    """A command's options for ``--print-config`` (its ``locals()`` at the top): the Typer context and the flag out."""
    return {k: v for k, v in params.items() if k not in ("ctx", "show")}


def cli() -> None:
    """The ``beast`` console script."""
    sys.exit(main())
