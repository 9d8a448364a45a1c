"""Conventions every command of the CLI keeps, checked by walking the typer app (so a command
added later is checked without an edit here): help text, one real example that parses, a
``--json`` flag, flags shown as flags, enumerated options as choices, shell completion, exit code
130 on Ctrl-C; and ``docs/cli.md`` / ``docs/qa-rules.md`` regenerated from the app and rules."""

from __future__ import annotations

import importlib.util
import re
import shlex
from pathlib import Path

import pytest
import typer
from typer.core import TyperGroup, TyperOption
from typer.testing import CliRunner

from assetkit.cli import app
from assetkit.cli.docs import DOCS, cli_markdown, help_text, iter_commands, qa_rules_markdown

COMMANDS = list(iter_commands())
IDS = [" ".join(path) for path, _ in COMMANDS]
REPO = Path(__file__).resolve().parents[1]


def examples(text: str) -> list[str]:
    """The ``assetkit ...`` lines of a help text's example block."""
    return [line.strip() for line in text.splitlines() if line.strip().startswith("assetkit ")]


def parse(line: str) -> typer.Context:
    """Parse one ``assetkit ...`` command line as the CLI would (options, types, choices),
    without running it; raises typer's usage errors (:class:`typer.TyperException`)."""
    from assetkit.cli.docs import click_root

    words = shlex.split(line, comments=True)[1:]  # a trailing "# ..." is a shell comment
    node = click_root()
    name = "assetkit"
    while isinstance(node, TyperGroup):
        name, words = words[0], words[1:]
        cmd = node.get_command(typer.Context(node), name)
        assert cmd is not None, f"{line}: no command {name!r}"
        node = cmd
    return node.make_context(name, words)


def test_the_app_has_commands():
    assert {"ingest", "info", "qa", "sample", "sample-poses", "identity fit-body"} <= set(IDS)


@pytest.mark.parametrize("path, cmd", COMMANDS, ids=IDS)
def test_command_conventions(path, cmd):
    text = help_text(path)
    assert cmd.help and cmd.help.strip(), "no help text"
    assert "<bool>" not in text, "a boolean option is shown with a value"
    assert "Example" in text, "no example in the help"
    lines = examples(text)
    prefix = "assetkit " + " ".join(path)
    assert any(line.startswith(prefix) for line in lines), f"no example line starts with {prefix!r}"
    for line in lines:
        parse(line)  # a usage error here means the example is wrong
    opts = {o: p for p in cmd.params if isinstance(p, TyperOption) for o in p.opts}
    assert "--json" in opts and opts["--json"].is_flag, "no --json flag"
    for p in cmd.params:
        if isinstance(p, TyperOption) and p.help and not p.is_flag and not p.type_descriptor.is_choice:
            # "a | b | c" in an option's help lists values: they belong in a choice.
            assert not re.search(r"^[a-z0-9-]+ \| [a-z0-9-]+", p.help), f"{p.opts[0]} lists values but is no choice"


def test_root_help_documents_exit_codes_and_completion():
    text = help_text(())
    for code in ("0", "1", "2", "130"):
        assert re.search(rf"\b{code}\b", text)
    assert "Ctrl-C" in text
    assert "--install-completion" in text and "--show-completion" in text


def test_ctrl_c_exits_130(monkeypatch):
    import assetkit.api

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(assetkit.api, "open_library", interrupted)
    result = CliRunner().invoke(app, ["info"])
    assert result.exit_code == 130 and "interrupted" in result.stderr


def test_examples_in_readme_and_docs_parse():
    """Every ``assetkit ...`` line in the README's and docs' shell blocks is a valid command line."""
    lines = []
    for page in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]:
        if page.name in ("cli.md",):  # generated from the help texts, checked above
            continue
        blocks = re.findall(r"```sh\n(.*?)```", page.read_text(encoding="utf-8"), flags=re.S)
        lines += [(page.name, line) for block in blocks for line in examples(block)]
    assert len(lines) >= 8
    for name, line in lines:
        try:
            parse(line)
        except typer.TyperException as exc:
            pytest.fail(f"{name}: {line}: {exc}")


@pytest.mark.parametrize("name, make", [("cli.md", cli_markdown), ("qa-rules.md", qa_rules_markdown)])
def test_generated_docs_are_current(name, make):
    path = DOCS / name
    assert path.is_file(), f"docs/{name} missing: run `python -m assetkit.cli.docs`"
    assert path.read_text(encoding="utf-8") == make(), f"docs/{name} is stale: run `python -m assetkit.cli.docs`"


# Examples that need a library of the user's own (--library mylib) or run for long (a full QA
# report) are parsed above but not run here; QA has its own tests.
SLOW_OR_OWN = ("--library", "assetkit qa ")


def test_help_examples_run_on_the_default_library(default_lib, tmp_path, monkeypatch):
    """The examples use ids that exist in the embedded default library: they run and exit 0
    (sample-poses first, so export-pose finds the table it writes)."""
    monkeypatch.chdir(tmp_path)
    lines = [line for path, _ in COMMANDS for line in examples(help_text(path))]
    lines = sorted((line for line in lines if not any(s in line for s in SLOW_OR_OWN)), key=lambda s: "export" in s)
    assert len(lines) >= 8
    # `assetkit render` needs Blender as a Python module (scripts/test.sh installs it where bpy
    # exists for the Python): without it the render examples are left out and the test says so
    no_bpy = importlib.util.find_spec("bpy") is None
    left_out = [line for line in lines if no_bpy and line.startswith("assetkit render ")]
    for line in lines:
        if line in left_out:
            continue
        result = CliRunner().invoke(app, shlex.split(line, comments=True)[1:])
        assert result.exit_code == 0, f"{line}: exit {result.exit_code}\n{result.output}"
    if left_out:
        pytest.skip(f"bpy is not installed: {len(left_out)} `assetkit render` example(s) not run; the others passed")
