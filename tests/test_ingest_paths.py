"""The pose ingest pipeline after the speed work (issue 19.2): the same bytes as before, reading
only what changed.

- the store and catalog of a mixed tree are the bytes the pre-change ingest wrote (pinned);
- resampling before assembling the layout, in float32, gives the rows the float64 path gave;
- the min/max shortcut never lets through what the exact value checks refuse;
- a no-op re-ingest reads no file (stat rule), a touched but identical file is read and not
  re-stored, a changed one is re-stored even with its size and mtime put back.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from assetkit import file_stat
from assetkit.errors import AssetkitError
from assetkit.ingest import IngestOptions, ingest
from assetkit.library import Library
from assetkit.ordered import in_order
from assetkit.poses import ingest as pose_ingest
from assetkit.poses import readers
from assetkit.poses.catalog import read_catalog
from assetkit.poses.paths import SOURCE_STATS
from assetkit.poses.records import Motion
from assetkit.poses.source_stats import read_source_stats
from tests.conftest import make_tree, smplh_npz
from tests.ingest_fixtures import mixed_pose_tree

# Written by the ingest before the speed work (main at 99168ed) from mixed_pose_tree: the
# column hashes of the segment, and the catalog entries without the sources' sha256 (np.savez
# stamps zip members with the current time, so an npz's bytes change from run to run).
PINNED_COLUMNS = {
    "frame": "sha256:f867bc1b5d0cba3cc43021e564dabf537a866676211f42a602c6fa9603ce6538",
    "jaw": "sha256:ef4c15c82cf77dd980161f48d4c43af71009ac860a5dff84f996ca35a60f623e",
    "pose": "sha256:578a54ed169b946e972cb4e76a24005a53ed66c4ce8006fe54d46b61f034d3a7",
    "sequence": "sha256:d0f11d4396b7886d8e0f3d36db2ce3a90062250cf000084cb7309c734e04e7ab",
    "source_frame": "sha256:7fb3101c3331df736827a6428a30376376659cb9eac9d9fa1eb75f944030d87f",
    "time": "sha256:4de63a41f9e1d6fee7086c07b7ff997b7884c41be996a8999daf45cd9b90f488",
    "trans": "sha256:1fb1ac02e331ce52855879a12e317890c76d1aaee9f33b85d6e6c15834340bd1",
}
PINNED_ENTRIES = "2544f3a44b3d2a50ab41e44ce0ed11050d0ed557dd984cd0c45d8154dd0899ff"
HOUR_AGO = time.time() - 3600


def _entries_digest(lib: Library) -> str:
    index = json.loads(lib.path("data/poses/catalog-index.json").read_text())
    entries = [{k: v for k, v in e.items() if k != "source_sha256"} for e in index["sequences"] + index["libraries"]]
    return hashlib.sha256(json.dumps(entries, sort_keys=True).encode()).hexdigest()


def test_store_and_catalog_are_the_bytes_the_previous_ingest_wrote(tmp_path):
    src = mixed_pose_tree(tmp_path / "src")
    for threads in (1, 3):
        lib = Library(tmp_path / f"lib{threads}")
        report = ingest(lib, [src], IngestOptions(workers=threads))
        assert report.counts == {"ingested": 11, "recognised": 1, "rejected": 2}
        meta = json.loads(lib.path("data/poses/store/seg-000001/segment.json").read_text())
        assert meta["rows"] == 287 and meta["sha256"] == PINNED_COLUMNS
        assert _entries_digest(lib) == PINNED_ENTRIES
        # the catalog index is the parsed layer (read_catalog checks its hash against it)
        assert len(read_catalog(lib).sequences) == 10
    assert (tmp_path / "lib1/catalogs/poses.usda").read_bytes() == (tmp_path / "lib3/catalogs/poses.usda").read_bytes()


# --- resampling the blocks straight into float32 ------------------------------------------
def _motion(blocks, frames: int) -> Motion:
    zeros = np.zeros((frames, 3))
    return Motion("test", "smplh", 30.0, tuple(blocks), zeros, zeros, np.zeros(0), None)


@settings(max_examples=40, deadline=None)
@given(
    frames=st.integers(1, 40),
    smplx=st.booleans(),
    seed=st.integers(0, 2**16),
    scale=st.sampled_from([1e-3, 0.3, 3.0, 1e5]),
)
def test_pose_rows_are_the_assembled_pose_cast(frames, smplx, seed, scale):
    rng = np.random.default_rng(seed)
    full = rng.normal(0, scale, (frames, 165))
    if smplx:  # column views of one array, as the MoSh and unsplit SMPL-X readers give
        blocks = [(0, full[:, 0:66]), (66, full[:, 75:165]), (156, full[:, 69:75])]
    else:
        blocks = [(0, np.ascontiguousarray(full[:, :156]))]
    m = _motion(blocks, frames)
    pose = m.pose
    assert pose.shape == (frames, 162) and pose.dtype == np.float64
    if not smplx:
        assert not pose[:, 156:].any()  # SMPL+H has no eyes
    rows = np.sort(rng.integers(0, frames, rng.integers(1, 2 * frames + 1)))
    got = m.pose_rows(rows, np.float32)
    assert got.dtype == np.float32 and got.tobytes() == pose[rows].astype(np.float32).tobytes()
    lo, hi = m.column_ranges
    np.testing.assert_array_equal(lo, pose.min(axis=0))
    np.testing.assert_array_equal(hi, pose.max(axis=0))


def _exact_checks_pass(m: Motion) -> bool:
    try:
        for key in ("pose", "jaw", "trans"):
            readers._check_finite(getattr(m, key), key, "x")
        readers._check_rotations(m.pose, "pose", "x")
        readers._check_rotations(m.jaw, "jaw", "x")
        readers.check_stored_finite(m.trans, "trans", "x")
        readers.check_bound(m.trans, readers.MAX_TRANSLATION_M, "trans", "m", "x")
    except AssetkitError:
        return False
    return True


@settings(max_examples=150, deadline=None)
@given(
    frames=st.integers(1, 6),
    seed=st.integers(0, 2**16),
    angle=st.sampled_from([0.5, 7.0, 12.5, 4 * np.pi - 1e-12, 4 * np.pi, 13.0, 1e300]),
    trans=st.sampled_from([1.0, 9999.0, 1e4, 1.0001e4, 1e39]),
    poison=st.sampled_from([None, np.nan, np.inf, -np.inf]),
)
def test_the_min_max_shortcut_never_passes_a_refused_motion(frames, seed, angle, trans, poison):
    rng = np.random.default_rng(seed)
    pose = rng.uniform(-1, 1, (frames, 156)) * angle / np.sqrt(3)
    tr = rng.uniform(-1, 1, (frames, 3)) * trans
    if poison is not None:
        (pose if seed % 2 else tr)[rng.integers(frames), rng.integers(3)] = poison
    m = Motion("test", "smplh", 30.0, ((0, pose),), np.zeros((frames, 3)), tr, np.zeros(0), None)
    exact = _exact_checks_pass(m)
    if readers._plainly_valid(m):
        assert exact
    # _check_motion agrees with the exact checks either way (the shortcut only skips work)
    try:
        readers._check_motion(m, "x")
        checked = True
    except AssetkitError:
        checked = False
    assert checked == exact


def test_ordinary_capture_takes_the_shortcut():
    m = _motion([(0, np.random.default_rng(0).normal(0, 0.4, (50, 156)))], 50)
    assert readers._plainly_valid(m)


# --- results in input order --------------------------------------------------------------
def test_in_order_keeps_input_order_and_bounds_what_is_in_flight():
    submitted: list[int] = []
    taken: list[int] = []
    with ThreadPoolExecutor(4) as pool:

        def submit(i: int):
            submitted.append(i)
            assert len(submitted) - len(taken) <= 3 + 1  # the window, and the one being taken
            return pool.submit(lambda: (time.sleep(0.02 * (5 - i % 5)), i * i)[1])  # later items finish first

        for i, r in in_order(submit, range(12), 3):
            taken.append(i)
            assert r == i * i
    assert taken == list(range(12))
    assert list(in_order(submit, [], 3)) == []


# --- skipping unchanged files by their stat ----------------------------------------------
def _old(path: Path, when: float = HOUR_AGO) -> None:
    os.utime(path, (when, when))


QUICK_RACY = 50_000_000  # ns: a short racy window, so tests need not wait RACY_NS after writing


@pytest.fixture
def counted(monkeypatch):
    """The files the reader function is asked to read, in this process's threads (and a racy
    window of QUICK_RACY)."""
    monkeypatch.setattr(file_stat, "RACY_NS", QUICK_RACY)
    read: list[str] = []
    real = pose_ingest.prepare_pose_file

    def prepare(path, *a, **k):
        read.append(Path(path).name)
        return real(path, *a, **k)

    monkeypatch.setattr(pose_ingest, "prepare_pose_file", prepare)
    return read


def _tree(tmp_path: Path) -> Path:
    src = make_tree(tmp_path / "src", {f"DS/S1/t{i}_poses.npz": smplh_npz(frames=30 + i, seed=i) for i in range(4)})
    for p in src.rglob("*.npz"):
        _old(p, HOUR_AGO - 60)  # files as they come from a download: not written just now
    _settle()
    return src


def _settle() -> None:
    time.sleep(2 * QUICK_RACY / 1e9)  # ctime is "now" after any write or utime


def test_no_op_reingest_reads_no_file(tmp_path, counted):
    src = _tree(tmp_path)
    lib = Library(tmp_path / "lib")
    assert ingest(lib, [src]).counts == {"ingested": 4}
    assert sorted(counted) == [f"t{i}_poses.npz" for i in range(4)]
    assert len(read_source_stats(lib)) == 4
    counted.clear()
    before = {p.name: p.read_bytes() for p in lib.root.rglob("*") if p.is_file() and p.suffix in (".usda", ".npy")}
    report = ingest(lib, [src])
    assert report.counts == {"unchanged": 4} and counted == []
    assert {
        p.name: p.read_bytes() for p in lib.root.rglob("*") if p.is_file() and p.suffix in (".usda", ".npy")
    } == before


def test_touched_identical_file_is_read_and_not_restored_changed_file_is(tmp_path, counted):
    src = _tree(tmp_path)
    lib = Library(tmp_path / "lib")
    ingest(lib, [src])
    segments = sorted(p.name for p in lib.path("data/poses/store").iterdir())
    catalog = lib.catalog("poses").read_bytes()
    counted.clear()
    touched = src / "DS/S1/t1_poses.npz"
    _old(touched, HOUR_AGO + 5)  # `touch`: new mtime, same bytes
    _settle()
    report = ingest(lib, [src])
    assert report.counts == {"unchanged": 4} and counted == ["t1_poses.npz"]  # hashed, found the same
    assert sorted(p.name for p in lib.path("data/poses/store").iterdir()) == segments
    assert lib.catalog("poses").read_bytes() == catalog
    counted.clear()
    assert ingest(lib, [src]).counts == {"unchanged": 4} and counted == []  # its new stat was recorded

    # changed bytes of the same size, with the recorded mtime put back: ctime still differs
    changed = src / "DS/S1/t2_poses.npz"
    st_before = changed.stat()
    data = bytearray(changed.read_bytes())
    other = smplh_npz(frames=32, seed=99)
    buf = (tmp_path / "other.npz").open("wb")
    np.savez(buf, **other)
    buf.close()
    new = (tmp_path / "other.npz").read_bytes()
    assert len(new) == len(data)  # same shapes and keys: the same size
    changed.write_bytes(new)
    os.utime(changed, ns=(st_before.st_atime_ns, st_before.st_mtime_ns))
    _settle()
    assert changed.stat().st_size == st_before.st_size and changed.stat().st_mtime_ns == st_before.st_mtime_ns
    counted.clear()
    report = ingest(lib, [src])
    assert report.counts == {"ingested": 1, "unchanged": 3} and counted == ["t2_poses.npz"]
    assert read_catalog(lib).sequences["DS/S1/t2_poses"].source_sha256 == "sha256:" + hashlib.sha256(new).hexdigest()


def test_a_stat_taken_right_after_a_write_is_not_trusted(tmp_path, counted, monkeypatch):
    src = _tree(tmp_path)
    monkeypatch.setattr(file_stat, "RACY_NS", 1_000_000_000)
    time.sleep(1.1)  # the others' ctime is now older than the window
    fresh = src / "DS/S1/t0_poses.npz"
    fresh.write_bytes(fresh.read_bytes())  # written now: within the window of the stat
    lib = Library(tmp_path / "lib")
    ingest(lib, [src])
    assert "DS/S1/t0_poses" not in read_source_stats(lib) and len(read_source_stats(lib)) == 3
    counted.clear()
    time.sleep(1.1)
    assert ingest(lib, [src]).counts == {"unchanged": 4} and counted == ["t0_poses.npz"]
    assert len(read_source_stats(lib)) == 4  # by now its stat is old enough to be trusted


@pytest.mark.parametrize("garbage", [b"", b"{not json", b'{"version": 99, "files": {}}', b'{"version": 1, "files": 3}'])
def test_an_unusable_stats_file_only_costs_the_reading(tmp_path, counted, garbage):
    src = _tree(tmp_path)
    lib = Library(tmp_path / "lib")
    ingest(lib, [src])
    lib.path(SOURCE_STATS).write_bytes(garbage)
    counted.clear()
    assert ingest(lib, [src]).counts == {"unchanged": 4} and len(counted) == 4
    assert len(read_source_stats(lib)) == 4  # rewritten


def test_an_ingest_of_one_folder_keeps_the_stats_of_the_others(tmp_path, counted):
    """Stats recorded by an earlier run for files this run does not see are kept when it
    rewrites the stats file, so the next ingest of those files still reads none of them."""
    src = _tree(tmp_path)
    other = make_tree(tmp_path / "other", {"DS2/S1/u_poses.npz": smplh_npz(frames=33, seed=7)})
    _old(other / "DS2/S1/u_poses.npz", HOUR_AGO - 60)
    _settle()
    lib = Library(tmp_path / "lib")
    ingest(lib, [src, other])
    _old(src / "DS/S1/t1_poses.npz", HOUR_AGO + 5)  # touched: this run records a new stat
    _settle()
    ingest(lib, [src])
    assert "DS2/S1/u_poses" in read_source_stats(lib)
    counted.clear()
    assert ingest(lib, [other]).counts == {"unchanged": 1} and counted == []


def test_stats_do_not_outlive_the_entry_they_vouch_for(tmp_path, counted):
    """A file replaced by a bad one keeps its old catalog entry; its new stat is not recorded,
    and the old one no longer matches, so it is read every time until fixed."""
    src = _tree(tmp_path)
    lib = Library(tmp_path / "lib")
    ingest(lib, [src])
    bad = src / "DS/S1/t3_poses.npz"
    bad.write_bytes(b"PK\x03\x04 truncated")
    _old(bad)
    for _ in range(2):
        counted.clear()
        report = ingest(lib, [src])
        assert report.counts == {"rejected": 1, "unchanged": 3} and counted == ["t3_poses.npz"]
    assert "DS/S1/t3_poses" in read_catalog(lib).sequences


@settings(max_examples=60, deadline=None)
@given(
    shape=st.lists(st.integers(0, 70000), max_size=3).map(tuple),
    dtype=st.sampled_from(["<f8", "<f4", ">f8", "<i8", "<i4", "|u1", "|b1", "<c16", "<U3", "|S2"]),
    fortran=st.booleans(),
)
def test_the_plain_header_parser_reads_what_numpy_reads(shape, dtype, fortran):
    import io

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": np.dtype(dtype).str, "fortran_order": fortran and len(shape) > 1, "shape": shape}
    )
    head = buf.getvalue()
    fp = io.BytesIO(head)
    version = np.lib.format.read_magic(fp)
    ref = np.lib.format.read_array_header_1_0(fp)
    got = readers._plain_npy_header(memoryview(head), version)
    if got is None:  # strings and other dtypes go to numpy's own parser
        assert np.dtype(dtype).kind in "US"
    else:
        assert got[:3] == ref and got[3] == fp.tell() == len(head)


def test_dask_batches_are_runs_of_consecutive_files_covering_each_once():
    from assetkit.poses.ingest import BATCH_FILES, _batches

    sizes = [5, 1, 0, 90, 3, 3, 3, 40, 2, 1] * 60
    todo = [i for i in range(len(sizes)) if i % 7 != 3]  # some files skipped by their stat
    for slots in (1, 2, 8):
        batches = _batches(todo, sizes, slots)
        assert [i for b in batches for i in b] == todo
        assert len(batches) >= 2 * slots and all(len(b) <= BATCH_FILES for b in batches)
    assert _batches([], sizes, 2) == []


def test_a_file_reached_twice_is_ingested_once_whatever_the_path(tmp_path):
    """Folders resolved once per folder (not ``resolve`` per file) still find every repeat:
    the same file given twice, inside a folder given too, through a symlinked folder, and
    through a symlink to the file itself."""
    from assetkit.ingest import collect_sources

    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": smplh_npz(10), "DS/S1/b_poses.npz": smplh_npz(10, seed=2)})
    (tmp_path / "alias").symlink_to(src / "DS/S1")
    (tmp_path / "link_poses.npz").symlink_to(src / "DS/S1/b_poses.npz")
    given = [
        src,
        src / "DS/S1/a_poses.npz",
        tmp_path / "alias" / "a_poses.npz",
        tmp_path / "link_poses.npz",
        src / "DS" / ".." / "DS/S1/b_poses.npz",
    ]
    files, _, outcomes = collect_sources(given)
    (kept,) = files.values()
    assert sorted(sf.rel for sf in kept) == ["DS/S1/a_poses.npz", "DS/S1/b_poses.npz"]
    repeats = [o for o in outcomes if o.message.startswith("already ingested in this run as")]
    assert sorted(Path(o.path).name for o in repeats) == ["a_poses.npz", "a_poses.npz", "b_poses.npz", "link_poses.npz"]
