"""Pose contact sheets and sequence clips: what is drawn where, the CLI and its errors."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest
from PIL import Image, ImageSequence
from typer.testing import CliRunner

from assetkit.cli import app
from assetkit.errors import BadArgument, MissingKey, SchemaVersionError, UnreadableFile
from assetkit.interchange.read_row import read_pose_rows
from assetkit.poses.mirror import mirror_pose
from assetkit.poses.sample import pose_table_schema
from assetkit.preview import draw as D
from assetkit.preview.clip import sequence_clip
from assetkit.preview.sheet import HEADER_PX, cell_size, parse_rows, pose_sheet
from assetkit.tables import table_metadata, write_table

J_LEFT_SHOULDER = 16


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def _fixed(a: np.ndarray) -> pa.Array:
    return pa.FixedSizeListArray.from_arrays(pa.array(np.ascontiguousarray(a, np.float32).reshape(-1)), a.shape[1])


def sheet_table(tmp_path, fmt: str = "parquet", n: int = 6, root=None):
    """A pose table in sample-poses' schema: even rows raise the left arm, odd rows are their mirror;
    ``root`` (3,) axis-angle replaces every row's root orientation."""
    rng = np.random.default_rng(0)
    pose = rng.normal(0, 0.05, (n, 162))  # real poses are never exact zeros
    pose[:, 3 * J_LEFT_SHOULDER + 2] = 1.2  # left arm up from the T-pose (about +z)
    mirrored = np.arange(n) % 2 == 1
    pose[mirrored] = mirror_pose(pose[mirrored])
    if root is not None:
        pose[:, 0:3] = root
    values = {
        "sample_id": pa.array(np.arange(100, 100 + n)),
        "dataset": pa.array(["CMU", "BMLrub"] * (n // 2)),
        "pose_class": pa.array(np.arange(n) % 3, pa.int32()),
        "is_tpose": pa.array([i == 2 for i in range(n)]),
        "mirrored": pa.array(mirrored),
        "gender": pa.array(["female"] * n),
        "root_orient": _fixed(pose[:, 0:3]),
        "body_pose": _fixed(pose[:, 3:66]),
        "left_hand_pose": _fixed(pose[:, 66:111]),
        "right_hand_pose": _fixed(pose[:, 111:156]),
        "eye_pose": _fixed(pose[:, 156:162]),
        "jaw_pose": _fixed(np.zeros((n, 3))),
        "trans": _fixed(rng.normal(0, 1, (n, 3))),
    }
    schema = pose_table_schema(0)
    cols = {}
    for field in schema:
        if field.name in values:
            cols[field.name] = values[field.name]
        elif field.name == "expression":
            cols[field.name] = pa.array([[]] * n, field.type)
        elif pa.types.is_string(field.type):
            cols[field.name] = pa.array(["x"] * n)
        else:
            cols[field.name] = pa.array(np.zeros(n)).cast(field.type)
    meta = table_metadata(table="poses", schema_version=1, parameters={}, seed=0, library_content_hash="sha256:0")
    return write_table(tmp_path / f"poses.{fmt}", pa.Table.from_pydict(cols, schema=schema), meta, fmt)


def _highest(cell: np.ndarray, colour) -> int:
    """Topmost row of pixels close to ``colour`` in an RGB cell, or a large number if none."""
    close = (np.abs(cell.astype(int) - np.array(colour)).sum(axis=2) < 60).any(axis=1)
    return int(np.flatnonzero(close)[0]) if close.any() else 10**6


@pytest.mark.parametrize("fmt", ["parquet", "csv", "jsonl"])
def test_sheet_draws_each_row_with_its_side_colours(tmp_path, fmt):
    table = sheet_table(tmp_path, fmt)
    out = tmp_path / "sheet.png"
    result = pose_sheet(table, out, (0, 6), columns=3)
    cw, ch = cell_size()
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape == (2 * ch + HEADER_PX, 3 * cw, 3)
    assert result.rows == list(range(6)) and result.mirrored_rows == 3 and result.tpose_rows == 1
    assert [lab["sample_id"] for lab in result.labels] == [100, 101, 102, 103, 104, 105]
    for i in range(6):
        r, c = divmod(i, 3)
        cell = img[HEADER_PX + r * ch : HEADER_PX + (r + 1) * ch, c * cw : (c + 1) * cw]
        # The raised arm is the highest limb: the body's left (blue), or the right (red) once mirrored.
        blue, red = _highest(cell, D.LEFT), _highest(cell, D.RIGHT)
        assert (red < blue) if i % 2 else (blue < red), (i, blue, red)
        tinted = np.abs(cell[2, 2].astype(int) - D.TPOSE_BACKGROUND).sum() < 10
        assert tinted == (i == 2)


def test_sheet_is_byte_stable_and_clips_the_range(tmp_path):
    table = sheet_table(tmp_path)
    a = pose_sheet(table, tmp_path / "a.png", (4, 64))
    pose_sheet(table, tmp_path / "b.png", (4, 64))
    assert a.rows == [4, 5]
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


def test_read_pose_rows_errors(tmp_path):
    table = sheet_table(tmp_path)
    with pytest.raises(BadArgument, match="out of range"):
        read_pose_rows(table, 6, 10)
    with pytest.raises(BadArgument, match="not a range"):
        read_pose_rows(table, 3, 3)
    with pytest.raises(UnreadableFile, match="does not exist"):
        read_pose_rows(tmp_path / "nope.parquet", 0, 1)
    (tmp_path / "bare.csv").write_text("a,b\n1,2\n")
    with pytest.raises(SchemaVersionError, match="no assetkit metadata"):
        read_pose_rows(tmp_path / "bare.csv", 0, 1)
    meta = table_metadata(table="poses", schema_version=2, parameters={}, seed=0, library_content_hash="sha256:0")
    bad = write_table(tmp_path / "bad.csv", pa.table({"a": [1], "b": [2]}), meta)
    with pytest.raises(MissingKey, match="not a pose or recipe table"):
        read_pose_rows(bad, 0, 1)


@pytest.mark.parametrize("text, expected", [("0:64", (0, 64)), (":8", (0, 8)), ("12", (12, 13)), ("3:5", (3, 5))])
def test_parse_rows(text, expected):
    assert parse_rows(text) == expected


@pytest.mark.parametrize("text", ["5:5", "8:2", "-1:3", "a:b", "0:5000"])
def test_parse_rows_refuses(text):
    with pytest.raises(BadArgument, match="--rows"):
        parse_rows(text)


def test_cli_preview_poses(tmp_path):
    table = sheet_table(tmp_path)
    out = tmp_path / "sheet.png"
    r = run("preview", "poses", table, "--rows", "0:4", "--out", out)
    assert r.exit_code == 0, r.output
    assert "4 rows, 2 mirrored, 1 T-pose" in r.stdout and out.is_file()
    r = run("preview", "poses", table, "--rows", "9:4", "--out", out)
    assert r.exit_code == 2 and "--rows" in r.stderr
    r = run("preview", "poses", tmp_path / "missing.parquet", "--out", out)
    assert r.exit_code == 2 and "missing.parquet" in r.stderr and "does not exist" in r.stderr


def test_sequence_clip_of_the_default_library(default_lib, tmp_path):
    from assetkit.poses.catalog import read_catalog

    seq = read_catalog(default_lib).sorted_sequences()[0]
    out = tmp_path / "clip.gif"
    result = sequence_clip(default_lib, seq.sequence_id, out, fps=10.0, max_frames=40)
    frames = [f.convert("RGB") for f in ImageSequence.Iterator(Image.open(out))]
    assert len(frames) == result.frames <= 40
    assert result.stored_frames == seq.frame_count
    assert frames[0].size == result.size
    # Frames differ: the figure moves.
    first, later = np.asarray(frames[0]), np.asarray(frames[len(frames) // 2])
    assert (first != later).any()
    again = tmp_path / "again.gif"
    sequence_clip(default_lib, seq.sequence_id, again, fps=10.0, max_frames=40)
    assert again.read_bytes() == out.read_bytes()


def test_cli_preview_sequence_errors(default_lib, tmp_path):
    r = run("preview", "sequence", "NoSuch/seq", "-L", default_lib.root, "--out", tmp_path / "c.gif")
    assert r.exit_code == 2 and "no sequence 'NoSuch/seq'" in r.stderr
    seq = sorted(__import__("assetkit.poses.catalog", fromlist=["x"]).read_catalog(default_lib).sequences)[0]
    r = run("preview", "sequence", seq[:-3], "-L", default_lib.root, "--out", tmp_path / "c.gif")
    assert r.exit_code == 2 and "did you mean" in r.stderr and seq in r.stderr
    r = run("preview", "sequence", seq, "-L", default_lib.root, "--fps", "0", "--out", tmp_path / "c.gif")
    assert r.exit_code == 2 and "--fps" in r.stderr
    r = run("preview", "sequence", seq, "-L", default_lib.root, "--max-frames", "5", "--out", tmp_path / "c.gif")
    assert r.exit_code == 0 and "5 frames" in r.stdout


def test_sheet_of_a_recipe_folder_spans_shards(tmp_path):
    from tests.test_export_pose import pose_values, write_recipe_folder

    values = pose_values(10)
    genders = ["female", "male"] * 5
    folder = write_recipe_folder(tmp_path / "recipes", values, genders, np.zeros((10, 16), np.float32))
    got = read_pose_rows(folder, 2, 9)  # rows 2..8 cross the shards [0,4) [4,7) [7,10)
    assert [r.row for r, _ in got] == list(range(2, 9))
    for r, _ in got:
        np.testing.assert_array_equal(r.body_pose.reshape(-1), values["body_pose"][r.row])
    result = pose_sheet(folder / "manifest.json", tmp_path / "s.png", (8, 30))
    assert result.rows == [8, 9]


def _ink_box(path, cell_w: int, cell_h: int) -> tuple[int, int]:
    """(width, height) of the figure strokes in the first cell's front view."""
    from assetkit.preview.sheet import SCALE, VIEW_WIDTH

    img = np.asarray(Image.open(path).convert("RGB")).astype(int)
    front = img[HEADER_PX + 14 : HEADER_PX + cell_h - 34, 6 : 6 + int(VIEW_WIDTH["front"] * SCALE)]
    ink = np.abs(front - np.array(D.LEFT)).sum(axis=2) < 60
    ink |= np.abs(front - np.array(D.RIGHT)).sum(axis=2) < 60
    rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    return int(cols[-1] - cols[0]), int(rows[-1] - rows[0])


def test_world_keeps_the_root_orientation(tmp_path):
    # Root 90 deg about +z (forward): the body lies on its side. Facing the viewer (default) it
    # stands, taller than wide; with --world it lies, wider than tall.
    table = sheet_table(tmp_path, n=2, root=[0.0, 0.0, np.pi / 2])
    cw, ch = cell_size()
    pose_sheet(table, tmp_path / "a.png", (0, 1))
    pose_sheet(table, tmp_path / "b.png", (0, 1), world=True)
    w, h = _ink_box(tmp_path / "a.png", cw, ch)
    assert h > w
    w, h = _ink_box(tmp_path / "b.png", cw, ch)
    assert w > h
