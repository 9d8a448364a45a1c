"""Generated documentation: ``docs/cli.md`` from the typer app, ``docs/qa-rules.md`` from the QA
rule registry. Both walk what is registered, so a new command or rule appears without an edit.

Regenerate after changing a command's options or help, or a rule::

    python -m assetkit.cli.docs            # rewrite docs/cli.md and docs/qa-rules.md
    python -m assetkit.cli.docs --check    # exit 1 when either is stale (what the tests check)
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import typer
from typer.core import TyperGroup

WIDTH = 100  # help is rendered at a fixed width so the file does not depend on the terminal
DOCS = Path(__file__).resolve().parents[2] / "docs"


def click_root() -> TyperGroup:
    """The command tree of the ``assetkit`` typer app (every command registered). Typer
    vendors its click, so commands are typer's classes: groups are :class:`TyperGroup`."""
    import typer.main

    from . import app  # noqa: F401  (importing the package registers every command)
    from .app import app as typer_app

    group = typer.main.get_command(typer_app)
    if not isinstance(group, TyperGroup):
        raise TypeError("the assetkit app is not a command group")
    return group


def iter_commands(group: TyperGroup | None = None, path: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...], Any]]:
    """``(path, command)`` for every leaf command, sorted by path (``("identity", "fit-body")``)."""
    group = group or click_root()
    ctx = typer.Context(group, info_name="assetkit")
    for name in sorted(group.list_commands(ctx)):
        cmd = group.get_command(ctx, name)
        if cmd is None or cmd.hidden:
            continue
        if isinstance(cmd, TyperGroup):
            yield from iter_commands(cmd, (*path, name))
        else:
            yield (*path, name), cmd


def _context(cmd: Any, name: str, parent: Any) -> typer.Context:
    """A context as the command makes its own (its context settings: ``-h``), at :data:`WIDTH`."""
    settings = {**(cmd.context_settings or {}), "terminal_width": WIDTH, "max_content_width": WIDTH}
    return typer.Context(cmd, info_name=name, parent=parent, **settings)


def help_text(path: tuple[str, ...]) -> str:
    """``assetkit <path> --help`` as printed, at :data:`WIDTH` columns."""
    node: Any = click_root()
    ctx = _context(node, "assetkit", None)
    for name in path:
        child = node.get_command(ctx, name) if isinstance(node, TyperGroup) else None
        if child is None:
            raise KeyError(" ".join(path))
        ctx = _context(child, name, ctx)
        node = child
    return node.get_help(ctx)


def cli_markdown() -> str:
    """``docs/cli.md``: the root help, then every command's help, in command-path order."""
    out = [
        "# Command-line reference",
        "",
        "Generated from the typer app by `python -m assetkit.cli.docs` (do not edit by hand;",
        "`tests/test_cli_conventions.py` fails when this file is stale).",
        "",
        "```text",
        help_text(()).rstrip(),
        "```",
        "",
    ]
    for path, _ in iter_commands():
        out += [f"## assetkit {' '.join(path)}", "", "```text", help_text(path).rstrip(), "```", ""]
    return "\n".join(out)


def qa_rules_markdown() -> str:
    """``docs/qa-rules.md``: every registered QA rule (id, severity, catalog, what it checks)."""
    from ..qa.rules import rules_markdown

    return "\n".join(
        [
            "# QA rules",
            "",
            "Generated from the rule registry by `python -m assetkit.cli.docs` (do not edit by hand).",
            "`assetkit qa --list-rules` prints the same list; `--rules` / `--skip` take these ids or",
            "their group prefixes (`integrity`, `usd`, `poses`, `textures`, `clothing`, `coverage`).",
            "",
            "Outcomes: **failed** (the check ran and the asset is wrong), **could not check** (the",
            "check could not run, e.g. an unreadable file; counts as an error for an error rule),",
            "**warning** (worth a look, not wrong). `--fail-on error` (default) exits 1 on any failed",
            "or could-not-check finding of an error rule; `--fail-on warning` on any finding.",
            "",
            rules_markdown().rstrip(),
            "",
        ]
    )


GENERATED = {"cli.md": cli_markdown, "qa-rules.md": qa_rules_markdown}


def stale(docs: Path = DOCS) -> list[str]:
    """Names of the generated files in ``docs`` whose content differs from what they would be now."""
    out = []
    for name, make in GENERATED.items():
        path = docs / name
        if not path.is_file() or path.read_text(encoding="utf-8") != make():
            out.append(name)
    return out


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args == ["--check"]:
        bad = stale()
        for name in bad:
            sys.stderr.write(f"docs/{name} is stale; run `python -m assetkit.cli.docs`\n")
        return 1 if bad else 0
    if args:
        sys.stderr.write("usage: python -m assetkit.cli.docs [--check]\n")
        return 2
    DOCS.mkdir(exist_ok=True)
    for name, make in GENERATED.items():
        (DOCS / name).write_text(make(), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
