"""Background Parquet writes (tables.BackgroundWrites): the same bytes as serial writes, errors surface."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest

from assetkit.tables import BackgroundWrites, TableWriter


def _batches(k: int = 5, rows: int = 3000):
    rng = np.random.default_rng(0)
    names = pa.array([f"textures/face/f{i:03d}/albedo.png" for i in range(40)] + [None], pa.string())
    for b in range(k):
        yield pa.table(
            {
                "row": pa.array(np.arange(b * rows, (b + 1) * rows, dtype=np.int64)),
                "x": pa.array(rng.normal(size=rows).astype(np.float32)),
                "path": names.take(pa.array(rng.integers(0, 41, rows).astype(np.int32))),
            }
        )


def _write(path, background: bool) -> bytes:
    batches = list(_batches())
    with TableWriter(path, batches[0].schema) as writer:
        if background:
            with BackgroundWrites(writer) as bg:
                for t in batches:
                    bg.write(t)
        else:
            for t in batches:
                writer.write(t)
        writer.finish({"table": "test"})
    return path.read_bytes()


def test_same_bytes_as_serial_writes(tmp_path):
    assert _write(tmp_path / "a.parquet", True) == _write(tmp_path / "b.parquet", False)


def test_a_failed_write_is_raised_and_nothing_is_left(tmp_path):
    good = next(_batches())
    bad = pa.table({"row": pa.array(["not a number"] * 3), "x": pa.array([1.0] * 3), "path": pa.array(["p"] * 3)})
    path = tmp_path / "c.parquet"
    with pytest.raises((pa.ArrowInvalid, pa.ArrowTypeError, ValueError)):
        with TableWriter(path, good.schema) as writer:
            with BackgroundWrites(writer) as bg:
                bg.write(good)
                bg.write(bad)  # the cast fails on the writer thread
                bg.write(good)  # re-raises it here (or at the end of the block)
            writer.finish({"table": "test"})
    assert not path.exists() and list(tmp_path.iterdir()) == []
