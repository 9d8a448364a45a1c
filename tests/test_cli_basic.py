"""The CLI through typer.testing.CliRunner: help text on every command and option, exit codes
and stderr asserted separately, ``--json`` output, progress on stderr, ``assetkit info`` on
the embedded default library."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
import typer.main
from typer.testing import CliRunner

from assetkit.cli import app
from assetkit.cli.progress import PlainSink
from assetkit.library import Library
from assetkit.poses.catalog import read_catalog
from tests.conftest import make_tree, smplh_npz
from tests.pose_fixtures import npy_bytes


def _commands(group, prefix=()):
    for name, cmd in sorted(group.commands.items()):
        yield (*prefix, name), cmd
        if hasattr(cmd, "commands"):  # a group (typer vendors click as typer._click)
            yield from _commands(cmd, (*prefix, name))


COMMANDS = list(_commands(typer.main.get_command(app)))


def run(args, **kw):
    return CliRunner().invoke(app, [str(a) for a in args], **kw)


def test_top_level_help():
    result = run(["--help"])
    assert result.exit_code == 0 and result.stderr == ""
    assert "Usage" in result.stdout and "ingest" in result.stdout and "info" in result.stdout
    bare = run([])
    assert "Usage" in bare.stdout  # no_args_is_help


@pytest.mark.parametrize("path, cmd", COMMANDS, ids=[" ".join(p) for p, _ in COMMANDS])
def test_every_command_and_option_has_help(path, cmd):
    assert cmd.help and cmd.help.strip(), f"{' '.join(path)} has no help text"
    for param in cmd.params:
        if param.param_type_name == "option":
            assert param.help and param.help.strip(), f"{' '.join(path)} {param.opts[0]} has no help"
    result = run([*path, "--help"])
    assert result.exit_code == 0, result.output
    assert result.stderr == ""
    assert "Usage" in result.stdout and cmd.help.split()[0] in result.stdout


def test_core_commands_registered():
    names = {p[0] for p, _ in COMMANDS}
    assert {"ingest", "info"} <= names


def test_unknown_option_is_a_usage_error():
    result = run(["info", "--no-such-option"])
    assert result.exit_code == 2
    assert "No such option" in result.stderr and result.stdout == ""


# --- info ----------------------------------------------------------------------------------
def test_info_on_default_library(default_lib):
    result = run(["info"])
    assert result.exit_code == 0, result.output
    assert result.stderr == ""
    assert result.stdout.startswith(f"library {default_lib.root}\n")
    assert "poses: 36 sequences" in result.stdout and "hand libraries: 2; expression libraries: 2" in result.stdout
    for dataset in ("SynthWalk", "SynthDance", "SynthFit"):
        assert f"    {dataset}: 12 sequences" in result.stdout


def test_info_json_on_default_library(default_lib):
    result = run(["info", "--json"])
    assert result.exit_code == 0 and result.stderr == ""
    info = json.loads(result.stdout)
    p = info["poses"]
    seqs = read_catalog(default_lib).sorted_sequences()
    assert info["library"] == str(default_lib.root) and info["content_hash"] == default_lib.content_hash()
    assert p["sequences"] == len(seqs) == 36
    assert p["frames"] == sum(e.frame_count for e in seqs)
    assert p["hours"] == pytest.approx(p["frames"] / 30 / 3600)
    assert p["stored_fps"] == 30.0
    assert 0 < p["hands_captured_sequences"] < 36  # some captured, some constant MANO-mean
    assert p["hands_captured_sequences"] == sum(e.hands_captured for e in seqs)
    assert sum(d["sequences"] for d in p["datasets"].values()) == 36
    assert {e.source_fps for e in seqs} == {30.0, 60.0, 120.0}


def test_info_on_a_library_by_option_and_env(tmp_path, monkeypatch):
    src = make_tree(
        tmp_path / "src",
        {
            "DS/S1/a_poses.npz": smplh_npz(frames=61, fps=60.0, hands="constant"),
            "DS/S1/b_poses.npz": smplh_npz(frames=31, fps=30.0, seed=2),
            "mano/h___R.npy": npy_bytes(np.zeros((2, 45))),
        },
    )
    lib = tmp_path / "lib"
    assert run(["ingest", src, "-L", lib]).exit_code == 0
    by_option = run(["info", "--library", lib, "--json"])
    monkeypatch.setenv("ASSETKIT_LIBRARY", str(lib))
    by_env = run(["info", "--json"])
    assert by_option.exit_code == by_env.exit_code == 0
    assert json.loads(by_option.stdout) == json.loads(by_env.stdout)
    p = json.loads(by_env.stdout)["poses"]
    # hand-computed: 61 frames at 60 fps -> 31 at 30 fps; 31 at 30 -> 31; one with captured hands
    assert (p["sequences"], p["frames"], p["hands_captured_sequences"]) == (2, 62, 1)
    assert p["hands_captured_frame_share"] == 0.5 and p["hand_libraries"] == 1
    assert p["datasets"] == {
        "DS": {"sequences": 2, "frames": 62, "hours": pytest.approx(62 / 30 / 3600), "hands_captured_sequences": 1}
    }
    text = run(["info", "-L", lib])
    assert "poses: 2 sequences, 62 frames at 30.0 fps" in text.stdout and "(50% of frames)" in text.stdout


@pytest.mark.parametrize("make", ["missing", "empty-folder"])
def test_info_on_a_non_library_exits_2(tmp_path, make):
    target = tmp_path / "nolib"
    if make == "empty-folder":
        target.mkdir()
    result = run(["info", "-L", target])
    assert result.exit_code == 2
    assert result.stdout == ""
    assert result.stderr.startswith(f"error: {target}: ") and "run `assetkit ingest` first" in result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr


# --- ingest ----------------------------------------------------------------------------------
def test_ingest_exit_0_summary_and_progress_on_stderr(tmp_path):
    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": smplh_npz(frames=40), "DS/S1/notes.txt": "hi"})
    lib = tmp_path / "lib"
    result = run(["ingest", src, "--library", lib])
    assert result.exit_code == 0, result.output
    assert result.stdout == f"{lib}: 1 ingested, 0 unchanged, 0 rejected, 1 ignored\n"
    # not a terminal: plain progress lines, on stderr only
    assert "[files] 1/1 files done" in result.stderr and "[source frames] 40 frames done" in result.stderr
    again = run(["ingest", src, "--library", lib])
    assert again.exit_code == 0 and again.stdout.startswith(f"{lib}: 0 ingested, 1 unchanged, 0 rejected")


def test_ingest_json(tmp_path):
    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": smplh_npz(frames=40, fps=60.0)})
    lib = tmp_path / "lib"
    result = run(["ingest", src, "-L", lib, "--json", "--fps", "20"])
    assert result.exit_code == 0
    out = json.loads(result.stdout)  # stdout is only the JSON document
    assert out["library"] == str(lib) and out["counts"] == {"ingested": 1}
    (o,) = out["outcomes"]
    assert (o["status"], o["kind"], o["asset_id"], o["frames"]) == ("ingested", "amass-smplh", "DS/S1/a_poses", 14)
    assert read_catalog(Library(lib)).sequences["DS/S1/a_poses"].stored_fps == 20.0


def test_ingest_source_fps_and_dataset_flags(tmp_path):
    rng = np.random.default_rng(0)
    partial = {
        "root_orient": rng.normal(size=(25, 3)),
        "pose_body": rng.normal(size=(25, 63)),
        "trans": rng.normal(size=(25, 3)),
    }
    src = make_tree(tmp_path / "src", {"take.npz": partial})
    lib = tmp_path / "lib"
    refused = run(["ingest", src / "take.npz", "-L", lib])
    assert refused.exit_code == 1
    assert "missing key 'mocap_frame_rate' (the frame rate); pass --source-fps" in refused.stderr
    ok = run(["ingest", src / "take.npz", "-L", lib, "--source-fps", "50", "--dataset", "Tool"])
    assert ok.exit_code == 0, ok.output
    e = read_catalog(Library(lib)).sequences["Tool/take"]
    assert (e.source_fps, e.fps_origin, e.frame_count, e.dataset) == (50.0, "flag", 15, "Tool")


def test_ingest_missing_source_exits_2_and_creates_nothing(tmp_path):
    result = run(["ingest", tmp_path / "nothing_here", "-L", tmp_path / "lib"])
    assert result.exit_code == 2
    assert f"source path does not exist: {tmp_path / 'nothing_here'}; nothing was ingested" in result.stderr
    assert result.stdout == "" and not (tmp_path / "lib").exists()


def test_ingest_without_sources_needs_a_library_and_creates_it(tmp_path):
    result = run(["ingest"])
    assert result.exit_code == 2 and "ingest needs a target" in result.stderr
    result = run(["ingest", "--library", str(tmp_path / "lib")])
    assert result.exit_code == 0, result.output
    assert "0 ingested, 0 unchanged, 0 rejected" in result.stdout
    assert (tmp_path / "lib" / "catalogs" / "library.usda").is_file()


# --- progress sinks ----------------------------------------------------------------------------
def test_plain_progress_prints_periodic_lines():
    stream = io.StringIO()
    sink = PlainSink(stream, interval=0.0)
    with sink.task("files", total=3, unit="files") as t:
        for _ in range(3):
            t.advance()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 4  # one per advance (interval 0) and the final one
    assert lines[0].startswith("[files] 1/3 files ...") and lines[-1].startswith("[files] 3/3 files done")


def test_plain_progress_is_quiet_between_intervals():
    stream = io.StringIO()
    with PlainSink(stream, interval=3600).task("frames", unit="frames") as t:
        t.advance(10)
        t.set_total(20)
        t.advance(10)
    assert stream.getvalue().splitlines() == [stream.getvalue().splitlines()[0]]
    assert stream.getvalue().startswith("[frames] 20/20 frames done")


def test_info_on_a_library_without_sequences(tmp_path):
    src = make_tree(tmp_path / "src", {"mano/h___L.npy": npy_bytes(np.zeros((3, 45)))})
    lib = tmp_path / "lib"
    assert run(["ingest", src, "-L", lib]).exit_code == 0
    result = run(["info", "-L", lib])
    assert result.exit_code == 0 and result.stderr == ""
    assert "  poses: 0 sequences, 0 frames, 0.00 h;" in result.stdout
    assert "hand libraries: 1; expression libraries: 0" in result.stdout
    assert json.loads(run(["info", "-L", lib, "--json"]).stdout)["poses"]["frames"] == 0


def test_terminal_gets_rich_progress_bars(monkeypatch):
    import sys

    from assetkit.cli.progress import RichSink, make_sink

    class Tty(io.StringIO):
        def isatty(self):
            return True

    fake = Tty()
    monkeypatch.setattr(sys, "stderr", fake)
    with make_sink() as sink:
        assert isinstance(sink, RichSink)
        with sink.task("files", total=2, unit="files") as t:
            t.advance(2)
        with sink.task("source frames", unit="frames") as f:
            f.advance(500)
            f.set_total(500)
    out = fake.getvalue()
    assert "files (files)" in out and "2/2" in out and "source frames (frames)" in out and "500/500" in out


def test_not_a_terminal_gets_plain_lines(monkeypatch):
    import sys

    from assetkit.cli.progress import make_sink

    monkeypatch.setattr(sys, "stderr", io.StringIO())
    with make_sink() as sink:
        assert isinstance(sink, PlainSink)


def test_ingest_needs_an_explicit_library(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from assetkit.cli import app

    monkeypatch.delenv("ASSETKIT_LIBRARY", raising=False)
    src = tmp_path / "x_poses.npz"
    src.write_bytes(b"")
    r = CliRunner().invoke(app, ["ingest", str(src)])
    assert r.exit_code == 2
    assert "--library" in r.stderr and "read-only" in r.stderr


def test_library_that_is_a_file(tmp_path):
    from typer.testing import CliRunner

    from assetkit.cli import app

    f = tmp_path / "lib.txt"
    f.write_text("x")
    r = CliRunner().invoke(app, ["info", "--library", str(f)])
    assert r.exit_code == 2 and "is not a folder" in r.stderr


def test_version():
    from typer.testing import CliRunner

    import assetkit
    from assetkit.cli import app

    r = CliRunner().invoke(app, ["--version"])
    assert r.exit_code == 0 and r.stdout.strip() == f"assetkit {assetkit.__version__}"
