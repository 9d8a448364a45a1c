"""Special files and odd inputs in every domain: no hang, no traceback, the bad input is
rejected with its class and reason, the good ones of the same run are ingested.

FIFOs are made with ``os.mkfifo``; ``/dev/zero`` is reached through a symlink named like an
asset file. Each ingest runs under a SIGALRM watchdog, so a regression fails the test instead of
hanging the suite."""

from __future__ import annotations

import json
import os
import shutil
import signal
import stat
from pathlib import Path

import pytest

from assetkit.errors import BadOutput, NotAFile, UnreadableFile
from assetkit.ingest import IngestOptions, ingest
from assetkit.library import Library
from assetkit.safe_io import load_json_file, read_regular_bytes, rejection, require_regular
from tests.clothing_fixtures import accessory_sidecar, box, make_accessory, make_garment, write_usd_mesh
from tests.conftest import make_tree, smplh_npz
from tests.image_fixtures import write_image
from tests.texture_fixtures import make_root, skin8

WATCHDOG_S = 60


class Hung(Exception):
    pass


def _unblock_fifos(folder: Path) -> None:
    # A reader blocked opening a FIFO (in any thread) returns once a writer opens and closes it.
    for dirpath, _, files in os.walk(folder):
        for f in files:
            p = os.path.join(dirpath, f)
            if os.path.exists(p) and stat.S_ISFIFO(os.stat(p).st_mode):
                try:
                    os.close(os.open(p, os.O_WRONLY | os.O_NONBLOCK))
                except OSError:
                    pass


def within(fn, seconds: int = WATCHDOG_S, fifos_under: Path | None = None):
    """``fn()`` under a SIGALRM watchdog: the test fails instead of hanging. On timeout the
    FIFOs under ``fifos_under`` are opened for writing, which releases readers blocked in
    worker threads. (The main thread, not a helper thread: pymeshlab used off the main
    thread corrupts the heap at interpreter exit.)"""

    def alarm(signum, frame):
        if fifos_under is not None:
            _unblock_fifos(fifos_under)
        raise Hung(f"did not return within {seconds} s (blocked on a special file?)")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        return fn()
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def by_name(report) -> dict:
    return {Path(o.path).name: o for o in report.outcomes}


@pytest.fixture
def lib(tmp_path) -> Library:
    return Library(tmp_path / "lib")


# --- the guard itself --------------------------------------------------------------------
def test_read_guard_refuses_fifo_devices_and_directories(tmp_path):
    fifo = tmp_path / "f.npz"
    os.mkfifo(fifo)
    zero = tmp_path / "z.npz"
    zero.symlink_to("/dev/zero")
    for path, kind in ((fifo, "FIFO"), (zero, "character device"), (tmp_path, "directory")):
        with pytest.raises(NotAFile, match=kind):
            within(lambda p=path: read_regular_bytes(p, 1 << 20))
        with pytest.raises(NotAFile, match=kind):
            require_regular(path)
    big = tmp_path / "big.bin"
    big.write_bytes(b"x" * 2048)
    with pytest.raises(UnreadableFile, match="more than the 1,024 bytes"):
        read_regular_bytes(big, 1024)
    assert read_regular_bytes(big, 4096) == b"x" * 2048
    with pytest.raises(UnreadableFile, match="does not exist"):
        read_regular_bytes(tmp_path / "nope", 10)


def test_deep_json_is_refused_without_recursion(tmp_path):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(UnreadableFile, match="nests deeper than 64"):
        load_json_file(deep)
    ok = tmp_path / "ok.json"
    ok.write_text(json.dumps({"a": [[["x", "]]]]"]]], "b": "{{{{"}))
    assert load_json_file(ok)["b"] == "{{{{"  # brackets inside strings do not count
    nan = tmp_path / "nan.json"
    nan.write_text('{"a": NaN}')
    with pytest.raises(UnreadableFile, match="not valid JSON"):
        load_json_file(nan)


def test_rejection_keeps_the_class_of_any_exception():
    assert rejection(RecursionError("maximum recursion depth exceeded")) == (
        "RecursionError",
        "nested too deeply to read",
    )
    assert rejection(ValueError("x\ncannot reshape array of size 7 into shape (3)")) == (
        "ValueError",
        "could not be read (ValueError: cannot reshape array of size 7 into shape (3))",
    )
    assert rejection(BadOutput("no", path="/x"))[0] == "BadOutput"


# --- poses -------------------------------------------------------------------------------
def test_pose_fifo_and_dev_zero_are_rejected(tmp_path, lib):
    src = make_tree(tmp_path / "src", {"DS/S1/good_poses.npz": smplh_npz(30)})
    os.mkfifo(src / "DS/S1/fifo_poses.npz")
    (src / "DS/S1/zero_poses.npz").symlink_to("/dev/zero")
    report = within(lambda: ingest(lib, [src]), fifos_under=tmp_path)
    o = by_name(report)
    assert o["good_poses.npz"].status == "ingested"
    for name in ("fifo_poses.npz", "zero_poses.npz"):
        assert (o[name].status, o[name].error) == ("rejected", "NotAFile"), o[name]


# --- textures ----------------------------------------------------------------------------
def test_texture_special_files_are_rejected_and_good_sets_ingested(tmp_path, lib):
    root = make_root(tmp_path / "tex", {"good": ((200, 150, 120), "female")}, {"body1": ((190, 140, 110), "male")})
    os.mkfifo(root / "face" / "fifo_albedo.png")
    (root / "face" / "zero_albedo.png").symlink_to("/dev/zero")
    write_image(root / "face" / "side_albedo.png", skin8((180, 130, 100)))
    os.mkfifo(root / "face" / "side.json")  # a FIFO sidecar
    write_image(root / "face" / "deep_albedo.png", skin8((170, 120, 90)))
    (root / "face" / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    report = within(lambda: ingest(lib, [root], IngestOptions(workers=2)), fifos_under=tmp_path)
    ids = {o.asset_id: o for o in report.outcomes}
    assert ids["face/good"].status == "ingested" and ids["body/body1"].status == "ingested"
    for tid in ("face/fifo", "face/zero", "face/side"):
        assert (ids[tid].status, ids[tid].error) == ("rejected", "NotAFile"), ids[tid]
        assert "not a regular file" in ids[tid].message
    assert (ids["face/deep"].status, ids["face/deep"].error) == ("rejected", "BadSidecar")
    assert "nests deeper" in ids["face/deep"].message


def test_fifo_region_mask_is_reported_as_not_a_regular_file(tmp_path, lib):
    root = make_root(tmp_path / "tex", {"good": ((200, 150, 120), "female")}, {})
    mask = tmp_path / "mask.png"
    os.mkfifo(mask)
    report = within(lambda: ingest(lib, [root], IngestOptions(face_mask=mask)), fifos_under=tmp_path)
    o = by_name(report)["mask.png"]
    assert (o.status, o.error) == ("rejected", "NotAFile")
    assert "FIFO" in o.message and "0 bytes" not in o.message


# --- clothing ----------------------------------------------------------------------------
def test_clothing_special_files_are_rejected_and_good_assets_ingested(tmp_path, lib):
    root = tmp_path / "clothing"
    make_garment(root, "top", "shirt")
    fifo_side = make_garment(root, "top", "fifojson")
    (fifo_side / "asset.json").unlink()
    os.mkfifo(fifo_side / "asset.json")
    fifo_map = make_garment(root, "top", "fifomap", drop=("normal",))
    os.mkfifo(fifo_map / "normal.png")
    zero_map = make_garment(root, "top", "zeromap", drop=("normal",))
    (zero_map / "normal.png").symlink_to("/dev/zero")
    deep = make_garment(root, "top", "deep")
    (deep / "asset.json").write_text("{" + '"a":{' * 50_000 + "}" * 50_001)
    report = within(lambda: ingest(lib, [root]), fifos_under=tmp_path)
    ids = {o.asset_id: o for o in report.outcomes}
    assert ids["top/shirt"].status == "ingested", ids["top/shirt"]
    for aid in ("top/fifojson", "top/fifomap", "top/zeromap"):
        assert (ids[aid].status, ids[aid].error) == ("rejected", "NotAFile"), ids[aid]
    assert (ids["top/deep"].status, ids["top/deep"].error) == ("rejected", "BadSidecar")


def test_usd_mesh_referencing_a_fifo_is_rejected(tmp_path, lib):
    root = tmp_path / "clothing"
    make_accessory(root, "headwear", "cap")
    folder = root / "headwear" / "ref"
    folder.mkdir(parents=True)
    os.mkfifo(folder / "part.usda")
    (folder / "mesh.usda").write_text('#usda 1.0\n\ndef Mesh "M" (\n    references = @./part.usda@\n)\n{\n}\n')
    (folder / "asset.json").write_text(json.dumps(accessory_sidecar("headwear", "ref")))
    report = within(lambda: ingest(lib, [root]), fifos_under=tmp_path)
    ids = {o.asset_id: o for o in report.outcomes}
    assert ids["headwear/cap"].status == "ingested"
    # the FIFO sits inside the asset folder, so hashing the folder already refuses it
    assert (ids["headwear/ref"].status, ids["headwear/ref"].error) == ("rejected", "NotAFile")


def test_usd_reference_to_a_fifo_outside_the_folder_is_refused(tmp_path):
    from assetkit.clothing.meshes import load_mesh

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    os.mkfifo(elsewhere / "part.usda")
    mesh = tmp_path / "mesh.usda"
    mesh.write_text(f'#usda 1.0\n\ndef Mesh "M" (\n    references = @{elsewhere / "part.usda"}@\n)\n{{\n}}\n')
    with pytest.raises(NotAFile, match="USD layer it references is a FIFO"):
        within(lambda: load_mesh(mesh), fifos_under=tmp_path)


def test_odd_usd_points_and_huge_ply_claims_are_rejections(tmp_path, lib):
    root = tmp_path / "clothing"
    make_accessory(root, "headwear", "cap")
    odd = root / "headwear" / "odd"
    odd.mkdir(parents=True)
    (odd / "mesh.usda").write_text(
        '#usda 1.0\n\ndef Mesh "M"\n{\n    float[] points = [0, 0, 0, 1, 0, 0, 0, 1]\n'
        "    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n}\n"
    )
    (odd / "asset.json").write_text(json.dumps(accessory_sidecar("headwear", "odd")))
    ply = make_accessory(
        root,
        "headwear",
        "bomb",
        mesh_name="mesh.ply",
        mesh=b"ply\nformat binary_little_endian 1.0\nelement vertex 200000000\nproperty float x\n"
        b"property float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\n"
        b"end_header\n" + b"\0" * 40,
    )
    assert (ply / "mesh.ply").stat().st_size < 300
    report = within(lambda: ingest(lib, [root]), fifos_under=tmp_path)
    ids = {o.asset_id: o for o in report.outcomes}
    assert ids["headwear/cap"].status == "ingested"
    assert (ids["headwear/odd"].status, ids["headwear/odd"].error) == ("rejected", "BadMesh"), ids["headwear/odd"]
    assert "points has shape" in ids["headwear/odd"].message
    assert ids["headwear/bomb"].status == "rejected" and "PLY header" in ids["headwear/bomb"].message


def test_any_exception_in_one_asset_is_its_rejection(tmp_path, lib, monkeypatch):
    """An exception assetkit does not anticipate (here: a pxr-like RuntimeError from the USD
    mesh reader) rejects that asset, keeps its class, and the run goes on."""
    import assetkit.clothing.meshes as meshes

    root = tmp_path / "clothing"
    make_accessory(root, "headwear", "cap")
    pts, faces = box()
    folder = root / "headwear" / "usdcap"
    folder.mkdir(parents=True)
    write_usd_mesh(folder / "mesh.usda", pts, [3] * len(faces), faces.reshape(-1).tolist())
    (folder / "asset.json").write_text(json.dumps(accessory_sidecar("headwear", "usdcap")))

    def boom(path):
        raise RuntimeError("Tf error: something inside pxr went wrong")

    monkeypatch.setattr(meshes, "_read_usd_mesh", boom)
    report = within(lambda: ingest(lib, [root]), fifos_under=tmp_path)
    ids = {o.asset_id: o for o in report.outcomes}
    assert ids["headwear/cap"].status == "ingested"
    assert (ids["headwear/usdcap"].status, ids["headwear/usdcap"].error) == ("rejected", "RuntimeError")
    assert "something inside pxr went wrong" in ids["headwear/usdcap"].message


def test_obj_face_past_the_vertex_list_never_reaches_pymeshlab(tmp_path, monkeypatch):
    """pymeshlab writes out of bounds for such a face (the fuzz test saw the heap corrupted
    and the process abort later), so the OBJ text check must run before it parses the file."""
    import pymeshlab

    from assetkit.clothing.meshes import load_mesh
    from assetkit.errors import BadMesh

    mesh = tmp_path / "mesh.obj"
    mesh.write_text("w 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nf 1 2 3\n")  # a mistyped 'v': 2 vertices, face wants 3

    def never(self, *args, **kwargs):
        raise AssertionError("pymeshlab was handed an OBJ whose faces point past its vertices")

    monkeypatch.setattr(pymeshlab.MeshSet, "load_new_mesh", never)
    with pytest.raises(BadMesh, match="face references vertex 3, but only 2 vertices"):
        load_mesh(mesh)


def test_truncated_normal_and_nan_displacement_maps_are_rejected(tmp_path, lib):
    """Headers alone say nothing about the pixels: data maps are decoded in full at ingest."""
    import numpy as np

    root = make_root(
        tmp_path / "tex",
        {"good": ((200, 150, 120), "female"), "trunc": ((190, 140, 110), None), "nan": ((180, 130, 100), None)},
        {},
    )
    normal = np.full((32, 32, 3), (128, 128, 255), np.uint8)
    normal[::3] = (120, 136, 250)  # some texture, so the PNG does not compress to nothing
    write_image(root / "face" / "good_normal.png", normal)
    full = write_image(root / "face" / "trunc_normal.png", normal).read_bytes()
    (root / "face" / "trunc_normal.png").write_bytes(full[: len(full) * 2 // 3])
    disp = np.full((32, 32, 1), 0.5, np.float32)
    disp[20, 7] = np.nan
    write_image(root / "face" / "nan_displacement.tif", disp)
    report = within(lambda: ingest(lib, [root]), fifos_under=tmp_path)
    ids = {o.asset_id: o for o in report.outcomes}
    assert ids["face/good"].status == "ingested", ids["face/good"]
    assert (ids["face/trunc"].status, ids["face/trunc"].error) == ("rejected", "UnreadableFile"), ids["face/trunc"]
    assert "normal" in ids["face/trunc"].message
    assert (ids["face/nan"].status, ids["face/nan"].error) == ("rejected", "BadImage"), ids["face/nan"]
    assert "displacement map holds 1 NaN or Inf values" in ids["face/nan"].message


def test_texture_id_from_another_root_says_it_replaces_the_entry(tmp_path, lib):
    a = make_root(tmp_path / "a", {"f1": ((200, 150, 120), "female")}, {})
    b = make_root(tmp_path / "b", {"f1": ((120, 80, 60), "female")}, {})
    assert ingest(lib, [a]).outcomes[0].status == "ingested"
    o = next(o for o in ingest(lib, [b]).outcomes if o.asset_id == "face/f1")
    assert o.status == "ingested" and "replaces the catalogued version (was face/f1_albedo.png, sha256 " in o.message


def _deep_tree(top: Path, name: str, levels: int, leaf: bytes) -> None:
    """``levels`` nested folders called ``name`` under ``top`` (built with dir fds: the full
    path may exceed PATH_MAX), holding ``deep_poses.npz`` at the bottom."""
    fd = os.open(top, os.O_RDONLY)
    try:
        for _ in range(levels):
            os.mkdir(name, dir_fd=fd)
            nfd = os.open(name, os.O_RDONLY, dir_fd=fd)
            os.close(fd)
            fd = nfd
        out = os.open("deep_poses.npz", os.O_WRONLY | os.O_CREAT, 0o644, dir_fd=fd)
        os.write(out, leaf)
        os.close(out)
    finally:
        os.close(fd)


@pytest.mark.parametrize("name, levels, error", [("d" * 200, 30, "UnreadableFile"), ("d", 700, "RecursionError")])
def test_folders_deeper_than_path_max_or_recursion_are_one_rejection(tmp_path, lib, name, levels, error):
    from tests.pose_fixtures import npz_bytes

    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": smplh_npz(20)})
    _deep_tree(src / "DS", name, levels, npz_bytes(smplh_npz(20, seed=4)))
    try:
        report = within(lambda: ingest(lib, [src]))
    finally:  # pytest's own clean-up of old temp folders recurses per level: leave no deep tree
        shutil.rmtree(src / "DS" / name)
    o = by_name(report)
    assert o["a_poses.npz"].status == "ingested"
    bad = [x for x in report.outcomes if x.status == "rejected"]
    assert len(bad) == 1 and bad[0].error == error, bad
