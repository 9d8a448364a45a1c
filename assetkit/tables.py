"""Writing and reading assetkit tables (Parquet, CSV, JSON Lines) with their provenance.

Every table records its provenance, a JSON object (keys sorted): ``table`` (its kind),
``schema_version``, ``assetkit_version``, ``library_content_hash``, ``parameters``, ``seed``
and any extra summary the writer adds. Where a reader finds it:

- Parquet: in the Arrow schema's metadata, key ``assetkit`` (so
  ``pyarrow.parquet.read_table(path).schema.metadata[b"assetkit"]`` and
  ``pyarrow.parquet.read_metadata(path).metadata`` both see it), and as
  ``pandas.read_parquet(path).attrs["assetkit"]`` (the ``PANDAS_ATTRS`` key pandas reads);
- CSV and JSONL: a sidecar ``<file>.meta.json`` (the same object, plus ``columns``: each
  column's name and Arrow type, in the table's order);
- in memory (a sampler given no output path): the returned ``pyarrow.Table``'s schema
  metadata, exactly as in Parquet.

JSON Lines keep the table's column order, and an absent value is ``null`` in every table
(never ``""`` or NaN). ``polars.read_ndjson`` types a column from its first rows, so a column
that is null there needs its type given: :func:`polars_schema` reads it from the sidecar.

Output is byte-stable: the same rows and metadata give the same bytes (fixed compression,
no timestamps, sorted JSON).
"""

from __future__ import annotations

import base64
import io
import json
from pathlib import Path
from typing import Any

from .atomic import atomic_path, atomic_write_text
from .errors import BadArgument, SchemaVersionError, UnreadableFile
from .version import __version__

METADATA_KEY = b"assetkit"
PANDAS_ATTRS_KEY = b"PANDAS_ATTRS"  # pandas.read_parquet restores DataFrame.attrs from it
ARROW_SCHEMA_KEY = b"ARROW:schema"  # where Parquet files keep the Arrow schema (with its metadata)
FORMATS = ("parquet", "csv", "jsonl")
PATH_TAG = {b"assetkit": b"path"}  # Arrow field metadata of a column holding a library file path


def path_field(name: str):
    """A string column holding, per row, the path of a library file a renderer needs: POSIX,
    relative to the library root (the ``asset_root`` a recipe manifest records), null or ``""``
    where the row has none. ``assetkit bundle`` gathers every file such columns name, so a
    domain that adds a file to recipes only declares its column with this."""
    import pyarrow as pa

    return pa.field(name, pa.string(), metadata=PATH_TAG)


def path_columns(schema) -> list[str]:
    """Names of the :func:`path_field` columns of an Arrow schema, in schema order."""
    return [f.name for f in schema if f.metadata and f.metadata.get(b"assetkit") == PATH_TAG[b"assetkit"]]


def table_metadata(
    *,
    table: str,
    schema_version: int,
    parameters: dict,
    seed: int | None,
    library_content_hash: str,
    extra: dict | None = None,
) -> dict:
    """The provenance object written with every table."""
    meta = {
        "table": table,
        "schema_version": schema_version,
        "assetkit_version": __version__,
        "library_content_hash": library_content_hash,
        "parameters": parameters,
        "seed": seed,
    }
    if extra:
        overlap = set(meta) & set(extra)
        if overlap:
            raise ValueError(f"extra metadata may not override {sorted(overlap)}")
        meta.update(extra)
    return meta


def dumps_stable(obj) -> str:
    """JSON with sorted keys and no whitespace variation (diff- and hash-stable)."""
    return json.dumps(obj, sort_keys=True, indent=None, separators=(",", ":"), ensure_ascii=False, allow_nan=False)


def provenance_metadata(metadata: dict) -> dict[bytes, bytes]:
    """The Arrow schema metadata that carries ``metadata``: the ``assetkit`` key and pandas' attrs."""
    text = dumps_stable(metadata)
    return {METADATA_KEY: text.encode(), PANDAS_ATTRS_KEY: ('{"assetkit":' + text + "}").encode()}


def with_provenance(table, metadata: dict):
    """``table`` (a ``pyarrow.Table``) with ``metadata`` in its schema, as a Parquet file would carry it."""
    return table.replace_schema_metadata({**(table.schema.metadata or {}), **provenance_metadata(metadata)})


def format_from_path(path: str | Path, fmt: str | None) -> str:
    """The output format: ``fmt`` if given, else from the file suffix; validated."""
    if fmt is None:
        suffix = Path(path).suffix.lower().lstrip(".")
        fmt = {"parquet": "parquet", "pq": "parquet", "csv": "csv", "jsonl": "jsonl", "ndjson": "jsonl"}.get(
            suffix, "parquet"
        )
    if fmt not in FORMATS:
        raise BadArgument(f"unknown table format {fmt!r}; expected one of {', '.join(FORMATS)}")
    return fmt


class TableWriter:
    """Streams record batches into one table file, then moves it into place atomically.

    ``schema``: the ``pyarrow.Schema`` (fixed-size lists stay fixed-size in Parquet only when
    the schema says so). Use as a context manager; call :meth:`write` per batch and
    :meth:`finish` with the metadata once the summary is known (it may depend on all rows).
    With ``path=None`` nothing is written: after the ``with`` block :attr:`table` holds the
    rows as a ``pyarrow.Table`` with the metadata in its schema.
    """

    def __init__(self, path: str | Path | None, schema, fmt: str | None = "parquet", row_group_size: int = 1 << 17):
        self.path = None if path is None else Path(path)
        self.schema = schema
        self.fmt = "memory" if self.path is None else format_from_path(self.path, fmt)
        self.row_group_size = row_group_size
        self._ctx = None if self.path is None else atomic_path(self.path)
        self._tmp: Path | None = None
        self._writer: Any = None
        self._fh: Any = None
        self._meta: dict | None = None
        self._batches: list = []
        self.table: Any = None  # the pyarrow.Table of an in-memory writer, once the block ends

    def __enter__(self) -> TableWriter:
        if self._ctx is None:
            return self
        self._tmp = self._ctx.__enter__()
        if self.fmt == "parquet":
            # Metadata goes in at close (see finish); ParquetWriter writes the footer then.
            import pyarrow as pa
            import pyarrow.parquet as pq

            # Dictionary encoding and statistics pay off for strings and scalars; on float
            # lists they only cost time.
            strings = [f.name for f in self.schema if pa.types.is_string(f.type)]
            scalars = [
                f.name for f in self.schema if not pa.types.is_list(f.type) and not pa.types.is_fixed_size_list(f.type)
            ]
            self._writer = pq.ParquetWriter(
                str(self._tmp),
                self.schema,
                compression="zstd",
                compression_level=1,
                write_statistics=scalars,
                use_dictionary=strings,
            )
        else:
            if self.fmt == "csv":
                self._fh = open(self._tmp, "wb")
                # Column names are identifiers: written bare, as every CSV reader expects.
                self._fh.write((",".join(self.schema.names) + "\n").encode("utf-8"))
            else:
                self._fh = open(self._tmp, "w", encoding="utf-8", newline="\n")
        return self

    def write(self, batch) -> None:
        """Append a ``pyarrow.RecordBatch`` or ``Table`` with this writer's schema."""
        import pyarrow as pa

        table = batch if isinstance(batch, pa.Table) else pa.Table.from_batches([batch])
        if not table.schema.equals(self.schema):
            table = table.cast(self.schema)
        if self._ctx is None:
            self._batches.append(table)
        elif self._writer is not None:
            self._writer.write_table(table, row_group_size=self.row_group_size)
        else:
            if self.fmt == "csv":
                self._write_csv(table)
            elif _arrow_csv_ok(table):
                self._fh.write(_jsonl_lines(table))
            else:
                _write_text_rows(self._fh, table, self.fmt)

    def _write_csv(self, table) -> None:
        """CSV through Arrow's writer (vectorised): list cells as JSON arrays ``[a,b,...]`` with
        the shortest decimal that round-trips each float32, booleans as true/false."""
        import pyarrow as pa
        import pyarrow.compute as pc
        import pyarrow.csv as pcsv

        if not _arrow_csv_ok(table):
            text = io.StringIO()
            _write_text_rows(text, table, "csv")
            self._fh.write(text.getvalue().encode("utf-8"))
            return
        cols = []
        for field, col in zip(table.schema, table.columns, strict=True):
            if pa.types.is_list(field.type) or pa.types.is_fixed_size_list(field.type):
                inner = field.type.value_type
                as_list = pc.cast(col, pa.list_(inner)) if pa.types.is_fixed_size_list(field.type) else col
                text = pc.binary_join(pc.cast(as_list, pa.list_(pa.string())), ",")
                col = pc.binary_join_element_wise("[", text, "]", "")
            cols.append(col)
        out = pa.table(cols, names=table.schema.names)
        pcsv.write_csv(out, self._fh, pcsv.WriteOptions(include_header=False, quoting_style="needed"))

    def finish(self, metadata: dict) -> None:
        """Record the table's provenance; must be called before leaving the ``with`` block."""
        self._meta = metadata

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None and self._meta is None:
            raise RuntimeError("TableWriter.finish(metadata) was not called")
        if self._ctx is None:
            if exc_type is None:
                import pyarrow as pa

                rows = pa.concat_tables(self._batches) if self._batches else self.schema.empty_table()
                self.table = with_provenance(rows, self._meta or {})
            self._batches = []
            return
        try:
            if self._writer is not None:
                if exc_type is None:
                    # The Arrow schema a Parquet file carries was serialised when the writer
                    # opened, before the metadata was known; replace it with one that holds the
                    # metadata, so pq.read_table(...).schema.metadata and pandas attrs see it.
                    meta = provenance_metadata(self._meta or {})
                    arrow_schema = self.schema.with_metadata({**(self.schema.metadata or {}), **meta})
                    serialized = base64.b64encode(arrow_schema.serialize().to_pybytes())
                    self._writer.add_key_value_metadata(
                        {k.decode(): v.decode() for k, v in {**meta, ARROW_SCHEMA_KEY: serialized}.items()}
                    )
                self._writer.close()
            if self._fh is not None:
                self._fh.close()
        except BaseException as err:
            self._ctx.__exit__(type(err), err, err.__traceback__)
            raise
        self._ctx.__exit__(exc_type, exc, tb)
        if exc_type is None and self.fmt != "parquet" and self.path is not None:
            sidecar = {**(self._meta or {}), "columns": [[f.name, str(f.type)] for f in self.schema]}
            atomic_write_text(meta_sidecar(self.path), dumps_stable(sidecar) + "\n")


class BackgroundWrites:
    """A :class:`TableWriter`'s batches written on one background thread while the caller builds
    the next: pyarrow releases the GIL while it encodes and compresses, so on two cores the
    Parquet write overlaps the sampling. At most one write is pending (memory holds two
    batches) and batches are written in the order given, so the file is the same bytes as
    serial writes. Use as a context manager around the loop; :meth:`write` re-raises an earlier
    write's error."""

    def __init__(self, writer: TableWriter):
        self.writer = writer
        self._pool: Any = None
        self._pending: Any = None

    def __enter__(self) -> BackgroundWrites:
        from concurrent.futures import ThreadPoolExecutor

        self._pool = ThreadPoolExecutor(1, thread_name_prefix="assetkit-writer")
        return self

    def write(self, batch) -> None:
        self._wait()
        self._pending = self._pool.submit(self.writer.write, batch)

    def _wait(self) -> None:
        if self._pending is not None:
            pending, self._pending = self._pending, None
            pending.result()

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is None:
                self._wait()
            elif self._pending is not None:
                self._pending.exception()  # let it finish; the caller's error is the one raised
        finally:
            self._pool.shutdown(wait=True)


def _json_values(field, col):
    """One column as JSON value texts (a string array without nulls), computed by Arrow:
    numbers as their shortest round-trip decimals (NaN/Inf as null), strings escaped by
    :func:`json.dumps` once per distinct value, flat numeric lists as ``[a,b,...]``."""
    import pyarrow as pa
    import pyarrow.compute as pc

    t = field.type
    col = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    if pa.types.is_string(t) or pa.types.is_large_string(t):
        enc = pc.dictionary_encode(col)
        texts = pa.array([json.dumps(v, ensure_ascii=False) for v in enc.dictionary.to_pylist()], pa.string())
        out = pc.take(texts, enc.indices) if len(texts) else pa.nulls(len(col), pa.string())
    elif pa.types.is_boolean(t):
        out = pc.if_else(col, "true", "false")
    elif pa.types.is_integer(t):
        out = pc.cast(col, pa.string())
    elif pa.types.is_floating(t):
        out = pc.if_else(pc.is_finite(col), pc.cast(col, pa.string()), pa.scalar(None, pa.string()))
    else:  # flat numeric lists (checked by _arrow_csv_ok)
        as_list = pc.cast(col, pa.list_(t.value_type)) if pa.types.is_fixed_size_list(t) else col
        out = pc.binary_join_element_wise("[", pc.binary_join(pc.cast(as_list, pa.list_(pa.string())), ","), "]", "")
    return pc.fill_null(out, "null")


def _jsonl_lines(table) -> str:
    """JSON Lines for a table, keys in the table's column order, built by Arrow."""
    import pyarrow.compute as pc

    if table.num_rows == 0:
        return ""
    parts = []
    for i, name in enumerate(table.schema.names):
        field = table.schema.field(name)
        parts += [("{" if i == 0 else ",") + json.dumps(name) + ":", _json_values(field, table.column(name))]
    lines = pc.binary_join_element_wise(*parts, "}\n", "")
    return "".join(lines.to_pylist())


def _arrow_csv_ok(table) -> bool:
    """Whether every list column is flat, numeric, null-free and finite, so Arrow's string
    casts render its cells as JSON arrays; otherwise the Python writer is used."""
    import pyarrow as pa
    import pyarrow.compute as pc

    for field, col in zip(table.schema, table.columns, strict=True):
        if pa.types.is_list(field.type) or pa.types.is_fixed_size_list(field.type):
            inner = field.type.value_type
            if not (pa.types.is_integer(inner) or pa.types.is_floating(inner)):
                return False
            values = pc.list_flatten(col)
            if col.null_count or values.null_count:
                return False
            if pa.types.is_floating(inner) and len(values) and not pc.all(pc.is_finite(values)).as_py():
                return False
    return True


def meta_sidecar(path: str | Path) -> Path:
    path = Path(path)
    return path.with_name(path.name + ".meta.json")


def _write_text_rows(fh, table, fmt: str) -> None:
    # Lists become JSON arrays; floats use repr-stable formatting via json.
    columns = {name: table.column(name).to_pylist() for name in table.schema.names}
    names = table.schema.names
    n = table.num_rows
    if fmt == "jsonl":
        for i in range(n):
            row = {k: _jsonable(columns[k][i]) for k in names}  # the table's column order, not sorted
            fh.write(json.dumps(row, separators=(",", ":"), ensure_ascii=False, allow_nan=False) + "\n")
    else:
        import csv

        writer = csv.writer(fh, lineterminator="\n")
        for i in range(n):
            writer.writerow([_csv_cell(columns[k][i]) for k in names])


def _jsonable(v):
    if isinstance(v, float) and v != v:
        return None
    return v


def _csv_cell(v):
    if isinstance(v, list):
        return dumps_stable(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return ""
    return v


def write_table(path: str | Path, table, metadata: dict, fmt: str | None = None) -> Path:
    """Write a whole ``pyarrow.Table`` with its provenance; returns the path."""
    fmt = format_from_path(path, fmt)
    with TableWriter(path, table.schema, fmt) as writer:
        writer.write(table)
        writer.finish(metadata)
    return Path(path)


def read_parquet(source, columns: list[str] | None = None):
    """A whole Parquet file (a path or a ``pyarrow`` buffer reader) as a ``pyarrow.Table``.

    Reads through ``pq.ParquetFile`` rather than ``pq.read_table``: the latter builds a
    ``ParquetDataset``, importing ``pyarrow.dataset`` and pandas (0.4–1.5 s on this machine,
    more than reading a small table), and commands such as ``assetkit sample`` read such tables
    on their hot start-up path. Errors are pyarrow's (``ArrowException``/``OSError``).
    """
    import pyarrow.parquet as pq

    with pq.ParquetFile(source) as pf:
        return pf.read(columns=columns)


def polars_schema(path: str | Path) -> dict:
    """Column name -> polars dtype of a CSV/JSONL table written by assetkit, in the table's
    order, for ``polars.read_ndjson(path, schema=polars_schema(path))`` (needed when a column
    is null in its first rows, which polars would otherwise type as Null)."""
    import polars as pl
    import pyarrow as pa

    columns = read_metadata(path).get("columns")
    if not columns:
        raise SchemaVersionError("table sidecar lists no columns (written by an older assetkit)", path=path)
    arrow = {
        "int8": pa.int8(), "int16": pa.int16(), "int32": pa.int32(), "int64": pa.int64(),
        "float": pa.float32(), "double": pa.float64(), "bool": pa.bool_(), "string": pa.string(),
    }  # fmt: skip
    out = {}
    for name, type_text in columns:
        t = arrow.get(type_text)
        if t is None and type_text.startswith(("fixed_size_list<", "list<")):
            inner = type_text.split(": ", 1)[1].split(">", 1)[0]
            t = pa.list_(arrow[inner])  # read back as plain lists: JSON has no fixed width
        if t is None:
            raise SchemaVersionError(f"column {name!r} has a type polars_schema does not map: {type_text}", path=path)
        out[name] = pl.DataFrame(pa.table({name: pa.array([], t)})).schema[name]
    return out


def read_metadata(path: str | Path) -> dict:
    """The provenance object of a table written by assetkit (any format)."""
    path = Path(path)
    if not path.is_file():
        raise UnreadableFile("table file does not exist", path=path)
    if path.suffix.lower() in (".parquet", ".pq"):
        import pyarrow.parquet as pq

        try:
            kv = pq.read_metadata(str(path)).metadata or {}
        except Exception as exc:
            raise UnreadableFile(f"not a readable Parquet file ({exc})", path=path) from None
        raw = kv.get(METADATA_KEY)
    else:
        side = meta_sidecar(path)
        raw = side.read_bytes() if side.is_file() else None
    if raw is None:
        raise SchemaVersionError("table carries no assetkit metadata; it was not written by assetkit", path=path)
    return json.loads(raw)
