"""The typer application and what every command shares: the library option, JSON output,
progress display and the mapping of :class:`AssetkitError` to messages and exit codes.

Exit codes: 0 success; 1 the command ran but some inputs were rejected (or findings reached
the failure level); 2 the command could not run (bad arguments, unusable library).
"""

from __future__ import annotations

import functools
import json
import sys
from typing import Annotated, Any

import typer

from ..errors import AssetkitError

EXIT_OK = 0
EXIT_REJECTED = 1
EXIT_FATAL = 2

app = typer.Typer(
    name="assetkit",
    help="Catalogs, QA reports and sampling tables for synthetic-human asset libraries.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _print_version(value: bool) -> None:
    if value:
        from .. import __version__

        typer.echo(f"assetkit {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_print_version, is_eager=True, help="Print the assetkit version and exit."),
    ] = False,
) -> None:
    """Catalogs, QA reports and sampling tables for synthetic-human asset libraries."""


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
            where = f"{exc.filename}: " if exc.filename else ""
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
