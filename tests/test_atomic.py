"""The one atomic folder swap (assetkit.atomic): all or nothing, for a new folder or a replaced one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from assetkit.atomic import TEMP_PREFIX, atomic_folder, commit_folder, remove_stale_temps, temp_folder


def _tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_new_folder_appears_whole(tmp_path):
    target = tmp_path / "data" / "seg-000001"
    with atomic_folder(target) as tmp:
        assert tmp.parent == target.parent and tmp.name.startswith(TEMP_PREFIX)
        (tmp / "a.npy").write_bytes(b"a")
        (tmp / "sub").mkdir()
        (tmp / "sub" / "b.json").write_text("{}")
        assert not target.exists()
    assert _tree(target) == {"a.npy": b"a", "sub/b.json": b"{}"}
    assert sorted(p.name for p in target.parent.iterdir()) == ["seg-000001"]  # no temp left


def test_replace_swaps_the_whole_folder(tmp_path):
    target = tmp_path / "classes"
    with atomic_folder(target) as tmp:
        (tmp / "old.npy").write_bytes(b"1")
        (tmp / "meta.json").write_text("old")
    with atomic_folder(target, replace=True) as tmp:
        (tmp / "meta.json").write_text("new")
    assert _tree(target) == {"meta.json": b"new"}  # nothing of the old fit remains
    assert [p.name for p in tmp_path.iterdir()] == ["classes"]


def test_existing_target_is_not_replaced_unless_asked(tmp_path):
    target = tmp_path / "v1"
    target.mkdir()
    (target / "keep").write_text("kept")
    tmp = temp_folder(target)
    (tmp / "x").write_text("new")
    with pytest.raises(FileExistsError):
        commit_folder(tmp, target)
    assert _tree(target) == {"keep": b"kept"} and tmp.is_dir()


def test_an_exception_leaves_the_target_untouched(tmp_path):
    target = tmp_path / "classes"
    with atomic_folder(target) as tmp:
        (tmp / "meta.json").write_text("old")
    with pytest.raises(RuntimeError), atomic_folder(target, replace=True) as tmp:
        (tmp / "meta.json").write_text("half")
        raise RuntimeError("killed mid-write")
    assert _tree(target) == {"meta.json": b"old"}
    assert [p.name for p in tmp_path.iterdir()] == ["classes"]


def test_a_killed_writer_leaves_only_a_temp_that_is_swept(tmp_path):
    """SIGKILL while the temp folder is being filled: the target never appears, and the temp
    folder is what remove_stale_temps removes (as ingest does under the lock)."""
    target = tmp_path / "seg-000001"
    marker = tmp_path / "filling"
    code = (
        "import sys, time\n"
        "from pathlib import Path\n"
        "from assetkit.atomic import atomic_folder\n"
        f"with atomic_folder(Path({str(target)!r})) as tmp:\n"
        "    (tmp / 'a.npy').write_bytes(b'x' * 1000)\n"
        f"    Path({str(marker)!r}).write_text('')\n"
        "    time.sleep(60)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.Popen([sys.executable, "-c", code], env=env)
    try:
        deadline = time.monotonic() + 30
        while not marker.exists():
            assert proc.poll() is None and time.monotonic() < deadline, "writer did not start"
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not target.exists()
    leftovers = [p for p in tmp_path.iterdir() if p.name.startswith(TEMP_PREFIX)]
    assert len(leftovers) == 1 and (leftovers[0] / "a.npy").is_file()
    assert remove_stale_temps(tmp_path) == leftovers
    assert sorted(p.name for p in tmp_path.iterdir()) == ["filling"]
