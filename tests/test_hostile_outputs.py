"""Outputs go only to regular files or new paths: every ``--out`` (and ``qa --json``) that
names a FIFO, a character device, a socket or a directory is refused with exit 2, and the
node is left as it was. The nodes are made in tmp_path (the tests run as root in CI; where
``mknod`` is not permitted that case skips)."""

from __future__ import annotations

import os
import socket
import stat

import pytest
from typer.testing import CliRunner

from assetkit.atomic import atomic_write_text
from assetkit.cli import app
from assetkit.errors import BadOutput
from assetkit.safe_io import check_output_dir, check_output_path


def run(args):
    return CliRunner().invoke(app, [str(a) for a in args])


def _fifo(tmp_path, name="out.fifo.parquet"):
    path = tmp_path / name
    os.mkfifo(path)
    return path


def _chardev(tmp_path, name="full.parquet"):
    path = tmp_path / name
    try:
        os.mknod(path, 0o666 | stat.S_IFCHR, os.makedev(1, 7))  # the numbers of /dev/full
    except PermissionError:
        pytest.skip("mknod of a character device needs root (CAP_MKNOD)")
    return path


def _socket(tmp_path):
    path = tmp_path / "s.parquet"
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(path))
    sock.close()
    return path


def _directory(tmp_path):
    path = tmp_path / "dir.parquet"
    path.mkdir()
    return path


NODES = {"fifo": _fifo, "chardev": _chardev, "socket": _socket, "directory": _directory}
KIND_WORD = {"fifo": "FIFO", "chardev": "character device", "socket": "socket", "directory": "directory"}


@pytest.mark.parametrize("node", sorted(NODES))
def test_atomic_write_refuses_special_targets(tmp_path, node):
    path = NODES[node](tmp_path)
    mode = os.lstat(path).st_mode
    with pytest.raises(BadOutput, match=KIND_WORD[node]):
        atomic_write_text(path, "x")
    assert os.lstat(path).st_mode == mode  # the node is still what it was
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]


def test_symlink_to_a_device_is_refused(tmp_path):
    target = _fifo(tmp_path)
    link = tmp_path / "link.parquet"
    link.symlink_to(target)
    with pytest.raises(BadOutput, match="FIFO"):
        check_output_path(link)
    assert link.is_symlink()


def test_regular_and_new_paths_are_accepted(tmp_path):
    (tmp_path / "old.txt").write_text("old")
    atomic_write_text(tmp_path / "old.txt", "new")
    atomic_write_text(tmp_path / "sub" / "new.txt", "new")
    assert (tmp_path / "old.txt").read_text() == "new" and (tmp_path / "sub" / "new.txt").read_text() == "new"
    check_output_dir(tmp_path)
    check_output_dir(tmp_path / "not-yet")
    with pytest.raises(BadOutput, match="must be a folder, but it is a regular file"):
        check_output_dir(tmp_path / "old.txt")
    with pytest.raises(BadOutput, match="FIFO"):
        check_output_dir(_fifo(tmp_path))


@pytest.mark.parametrize("node", ["fifo", "chardev"])
@pytest.mark.parametrize(
    "command",
    [
        ["sample-poses", "--n", "5"],
        ["sample-clothing", "--n", "5"],
        ["sample-identities", "--n", "5"],
        ["sample-textures", "--n", "5"],
    ],
    ids=lambda c: c[0] if isinstance(c, list) else c,
)
def test_cli_tables_refuse_special_out(default_lib, tmp_path, command, node):
    path = NODES[node](tmp_path)
    mode = os.lstat(path).st_mode
    result = run([*command, "-L", default_lib.root, "--out", path])
    assert result.exit_code == 2, result.output
    assert "not a regular" in result.stderr or KIND_WORD[node] in result.stderr
    assert "Traceback" not in result.output
    assert os.lstat(path).st_mode == mode


@pytest.mark.parametrize("node", ["fifo", "chardev"])
def test_qa_json_and_html_refuse_special_out(default_lib, tmp_path, node):
    path = NODES[node](tmp_path)
    for flag in ("--json-out", "--out"):
        result = run(["qa", "-L", default_lib.root, flag, path])
        assert result.exit_code == 2, result.output
        assert KIND_WORD[node] in result.stderr and "Traceback" not in result.output
        assert stat.S_ISREG(os.lstat(path).st_mode) is False


def test_sample_recipes_refuse_a_fifo_as_out_folder(default_lib, tmp_path):
    path = _fifo(tmp_path)
    result = run(["sample", "-L", default_lib.root, "--n", "3", "--out", path])
    assert result.exit_code == 2, result.output
    assert "must be a folder" in result.stderr and stat.S_ISFIFO(os.lstat(path).st_mode)


@pytest.mark.parametrize("node", ["fifo", "chardev"])
def test_export_pose_refuses_special_out(default_lib, tmp_path, node):
    table = tmp_path / "p.parquet"
    assert run(["sample-poses", "-L", default_lib.root, "--n", "3", "--out", table]).exit_code == 0
    for fmt, name in (("smpl", "row.smpl"), ("usd", "row.usda"), ("usd", "row.usdc")):
        path = NODES[node](tmp_path, name)
        result = run(["export-pose", table, "--row", "0", "--format", fmt, "--out", path])
        assert result.exit_code == 2, result.output
        assert KIND_WORD[node] in result.stderr and "Traceback" not in result.output
        assert not stat.S_ISREG(os.lstat(path).st_mode)
