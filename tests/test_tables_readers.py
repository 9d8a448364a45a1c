"""Tables as their readers expect them: provenance visible to pyarrow and pandas, JSON Lines that
polars reads in the table's column order, and absent values null the same way in every table."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import polars as pl
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

import assetkit
from assetkit.poses.sample import PoseSampleParams, sample_poses
from assetkit.tables import polars_schema, read_metadata, table_metadata, write_table

from .sampling_fixtures import build_library

SAMPLERS = {
    "sample_poses": {"n": 150, "seed": 2},
    "sample_textures": {"n": 150, "seed": 2},
    "sample_clothing": {"n": 150, "seed": 2},
    "sample_identities": {"n": 150, "seed": 2},
}


@pytest.fixture(scope="module")
def api_lib(default_lib):
    return assetkit.open_library()


@pytest.mark.parametrize("method", sorted(SAMPLERS))
def test_parquet_provenance_visible_to_pyarrow_and_pandas(api_lib, tmp_path, method):
    path = tmp_path / "t.parquet"
    getattr(api_lib, method)(**SAMPLERS[method], out=path)
    meta = read_metadata(path)
    table = pq.read_table(path)
    assert json.loads(table.schema.metadata[b"assetkit"]) == meta
    assert pd.read_parquet(path).attrs["assetkit"] == meta
    assert pq.read_metadata(path).metadata[b"assetkit"] == table.schema.metadata[b"assetkit"]
    # The schema replaced at close keeps every type: fixed-size lists stay fixed-size.
    fixed = [f.name for f in table.schema if pa.types.is_fixed_size_list(f.type)]
    assert fixed or method == "sample_clothing"
    again = tmp_path / "again.parquet"
    getattr(api_lib, method)(**SAMPLERS[method], out=again)
    assert again.read_bytes() == path.read_bytes()  # still byte-stable


@pytest.mark.parametrize("method", sorted(SAMPLERS))
def test_jsonl_read_by_polars_in_column_order(api_lib, tmp_path, method):
    path = tmp_path / "t.jsonl"
    getattr(api_lib, method)(**SAMPLERS[method], out=path)
    ref = getattr(api_lib, method)(**SAMPLERS[method])
    frame = pl.read_ndjson(path, schema=polars_schema(path))
    assert frame.columns == ref.column_names
    assert frame.height == ref.num_rows
    for name in ref.column_names:  # values as the in-memory table holds them
        want = ref.column(name)
        if pa.types.is_fixed_size_list(want.type):
            want = pc.cast(want, pa.list_(want.type.value_type))
        got = frame.get_column(name).to_arrow()
        assert got.to_pylist() == want.to_pylist(), name
    assert [line.split('"')[1] for line in path.read_text().splitlines()[:1]] == [ref.column_names[0]]


def test_polars_reads_a_column_null_in_its_first_rows(tmp_path):
    """polars types a column from its first 100 rows; with the sidecar's schema a column that is
    null there reads as its real type, values intact."""
    n = 300
    slot = [None] * 250 + ["gloves/work_left"] * 50
    angle = pa.array([None] * 200 + [[0.5, -0.25, 1.0]] * 100, pa.list_(pa.float32(), 3))
    table = pa.table({"row": pa.array(np.arange(n)), "slot": pa.array(slot, pa.string()), "angle": angle})
    meta = table_metadata(table="t", schema_version=1, parameters={}, seed=0, library_content_hash="sha256:0")
    path = write_table(tmp_path / "t.jsonl", table, meta)
    with pytest.raises(pl.exceptions.ComputeError):
        pl.read_ndjson(path)  # the limitation the schema is for
    frame = pl.read_ndjson(path, schema=polars_schema(path))
    assert frame.columns == ["row", "slot", "angle"]
    assert frame["slot"].to_list() == slot and frame["slot"].dtype == pl.String
    assert frame["angle"].to_list()[199:201] == [None, [0.5, -0.25, 1.0]]


@pytest.mark.parametrize("method", sorted(SAMPLERS))
def test_absent_values_are_null_in_every_table(api_lib, method):
    """No table marks an absent value with "" or NaN: absent is null, the same everywhere."""
    table = getattr(api_lib, method)(**SAMPLERS[method])
    for field, col in zip(table.schema, table.columns, strict=True):
        if pa.types.is_string(field.type):
            assert not pc.any(pc.equal(col, "")).as_py(), f"{field.name} holds empty strings"
        if pa.types.is_floating(field.type):
            assert not pc.any(pc.is_nan(col)).as_py(), f"{field.name} holds NaN"
    if method == "sample_textures":  # the default library's faces have no normal maps: null
        assert table.column("face_normal").null_count == table.num_rows
        assert table.column("face_albedo").null_count == 0


def test_pose_table_without_expression_library_has_null_expressions(tmp_path):
    lib = build_library(tmp_path, expressions=False)
    with pytest.warns(assetkit.AssetkitWarning, match="no expression library"):
        result = sample_poses(lib, PoseSampleParams(n=20, components=4, classify_subsample=100), None)
    table = result.table
    assert table.column("expression_id").null_count == 20 and table.column("expression").null_count == 20
    assert result.path is None and read_metadata_of(table)["table"] == "poses"


def read_metadata_of(table: pa.Table) -> dict:
    return json.loads(table.schema.metadata[b"assetkit"])
