"""The typer application and what every command shares: the library option, JSON output,
progress display and the mapping of :class:`AssetkitError` to messages and exit codes.

Exit codes: 0 success; 1 the command ran but some inputs were rejected (or findings reached
the failure level); 2 the command could not run (bad arguments, unusable library); 130
interrupted (Ctrl-C).

Conventions every command keeps (``tests/test_cli_conventions.py`` walks the app and checks
them, so a new command is held to them without an edit there): a help text with one real
example (ids that exist in the embedded default library), a ``--json`` flag, boolean options
as flags, enumerated options as choices (``Literal`` types). Help is plain click formatting
(``rich_markup_mode=None``), which shows flags without a value placeholder and choices as
``<a|b>``, and is what ``docs/cli.md`` is generated from (``python -m assetkit.cli.docs``).
"""

from __future__ import annotations

import contextlib
import functools
import json
import sys
import warnings
from collections.abc import Iterator
from typing import Annotated, Any, Literal

import typer

from ..errors import AssetkitError

EXIT_OK = 0
EXIT_REJECTED = 1
EXIT_FATAL = 2

ROOT_HELP = """Catalogs, QA reports and sampling tables for synthetic-human asset libraries.

Every command works on --library DIR (or $ASSETKIT_LIBRARY), else on the embedded default
library, and prints its result as JSON with --json. `assetkit COMMAND --help` shows each
command's options and an example.

Exit codes: 0 success; 1 the command ran but some inputs were rejected (or QA findings reached
--fail-on); 2 the command could not run (bad arguments, unusable library); 130 interrupted by
Ctrl-C (what was being written is left as it was: catalogs and tables are replaced atomically).
"""

TYPER_SETTINGS: dict[str, Any] = {
    # A bare group prints its help on stdout and exits 0 (help_when_bare), as before plain help:
    # click's own no_args_is_help now writes it to stderr with exit 2.
    "invoke_without_command": True,
    "rich_markup_mode": None,  # plain click help: flags without "<bool>", choices as <a|b>
    "pretty_exceptions_enable": False,
    "context_settings": {"help_option_names": ["-h", "--help"]},
}

app = typer.Typer(name="assetkit", help=ROOT_HELP, add_completion=True, **TYPER_SETTINGS)


def _print_version(value: bool) -> None:
    if value:
        from ..version import __version__

        typer.echo(f"assetkit {__version__}")
        raise typer.Exit()


def help_when_bare(ctx: typer.Context) -> None:
    """A group called without a command prints its help (stdout, exit 0)."""
    if ctx.invoked_subcommand is None:
        typer.echo(ctx.get_help())
        raise typer.Exit(EXIT_OK)


@app.callback()
def _root(
    ctx: typer.Context,
    version: Annotated[
        bool,
        typer.Option("--version", callback=_print_version, is_eager=True, help="Print the assetkit version and exit."),
    ] = False,
) -> None:
    """Catalogs, QA reports and sampling tables for synthetic-human asset libraries."""
    help_when_bare(ctx)


# Enumerated option values: typer shows Literal types as choices and rejects anything else.
TableFormat = Literal["parquet", "csv", "jsonl"]
Metric = Literal["redmean", "ciede2000"]
Gender = Literal["male", "female", "neutral"]

FormatOpt = Annotated[
    TableFormat | None,
    typer.Option("--format", help="Table format (default: from the --out suffix, else parquet).", show_default=False),
]

LibraryOpt = Annotated[
    str | None,
    typer.Option(
        "--library",
        "-L",
        envvar="ASSETKIT_LIBRARY",
        help="Library folder. Default: $ASSETKIT_LIBRARY, else the embedded default library.",
        show_default=False,
    ),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print the result as JSON on stdout.")]
EXAMPLE = "Example:"  # the heading every command's help carries above its example


def open_lib(library: str | None, *, create: bool = False):
    """The library a command works on (``--library``, else ``$ASSETKIT_LIBRARY`` through the
    option's envvar, else the embedded default), as an :class:`assetkit.api.Library`."""
    from ..api import open_library

    return open_library(library, create=create)


WorkersOpt = Annotated[
    int | None,
    typer.Option(
        "--workers",
        help="Run the work on a local Dask cluster of N worker processes (needs assetkit[dask]).",
        show_default=False,
    ),
]
SchedulerOpt = Annotated[
    str | None,
    typer.Option(
        "--scheduler",
        help="Run the work on an existing Dask cluster, e.g. tcp://host:8786 (library, sources and output "
        "on a shared filesystem).",
        show_default=False,
    ),
]


def err(message: str) -> None:
    """One line on stderr."""
    sys.stderr.write(message.rstrip("\n") + "\n")
    sys.stderr.flush()


@contextlib.contextmanager
def reported_warnings() -> Iterator[None]:
    """Around a library call: each :class:`~assetkit.errors.AssetkitWarning` it raises (a
    damaged cache, a skipped file) is printed as ``warning: ...`` on stderr when the call ends,
    also when it raises (the warning may explain the error); every other warning is re-emitted
    as Python would have shown it without this block (its filters apply)."""
    from ..errors import AssetkitWarning

    caught: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", AssetkitWarning)
            yield
    finally:
        for w in caught:
            if issubclass(w.category, AssetkitWarning):
                err(f"warning: {w.message}")
            else:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)


def emit_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(obj, indent=2, sort_keys=True, default=str) + "\n")


def handle_errors(fn):
    """Turn AssetkitError (and OS errors on library files) into ``error: ...`` and exit 2."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except AssetkitError as exc:
            err(f"error: {exc}")
            raise typer.Exit(EXIT_FATAL) from None
        except OSError as exc:  # the library folder itself cannot be written (input files are per-file outcomes)
            # a failed rename names (temp, target): the file the user asked for is the target
            name = exc.filename2 or exc.filename
            where = f"{name}: " if name else ""
            err(f"error: {where}{exc.strerror or exc}")
            raise typer.Exit(EXIT_FATAL) from None
        except KeyboardInterrupt:
            err("interrupted; the library is unchanged where the write had not finished")
            raise typer.Exit(130) from None

    return wrapper


def command(*args, **kwargs):
    """``@command("name")``: register a typer command wrapped by :func:`handle_errors`."""

    def deco(fn):
        return app.command(*args, **kwargs)(handle_errors(fn))

    return deco


def progress_sink():
    """A rich progress display on a terminal, periodic plain lines otherwise (CI logs)."""
    from .progress import make_sink

    return make_sink()
