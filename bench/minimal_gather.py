"""The baseline of ``bench_sample_poses.py``: the least a pose table of n rows costs.

::

    python bench/minimal_gather.py PLAN_DIR OUT.parquet

numpy + pyarrow only (no assetkit import): read the store rows ``PLAN_DIR/plan.npz`` names
(those an ``assetkit sample-poses`` run drew, in its order) from the frame-store segment's
``.npy`` columns and the pose classes with sorted, coalesced ``os.preadv`` reads, and write
the same Parquet columns (types, widths, writer options, row groups) as ``sample-poses``. No
weights, splicing, mirroring or expression draws: what is left is gathering and writing.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

CHUNK = 1 << 16
GAP = 4096  # bytes: rows closer than this are read in one span


def npy(path: Path) -> tuple[int, np.dtype, tuple[int, ...], int]:
    """(fd, dtype, row shape, data offset) of an .npy file."""
    with open(path, "rb") as fh:
        version = np.lib.format.read_magic(fh)
        read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape, _, dtype = read(fh)
        offset = fh.tell()
    return os.open(path, os.O_RDONLY), dtype, tuple(shape[1:]), offset


def gather(col, rows: np.ndarray) -> np.ndarray:
    """Rows ``rows`` (any order) of an opened column, by coalesced positioned reads."""
    fd, dtype, shape, offset = col
    rb = dtype.itemsize * int(np.prod(shape, dtype=np.int64))
    order = np.argsort(rows, kind="stable")
    srt = rows[order]
    brk = np.flatnonzero(np.diff(srt) > GAP // rb + 1) + 1
    starts, stops = np.r_[0, brk], np.r_[brk, srt.size]
    first, count = srt[starts], srt[stops - 1] - srt[starts] + 1
    base = np.r_[0, np.cumsum(count)[:-1]]
    buf = np.empty((int(count.sum()), *shape), dtype)
    mv = memoryview(buf).cast("B")
    for o, b, k in zip((offset + first * rb).tolist(), (base * rb).tolist(), (count * rb).tolist(), strict=True):
        os.preadv(fd, [mv[b : b + k]], o)
    run = np.repeat(np.arange(starts.size), stops - starts)
    out = np.empty((rows.size, *shape), dtype)
    out[order] = buf[base[run] + srt - first[run]]
    return out


def fixed(values: np.ndarray, width: int):
    return pa.FixedSizeListArray.from_arrays(pa.array(np.ascontiguousarray(values).reshape(-1)), width)


def main(plan_dir: Path, out: Path) -> None:
    plan = np.load(plan_dir / "plan.npz")
    info = json.loads((plan_dir / "plan.json").read_text())
    rows, frames, seq = plan["rows"], plan["frames"], plan["seq"]
    seg = Path(info["segment"])
    cols = {c: npy(seg / f"{c}.npy") for c in ("pose", "jaw", "trans", "source_frame", "time")}
    classes = {c: npy(Path(info["classes"]) / f"{c}.npy") for c in ("class", "tpose_prob")}
    strings = {k: pa.array(v) for k, v in info["strings"].items()}
    expr = plan["expression"]
    schema = pq.read_schema(info["schema_from"])
    names = [f.name for f in schema if pa.types.is_string(f.type)]
    scalars = [f.name for f in schema if not (pa.types.is_list(f.type) or pa.types.is_fixed_size_list(f.type))]
    writer = pq.ParquetWriter(
        str(out), schema, compression="zstd", compression_level=1, write_statistics=scalars, use_dictionary=names
    )
    offsets = plan["offsets"]
    captured = pa.array(["captured"])
    for a in range(0, rows.size, CHUNK):
        r, f, s = rows[a : a + CHUNK], frames[a : a + CHUNK], seq[a : a + CHUNK]
        c = r.size
        pose = gather(cols["pose"], r)
        tprob = gather(classes["tpose_prob"], f)
        e = np.arange(a, a + c) % expr.shape[0]
        seq_arr = pa.array(s)
        data = {
            "sample_id": pa.array(np.arange(a, a + c, dtype=np.int64)),
            **{k: v.take(seq_arr) for k, v in strings.items()},
            "frame": pa.array(f - offsets[s]),
            "source_frame": pa.array(gather(cols["source_frame"], r).astype(np.int64)),
            "time": pa.array(gather(cols["time"], r)),
            "pose_class": pa.array(gather(classes["class"], f)),
            "is_tpose": pa.array(tprob >= 0.5),
            "tpose_prob": pa.array(tprob),
            "weight": pa.array(tprob.astype(np.float64)),
            "mirrored": pa.array(np.zeros(c, dtype=bool)),
            "root_orient": fixed(pose[:, 0:3], 3),
            "body_pose": fixed(pose[:, 3:66], 63),
            "left_hand_pose": fixed(pose[:, 66:111], 45),
            "right_hand_pose": fixed(pose[:, 111:156], 45),
            "eye_pose": fixed(pose[:, 156:162], 6),
            "jaw_pose": fixed(gather(cols["jaw"], r), 3),
            "trans": fixed(gather(cols["trans"], r), 3),
            "left_hand_source": captured.take(pa.array(np.zeros(c, dtype=np.int64))),
            "right_hand_source": captured.take(pa.array(np.zeros(c, dtype=np.int64))),
            "expression_id": pa.array(np.char.add("e", e.astype(str))),
            "expression": fixed(expr[e], expr.shape[1]),
        }
        writer.write_table(pa.table(data, schema=schema), row_group_size=1 << 17)
    writer.close()


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
