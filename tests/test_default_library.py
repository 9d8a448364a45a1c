"""The embedded default library: builds offline, validates, is deterministic, matches the
repository's ``catalogs/`` snapshot in structure, and runs the main job."""

from __future__ import annotations

from pathlib import Path

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from assetkit.cli import app
from assetkit.default_library import DEFAULT_SEED, build_library
from assetkit.usd import validate_usd

SNAPSHOT = Path(__file__).resolve().parent.parent / "catalogs"
LAYERS = ("library.usda", "poses.usda", "textures.usda", "clothing.usda", "environments.usda", "hair.usda")


def _structure(path: Path) -> list[tuple]:
    """Prim paths with type, kind and (name, type) of their attributes: the catalog's schema."""
    from pxr import Sdf

    layer = Sdf.Layer.FindOrOpen(str(path))
    out = []
    meta = dict(layer.customLayerData)["assetkit"]
    out.append(("layer", meta["schemaVersion"], meta["domain"], layer.defaultPrim, tuple(layer.subLayerPaths)))

    def visit(spec):
        attrs = tuple(sorted((a.name, str(a.typeName)) for a in spec.attributes))
        out.append((str(spec.path), spec.typeName, spec.GetInfo("kind") if spec.HasInfo("kind") else "", attrs))
        for child in spec.nameChildren:
            visit(child)

    for root in layer.rootPrims:
        visit(root)
    return out


def test_catalogs_validate(default_lib):
    for name in LAYERS:
        findings = validate_usd(default_lib.catalogs_dir / name)
        assert findings == [], name  # the root layer too: every domain composes under /Library


def test_matches_snapshot_structure(default_lib):
    for name in LAYERS:
        assert (SNAPSHOT / name).is_file(), (
            f"catalogs/{name} missing: run python -m assetkit.default_library --snapshot catalogs"
        )
        assert _structure(default_lib.catalogs_dir / name) == _structure(SNAPSHOT / name), (
            f"{name} differs from the snapshot in catalogs/; if the change is intended, refresh it with "
            "`python -m assetkit.default_library --snapshot catalogs`"
        )


def test_build_is_deterministic(default_lib, tmp_path):
    other = build_library(tmp_path / "again", DEFAULT_SEED)
    for name in LAYERS:
        assert (other.catalogs_dir / name).read_bytes() == (default_lib.catalogs_dir / name).read_bytes(), name


def test_main_job_on_default_library(default_lib, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(app, ["sample-poses", "--n", "2000"])
    assert r.exit_code == 0, r.output
    t = pq.read_table(tmp_path / "pose_samples.parquet")
    assert t.num_rows == 2000
    assert set(t.column("left_hand_source").to_pylist()) - {"captured"}  # MANO splicing happened
    assert any(t.column("mirrored").to_pylist())


@pytest.mark.parametrize("cmd", [["info"], ["classify-poses"], ["sample", "--n", "30", "--out", "rec"]])
def test_commands_run_on_default_library(default_lib, tmp_path, monkeypatch, cmd):
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(app, cmd)
    assert r.exit_code == 0, r.output


def test_cache_key_covers_every_module(tmp_path):
    """One changed byte in any module of the package (a reader, usd.py, a QA rule, ...) gives a
    new key, so a changed assetkit never serves a stale cached default library."""
    import random
    import shutil

    from assetkit.default_library import PACKAGE_ROOT, build_key

    copy = tmp_path / "assetkit"
    shutil.copytree(PACKAGE_ROOT, copy, ignore=shutil.ignore_patterns("__pycache__"))
    base = build_key(package_root=copy)
    assert base == build_key()  # the copy hashes like the package itself
    modules = sorted(copy.rglob("*.py"))
    for path in random.Random(0).sample(modules, 5) + [copy / "usd.py", copy / "poses" / "readers.py"]:
        original = path.read_bytes()
        path.write_bytes(original[:-1] + bytes([original[-1] ^ 1]) if original else b"#")
        assert build_key(package_root=copy) != base, path
        path.write_bytes(original)
    assert build_key(package_root=copy) == base
    (copy / "textures" / "new_module.py").write_text("")  # a new module counts too
    assert build_key(package_root=copy) != base
    assert build_key(seed=1, package_root=PACKAGE_ROOT) != build_key(package_root=PACKAGE_ROOT)
    assert build_key(version="0.0.0") != build_key()


def test_squats_hold_the_arms_down(tmp_path):
    # squat sequences leave the T-pose for arms at the sides: ~1.1 rad at each shoulder (each
    # sequence and side its own), the arm pointing down, not T-pose arms over bent knees
    import numpy as np
    from scipy.spatial.transform import Rotation

    from assetkit.default_library import poses
    from assetkit.poses.layout import BODY_JOINTS

    poses.make_sources(tmp_path, DEFAULT_SEED)
    files = sorted((tmp_path / "amass").rglob("*_squat*_poses.npz"))
    assert len(files) >= 4
    downs = []
    for f in files:
        with np.load(f) as z:
            p, fps = z["poses"], float(z["mocap_framerate"])
        mid = p[int(1.6 * fps) : len(p) - int(1.6 * fps)]  # past the T-pose holds and their blends
        assert len(mid) > fps / 2, f.name
        for joint, arm in (("left_shoulder", [1.0, 0, 0]), ("right_shoulder", [-1.0, 0, 0])):
            j = BODY_JOINTS.index(joint)
            rot = Rotation.from_rotvec(mid[:, 3 * j : 3 * j + 3])
            assert (rot.apply(arm)[:, 1] < -0.6).all(), (f.name, joint)  # the arm hangs down
            down = np.abs(mid[:, 3 * j + 2]).mean()
            assert 0.9 < down < 1.3, (f.name, joint, down)
            downs.append(down)
    assert np.ptp(downs) > 0.03  # not one constant
