"""Ingest into a library: re-ingest no-ops, replacement, keeping the old entry when a changed
file is bad, hand-capture detection, gender from subject shape files, the frame store round
trip (npz -> store -> values) with memory-mapped reads, and the write lock."""

from __future__ import annotations

import json
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from assetkit.cli import app
from assetkit.errors import LibraryError, LibraryLocked, SchemaVersionError
from assetkit.ingest import IngestOptions, ingest
from assetkit.library import Library
from assetkit.poses import layout as L
from assetkit.poses.catalog import read_catalog
from assetkit.poses.ingest import source_key
from assetkit.poses.paths import store_dir
from assetkit.poses.resample import resample_indices
from assetkit.poses.store import FrameStore, Segment
from tests.conftest import make_tree, smplh_npz, smplx_npz
from tests.pose_fixtures import npy_bytes, npz_bytes


def _lib(tmp_path: Path) -> Library:
    return Library(tmp_path / "lib")


def _values(lib: Library, entry, column: str) -> np.ndarray:
    return np.asarray(FrameStore(store_dir(lib)).read_range(entry.store, column))


def _segments(lib: Library) -> list[str]:
    return sorted(p.name for p in store_dir(lib).iterdir())


# --- re-ingest, replacement ------------------------------------------------------------------
def test_reingest_unchanged_is_a_noop(tmp_path):
    src = make_tree(
        tmp_path / "src",
        {
            "DS/S1/a_poses.npz": smplh_npz(seed=1),
            "DS/S1/b_poses.npz": smplh_npz(seed=2),
            "mano/h___L.npy": npy_bytes(np.zeros((3, 45))),
        },
    )
    lib = _lib(tmp_path)
    first = ingest(lib, [src])
    assert first.counts == {"ingested": 3}
    layer = lib.catalog("poses").read_bytes()
    mtime = lib.catalog("poses").stat().st_mtime_ns
    segs = _segments(lib)
    second = ingest(lib, [src])
    assert second.counts == {"unchanged": 3}
    assert all(o.message == "same content as catalogued" for o in second.outcomes)
    assert lib.catalog("poses").read_bytes() == layer
    assert lib.catalog("poses").stat().st_mtime_ns == mtime  # not even rewritten
    assert _segments(lib) == segs


def test_changed_file_replaces_its_entry(tmp_path):
    src = make_tree(
        tmp_path / "src",
        {"DS/S1/a_poses.npz": smplh_npz(frames=40, seed=1), "DS/S1/b_poses.npz": smplh_npz(frames=40, seed=2)},
    )
    lib = _lib(tmp_path)
    ingest(lib, [src])
    before = read_catalog(lib).sequences
    new = smplh_npz(frames=61, fps=60.0, seed=9)
    make_tree(src, {"DS/S1/a_poses.npz": new})
    report = ingest(lib, [src])
    assert report.counts == {"ingested": 1, "unchanged": 1}
    after = read_catalog(lib).sequences
    assert sorted(after) == ["DS/S1/a_poses", "DS/S1/b_poses"]
    a = after["DS/S1/a_poses"]
    assert a.source_sha256 != before["DS/S1/a_poses"].source_sha256
    assert (a.frame_count, a.source_frame_count) == (31, 61)
    assert a.store.segment == "seg-000002"
    np.testing.assert_array_equal(_values(lib, a, "pose")[:, :156], new["poses"][::2].astype(np.float32))
    assert after["DS/S1/b_poses"] == before["DS/S1/b_poses"]  # untouched, still in seg-000001
    assert _segments(lib) == ["seg-000001", "seg-000002"]


def test_segment_without_live_rows_is_removed(tmp_path):
    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": smplh_npz(seed=1)})
    lib = _lib(tmp_path)
    ingest(lib, [src])
    make_tree(src, {"DS/S1/a_poses.npz": smplh_npz(seed=5)})
    ingest(lib, [src])
    assert _segments(lib) == ["seg-000002"]


def test_changed_file_that_is_now_bad_keeps_the_old_entry(tmp_path):
    old = smplh_npz(frames=30, seed=1)
    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": old})
    lib = _lib(tmp_path)
    ingest(lib, [src])
    entry = read_catalog(lib).sequences["DS/S1/a_poses"]
    make_tree(src, {"DS/S1/a_poses.npz": smplh_npz(frames=30, seed=1, mocap_framerate=np.array(-1.0))})
    report = ingest(lib, [src])
    assert report.counts == {"rejected": 1} and report.rejected[0].error == "BadFrameRate"
    assert read_catalog(lib).sequences["DS/S1/a_poses"] == entry
    np.testing.assert_array_equal(_values(lib, entry, "pose")[:, :156], old["poses"][::2].astype(np.float32))


def test_changed_fps_option_restores_the_sequence(tmp_path):
    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": smplh_npz(frames=61, fps=60.0)})
    lib = _lib(tmp_path)
    ingest(lib, [src])
    report = ingest(lib, [src], IngestOptions(fps=60.0))
    assert report.counts == {"ingested": 1}
    e = read_catalog(lib).sequences["DS/S1/a_poses"]
    assert (e.stored_fps, e.frame_count) == (60.0, 61)


def test_dataset_flag_and_ids(tmp_path):
    src = make_tree(tmp_path / "src", {"S1/walk_poses.npz": smplh_npz()})
    lib = _lib(tmp_path)
    ingest(lib, [src], IngestOptions(dataset="MyData"))
    (e,) = read_catalog(lib).sequences.values()
    assert (e.sequence_id, e.dataset, e.subject, e.name, e.source_file) == (
        "MyData/S1/walk_poses",
        "MyData",
        "S1",
        "walk_poses",
        "S1/walk_poses.npz",
    )


def test_source_key_layouts(tmp_path):
    from assetkit.ingest_types import SourceFile

    root = tmp_path / "amass"
    sf = SourceFile(root / "CMU/01/01_01_poses.npz", root, "CMU/01/01_01_poses.npz")
    assert source_key(sf, None) == ("CMU/01/01_01_poses", "CMU", "01", "01_01_poses")
    one = SourceFile(root / "x.npz", root, "x.npz")
    assert source_key(one, None) == ("amass/x", "amass", "", "x")
    deep = SourceFile(root / "D/a/b/c.npz", root, "D/a/b/c.npz")
    assert source_key(deep, None) == ("D/a/b/c", "D", "b", "c")


# --- hands captured ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "hands, left, right",
    [
        ("varying", True, True),
        ("constant", False, False),
        ("zeros", False, False),
        ("mano-mean", False, False),
        ("left-only", True, False),
        ("noise-1e-8", False, False),
        ("one-frame", False, False),
    ],
)
def test_hand_captured_detection(tmp_path, hands, left, right):
    kind = hands if hands in ("varying", "constant", "zeros") else "varying"
    frames = 1 if hands == "one-frame" else 20
    src_d = smplh_npz(frames=frames, hands=kind, seed=3)
    p = src_d["poses"]
    if hands == "mano-mean":
        from assetkit.default_library.poses import _mano_mean

        p[:, L.LEFT_HAND] = _mano_mean("L")
        p[:, L.RIGHT_HAND] = _mano_mean("R")
    elif hands == "left-only":
        p[:, L.RIGHT_HAND] = 0.3
    elif hands == "noise-1e-8":
        p[:, 66:156] = 0.2 + np.random.default_rng(0).normal(0, 1e-8, (frames, 90))
    src = make_tree(tmp_path / "src", {"DS/S1/h_poses.npz": src_d})
    lib = _lib(tmp_path)
    (o,) = ingest(lib, [src]).outcomes
    assert o.status == "ingested"
    e = read_catalog(lib).sequences["DS/S1/h_poses"]
    assert (e.left_hand_captured, e.right_hand_captured, e.hands_captured) == (left, right, left and right)
    assert ("hands captured" if left and right else "hands constant") in o.message


# --- gender and betas from subject shape files ------------------------------------------------
def test_gender_and_betas_from_shape_npz(tmp_path):
    src = make_tree(
        tmp_path / "src",
        {
            "DS/S1/shape.npz": {"gender": np.array(b"female"), "betas": np.arange(16.0)},
            "DS/S1/a_poses.npz": smplh_npz(gender=None, betas=None),
            "DS/S1/b_poses.npz": smplh_npz(gender="male"),
            "DS/S2/c_poses.npz": smplh_npz(gender=None),
            "DS/S3/S3_stagei.npz": {"gender": np.array("male"), "betas": np.ones(10)},
            "DS/S3/d_stageii.npz": {k: v for k, v in smplx_npz().items() if k != "gender"},
        },
    )
    lib = _lib(tmp_path)
    report = ingest(lib, [src])
    assert report.counts == {"ingested": 4, "recognised": 2}
    shapes = [o for o in report.outcomes if o.status == "recognised"]
    assert {o.kind for o in shapes} == {"smplh-shape", "smplx-stagei"}
    seqs = read_catalog(lib).sequences
    a, b, c, d = (seqs[k] for k in ("DS/S1/a_poses", "DS/S1/b_poses", "DS/S2/c_poses", "DS/S3/d_stageii"))
    assert (a.gender, a.gender_origin, a.betas) == ("female", "subject-shape", list(map(float, range(16))))
    assert (b.gender, b.gender_origin) == ("male", "file")
    assert len(b.betas) == 16 and b.betas != a.betas
    assert (c.gender, c.gender_origin) == ("neutral", "default")
    assert (d.gender, d.gender_origin) == ("male", "subject-shape")


# --- frame store round trip ------------------------------------------------------------------
RATES = st.sampled_from([30.0, 50.0, 59.94, 60.0, 120.0, 24.0])


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    frames=st.integers(1, 150),
    fps=RATES,
    smplx=st.booleans(),
    target=st.sampled_from([30.0, 25.0]),
    seed=st.integers(0, 2**16),
)
def test_frame_store_round_trip(frames, fps, smplx, target, seed):
    src_d = (smplx_npz if smplx else smplh_npz)(frames=frames, fps=fps, seed=seed)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        src = make_tree(tmp / "src", {"DS/S1/a_poses.npz": src_d, "DS/S1/b_poses.npz": smplh_npz(frames=7, seed=1)})
        lib = Library(tmp / "lib")
        report = ingest(lib, [src], IngestOptions(fps=target, workers=2))
        assert report.counts == {"ingested": 2}
        e = read_catalog(lib).sequences["DS/S1/a_poses"]
        stored = min(fps, target)  # a slower source keeps its own rate: no frame stored twice
        idx, times = resample_indices(frames, fps, stored)
        assert (e.frame_count, e.source_frame_count, e.source_fps, e.stored_fps) == (idx.size, frames, fps, stored)
        assert e.target_fps == target and np.unique(idx).size == idx.size
        assert e.duration == pytest.approx((frames - 1) / fps)
        store = FrameStore(store_dir(lib))
        pose = store.read_range(e.store, "pose")
        assert pose.dtype == np.float32 and pose.shape == (idx.size, 162)
        p = src_d["poses"]
        if smplx:
            expect = np.zeros((frames, 162))
            expect[:, :66], expect[:, 66:156], expect[:, 156:162] = p[:, :66], p[:, 75:165], p[:, 69:75]
            jaw = p[:, 66:69]
        else:
            expect = np.zeros((frames, 162))
            expect[:, :156] = p
            jaw = np.zeros((frames, 3))
        np.testing.assert_array_equal(pose, expect[idx].astype(np.float32))
        np.testing.assert_array_equal(store.read_range(e.store, "jaw"), jaw[idx].astype(np.float32))
        np.testing.assert_array_equal(store.read_range(e.store, "trans"), src_d["trans"][idx].astype(np.float32))
        np.testing.assert_array_equal(store.read_range(e.store, "source_frame"), idx)
        np.testing.assert_array_equal(store.read_range(e.store, "frame"), np.arange(idx.size))
        np.testing.assert_array_equal(store.read_range(e.store, "time"), times)
        seg = store.segment(e.store.segment)
        (k,) = [i for i, s in enumerate(seg.meta["sequences"]) if s["id"] == e.sequence_id]
        assert (store.read_range(e.store, "sequence") == k).all()
        assert seg.meta["sequences"][k] == {"id": e.sequence_id, "start": e.store.start, "count": e.store.count}


def test_store_columns_are_memory_mapped(tmp_path):
    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": smplh_npz(frames=90, fps=30.0)})
    lib = _lib(tmp_path)
    ingest(lib, [src])
    (e,) = read_catalog(lib).sequences.values()
    store = FrameStore(store_dir(lib))
    col = store.segment(e.store.segment).column("pose")
    assert isinstance(col, np.memmap) and col.mode == "r" and col.offset == 128
    view = store.read_range(e.store, "pose")
    assert isinstance(view, np.memmap) and not view.flags.writeable
    assert np.shares_memory(view, col)
    seg_dir = store_dir(lib) / e.store.segment
    meta = json.loads((seg_dir / "segment.json").read_text())
    assert meta["schema_version"] == 1 and meta["rows"] == 90
    for name, (dtype, shape) in meta["columns"].items():
        arr = np.load(seg_dir / f"{name}.npy", mmap_mode="r", allow_pickle=False)
        assert arr.dtype.str == dtype and arr.shape == (90, *shape)


def test_store_errors_are_library_errors(tmp_path):
    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": smplh_npz(frames=10, fps=30.0)})
    lib = _lib(tmp_path)
    ingest(lib, [src])
    (e,) = read_catalog(lib).sequences.values()
    seg_dir = store_dir(lib) / e.store.segment
    with pytest.raises(LibraryError, match="seg-000099 referenced by the catalog is missing"):
        FrameStore(store_dir(lib)).segment("seg-000099")
    (seg_dir / "trans.npy").write_bytes((seg_dir / "trans.npy").read_bytes()[:140])
    with pytest.raises(LibraryError, match="frame-store column is unreadable"):
        Segment(seg_dir).column("trans")
    meta = json.loads((seg_dir / "segment.json").read_text())
    (seg_dir / "segment.json").write_text(json.dumps({**meta, "schema_version": 99}))
    with pytest.raises(SchemaVersionError, match="schema version 99"):
        Segment(seg_dir)
    (seg_dir / "segment.json").write_text("{not json")
    with pytest.raises(LibraryError, match="segment is unreadable"):
        Segment(seg_dir)


def test_libraries_are_stored(tmp_path):
    from tests.pose_fixtures import livelink_csv

    hands = np.random.default_rng(0).normal(0, 0.3, (5, 45))
    src = make_tree(
        tmp_path / "src",
        {
            "mano/handsOnly_REGISTRATIONS_r_lm___POSES___L.npy": npy_bytes(hands),
            "expr/e.npz": npz_bytes(
                {"weights": np.ones((4, 2)), "names": np.array(["JawOpen", "CheekPuff"]), "jaw": np.zeros((4, 3))}
            ),
            "expr/take.csv": livelink_csv(frames=3),
        },
    )
    lib = _lib(tmp_path)
    assert ingest(lib, [src]).counts == {"ingested": 3}
    libs = read_catalog(lib).libraries
    h = libs["mano/handsOnly_REGISTRATIONS_r_lm___POSES___L"]
    assert (h.kind, h.side, h.count) == ("hands", "L", 5)
    stored = np.load(lib.root / h.data_path, allow_pickle=False)
    np.testing.assert_array_equal(stored, hands.astype(np.float32))
    e = libs["expr/e"]
    assert (e.kind, e.names, e.has_jaw, e.has_eye_pose) == ("expressions", ["JawOpen", "CheekPuff"], True, False)
    c = libs["expr/take"]
    assert (c.source_kind, c.count, c.has_eye_pose, len(c.names)) == ("arkit-csv", 3, True, 52)
    # a changed library replaces its data file; the old one is removed
    make_tree(src, {"mano/handsOnly_REGISTRATIONS_r_lm___POSES___L.npy": npy_bytes(hands[:2])})
    ingest(lib, [src])
    h2 = read_catalog(lib).libraries[h.library_id]
    assert h2.count == 2 and h2.data_path != h.data_path
    assert not (lib.root / h.data_path).exists() and (lib.root / h2.data_path).exists()


# --- the lock --------------------------------------------------------------------------------
def test_second_writer_fails_clearly_with_library_locked(tmp_path):
    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": smplh_npz()})
    lib = _lib(tmp_path)
    ingest(lib, [src])
    before = lib.catalog("poses").read_bytes()
    make_tree(src, {"DS/S1/b_poses.npz": smplh_npz(seed=4)})
    with lib.lock():
        t0 = time.monotonic()
        with pytest.raises(LibraryLocked) as exc:
            ingest(lib, [src], IngestOptions(lock_timeout=0.3))
        assert time.monotonic() - t0 >= 0.3
    msg = str(exc.value)
    assert str(lib.root) in msg and "pid" in msg and "waited 0.3 s" in msg
    assert lib.catalog("poses").read_bytes() == before  # nothing written, nothing lost
    assert ingest(lib, [src]).counts == {"ingested": 1, "unchanged": 1}


def test_second_writer_waits_for_the_first(tmp_path, monkeypatch):
    import types

    from assetkit import lock as lock_module

    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": smplh_npz()})
    lib = _lib(tmp_path)
    held, polled = threading.Event(), threading.Event()

    def poll_sleep(seconds):  # the waiting writer's poll: proof that it found the lock taken
        polled.set()
        time.sleep(seconds)

    monkeypatch.setattr(lock_module, "time", types.SimpleNamespace(sleep=poll_sleep, monotonic=time.monotonic))

    def holder():
        with lib.lock():
            held.set()
            polled.wait(10)  # release only once the second writer is waiting

    t = threading.Thread(target=holder)
    t.start()
    assert held.wait(10)
    report = ingest(lib, [src], IngestOptions(lock_timeout=10))
    t.join()
    assert polled.is_set() and report.counts == {"ingested": 1}


def test_cli_locked_library_exits_2(tmp_path):
    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": smplh_npz()})
    lib = _lib(tmp_path)
    with lib.lock():
        result = CliRunner().invoke(app, ["ingest", str(src), "-L", str(lib.root), "--lock-timeout", "0"])
    assert result.exit_code == 2
    assert result.stderr.startswith(f"error: {lib.root}: another assetkit process (pid ")
    assert "Traceback" not in result.stderr


def test_written_files_are_readable_by_others(tmp_path):
    # atomic writes go through mkstemp (0600); the library must not end up private to its writer
    import os
    import stat

    src = make_tree(
        tmp_path / "src", {"DS/S1/a_poses.npz": smplh_npz(), "mano/h___L.npy": npy_bytes(np.zeros((2, 45)))}
    )
    lib = _lib(tmp_path)
    ingest(lib, [src])
    umask = os.umask(0)
    os.umask(umask)
    expected = 0o666 & ~umask
    files = [p for p in lib.root.rglob("*") if p.is_file() and p.name != ".assetkit.lock"]
    assert len(files) >= 4 + 8 + 1  # layers, one segment's columns + json, the hand library
    for p in files:
        assert stat.S_IMODE(p.stat().st_mode) == expected, p


def test_library_accepts_a_string_path(tmp_path):
    assert Library(str(tmp_path)).root == tmp_path and Library(str(tmp_path)) == Library(tmp_path)


def test_new_source_fps_flag_reingests_a_flag_rate_sequence(tmp_path):
    rng = np.random.default_rng(0)
    partial = {
        "root_orient": rng.normal(size=(61, 3)),
        "pose_body": rng.normal(size=(61, 63)),
        "trans": rng.normal(size=(61, 3)),
    }
    src = make_tree(tmp_path / "src", {"Tool/S1/take.npz": partial, "DS/S1/a_poses.npz": smplh_npz()})
    lib = _lib(tmp_path)
    assert ingest(lib, [src], IngestOptions(source_fps=60.0)).counts == {"ingested": 2}
    assert read_catalog(lib).sequences["Tool/S1/take"].frame_count == 31
    # same bytes but a corrected --source-fps: the rate came from the flag, so it is re-read;
    # the file with its own rate is unchanged, and so is the flag file when no flag is given
    report = ingest(lib, [src], IngestOptions(source_fps=120.0))
    assert report.counts == {"ingested": 1, "unchanged": 1}
    e = read_catalog(lib).sequences["Tool/S1/take"]
    assert (e.source_fps, e.fps_origin, e.frame_count) == (120.0, "flag", 16)
    assert ingest(lib, [src]).counts == {"unchanged": 2}
    assert ingest(lib, [src], IngestOptions(source_fps=120.0)).counts == {"unchanged": 2}


def test_ingest_is_reproducible_whatever_the_worker_count(tmp_path):
    spec = {
        f"DS/S{i % 3}/t{i}_poses.npz": smplh_npz(frames=20 + i, fps=(30.0, 60.0, 120.0)[i % 3], seed=i)
        for i in range(9)
    }
    spec["mano/h___R.npy"] = npy_bytes(np.ones((3, 45)))
    src = make_tree(tmp_path / "src", spec)
    libs = [Library(tmp_path / f"lib{w}") for w in (1, 2, 4)]
    for w, lib in zip((1, 2, 4), libs, strict=True):
        assert ingest(lib, [src], IngestOptions(workers=w)).counts == {"ingested": 10}

    def files(lib):
        return {
            p.relative_to(lib.root).as_posix(): p.read_bytes()
            for p in sorted(lib.root.rglob("*"))
            if p.is_file() and p.name != ".assetkit.lock"
        }

    first = files(libs[0])
    assert "catalogs/poses.usda" in first and any(k.endswith("pose.npy") for k in first)
    for lib in libs[1:]:
        assert files(lib) == first  # byte for byte: catalogs, store columns, hand library


def test_file_given_twice_is_ingested_once(tmp_path):
    from assetkit.ingest import IngestOptions, ingest
    from assetkit.library import Library
    from assetkit.poses.catalog import read_catalog
    from tests.conftest import smplh_npz

    f = tmp_path / "src" / "DS" / "s1" / "a_poses.npz"
    f.parent.mkdir(parents=True)
    np.savez(f, **smplh_npz())
    lib = Library(tmp_path / "lib")
    report = ingest(lib, [tmp_path / "src", f, f], IngestOptions())
    assert report.counts == {"ingested": 1, "ignored": 2}
    assert list(read_catalog(lib).sequences) == ["DS/s1/a_poses"]


def _library_about_to_compact(tmp_path) -> tuple[Library, Path]:
    """A library of a (200 frames) and b (30) in one segment, and a's source shrunk to 40
    frames: its next ingest leaves segment 1 with b live (30 of 230 rows) and writes the new a
    to segment 2. Referenced rows 270, live 70: dead rows outnumber live ones, so that ingest
    compacts the store. Returns the library and the sources' root."""
    src = tmp_path / "src" / "DS" / "s1"
    src.mkdir(parents=True)
    np.savez(src / "a_poses.npz", **smplh_npz(frames=200, fps=30.0, seed=1))
    np.savez(src / "b_poses.npz", **smplh_npz(frames=30, fps=30.0, seed=2))
    lib = Library(tmp_path / "lib")
    assert ingest(lib, [tmp_path / "src"], IngestOptions()).ok
    np.savez(src / "a_poses.npz", **smplh_npz(frames=40, fps=30.0, seed=3))
    return lib, tmp_path / "src"


def test_store_is_compacted_when_dead_rows_outnumber_live(tmp_path):
    from assetkit.poses.frames import FrameIndex

    lib, src = _library_about_to_compact(tmp_path)
    assert ingest(lib, [src], IngestOptions()).ok
    segs = sorted((lib.domain_data("poses") / "store").glob("seg-*"))
    assert len(segs) == 1
    cat = read_catalog(lib)
    assert {e.store.segment for e in cat.sequences.values()} == {segs[0].name}
    idx = FrameIndex.open(lib)
    assert idx.n_frames == 70 == idx.store.segment(segs[0].name).rows
    for name, seed, frames in (("a", 3, 40), ("b", 2, 30)):
        e = cat.sequences[f"DS/s1/{name}_poses"]
        expected = smplh_npz(frames=frames, fps=30.0, seed=seed)["poses"].astype(np.float32)
        assert np.array_equal(idx.store.read_range(e.store, "pose")[:, :156], expected)
        assert np.array_equal(idx.store.read_range(e.store, "source_frame"), np.arange(frames))


def test_an_ingest_that_compacts_writes_the_catalog_index_once(tmp_path, monkeypatch):
    """Compaction exports the catalog layer a second time (its entries moved); the JSON index is
    written once, for the layer committed, and read back as the catalog."""
    import hashlib

    import assetkit.poses.catalog as pose_catalog

    lib, src = _library_about_to_compact(tmp_path)
    writes = []
    real = pose_catalog.atomic_write_text

    def counted(path, text):
        writes.append(Path(path).name)
        return real(path, text)

    monkeypatch.setattr(pose_catalog, "atomic_write_text", counted)
    assert ingest(lib, [src], IngestOptions()).ok
    assert len(list((lib.domain_data("poses") / "store").glob("seg-*"))) == 1
    assert writes == ["catalog-index.json"]
    index = json.loads((lib.domain_data("poses") / "catalog-index.json").read_text())
    assert index["catalog_sha256"] == hashlib.sha256(lib.catalog("poses").read_bytes()).hexdigest()
    assert pose_catalog._read_cache(lib, index["catalog_sha256"]) is not None


def test_store_not_compacted_while_dead_rows_are_few(tmp_path):
    from assetkit.ingest import IngestOptions, ingest
    from assetkit.library import Library
    from tests.conftest import smplh_npz

    src = tmp_path / "src" / "DS" / "s1"
    src.mkdir(parents=True)
    np.savez(src / "a_poses.npz", **smplh_npz(frames=30, fps=30.0, seed=1))
    np.savez(src / "b_poses.npz", **smplh_npz(frames=200, fps=30.0, seed=2))
    lib = Library(tmp_path / "lib")
    assert ingest(lib, [tmp_path / "src"], IngestOptions()).ok
    np.savez(src / "a_poses.npz", **smplh_npz(frames=30, fps=30.0, seed=3))
    assert ingest(lib, [tmp_path / "src"], IngestOptions()).ok
    assert len(list((lib.domain_data("poses") / "store").glob("seg-*"))) == 2  # 30 dead of 260: kept


def test_open_frame_index_survives_a_concurrent_replacement(tmp_path):
    """A reader that opened the library keeps reading after an ingest removed its segments."""
    from assetkit.ingest import IngestOptions, ingest
    from assetkit.library import Library
    from assetkit.poses.frames import FrameIndex
    from tests.conftest import smplh_npz

    src = tmp_path / "src" / "DS" / "s1"
    src.mkdir(parents=True)
    np.savez(src / "a_poses.npz", **smplh_npz(frames=60, fps=30.0, seed=1))
    lib = Library(tmp_path / "lib")
    assert ingest(lib, [tmp_path / "src"], IngestOptions()).ok
    reader = FrameIndex.open(lib)
    old_segment = reader.segments[0]
    np.savez(src / "a_poses.npz", **smplh_npz(frames=60, fps=30.0, seed=2))
    assert ingest(lib, [tmp_path / "src"], IngestOptions()).ok
    assert not (lib.domain_data("poses") / "store" / old_segment).exists()  # garbage-collected
    rows = reader.gather("pose", np.arange(60))
    expected = smplh_npz(frames=60, fps=30.0, seed=1)["poses"].astype(np.float32)
    assert np.array_equal(rows[:, :156], expected)  # the old state, still readable


def test_region_mask_without_texture_root_is_reported(tmp_path):
    from assetkit.ingest import IngestOptions, ingest
    from assetkit.library import Library
    from tests.conftest import smplh_npz

    f = tmp_path / "src" / "DS" / "s1" / "a_poses.npz"
    f.parent.mkdir(parents=True)
    np.savez(f, **smplh_npz())
    report = ingest(Library(tmp_path / "lib"), [tmp_path / "src"], IngestOptions(face_mask=tmp_path / "m.png"))
    ignored = [o for o in report.outcomes if o.status == "ignored"]
    assert len(ignored) == 1 and "--face-mask applies to texture roots" in ignored[0].message
