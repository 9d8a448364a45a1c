"""Read one row of a pose table or render-recipe table, without reading the rest of it.

Accepted inputs (``TABLE``):

- the pose table of ``assetkit sample-poses`` (Parquet, CSV or JSON Lines): pose columns
  ``root_orient`` [3], ``body_pose`` [63], ``left_hand_pose`` [45], ``right_hand_pose`` [45],
  ``trans`` [3], and optionally ``eye_pose`` [6], ``jaw_pose`` [3], ``expression`` [K], ``gender``;
- a render-recipe table of ``assetkit sample``: the same columns with a ``pose_`` prefix
  (detected by the columns present), plus ``gender`` and ``body_betas``;
- a recipe output folder (or its ``manifest.json``) with shards, where ``row`` is the global
  row: the manifest's ``{"shards": [{"file", "rows": [start, stop)}, ...]}`` names the shard.

The table must carry assetkit's metadata, naming its kind (``poses`` or ``recipes``) and a
schema version this assetkit reads.

Parquet is read one row group at a time (the one holding the row, only the needed columns);
CSV and JSONL are streamed line by line up to the row. Values are returned as float32, the
tables' precision, axis-angle radians relative to the parent joint, translation in metres.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import (
    BadArgument,
    BadManifest,
    BadShape,
    MissingKey,
    NonFiniteValues,
    UnknownGender,
    UnreadableFile,
)
from ..poses import layout as L

DEFAULT_FRAME_RATE = 30.0
MANIFEST_NAME = "manifest.json"
RECIPE_PREFIX = "pose_"

# Pose fields: name -> width. Required ones first; a table without them cannot be exported.
REQUIRED = {"root_orient": 3, "body_pose": 63, "left_hand_pose": 45, "right_hand_pose": 45, "trans": 3}
OPTIONAL = {"eye_pose": 6, "jaw_pose": 3}


@dataclass(frozen=True)
class PoseRow:
    """One sampled row, final values (mirroring and splicing already applied).

    Arrays are float32. ``root_orient`` (3,), ``body_pose`` (21, 3) joints 1..21 in SMPL-H
    order, ``left_hand_pose``/``right_hand_pose`` (15, 3) MANO order, ``eye_pose`` (2, 3) left
    then right eye or None, ``jaw_pose`` (3,) or None: axis-angle radians relative to the parent.
    ``trans`` (3,) metres, SMPL's frame (y up). ``betas`` (B,) neutral SMPL-H betas (recipe
    tables) or None; ``expression`` (K,) blendshape weights or None, named by
    ``expression_names`` when the table records them.
    """

    source: Path  # the file the row was read from (the shard, for a recipe folder)
    row: int  # the row as asked for (global across shards)
    row_in_file: int
    kind: str  # "poses" (pose table) or "recipes" (pose_ prefixed columns)
    gender: str
    root_orient: np.ndarray
    body_pose: np.ndarray
    left_hand_pose: np.ndarray
    right_hand_pose: np.ndarray
    trans: np.ndarray
    eye_pose: np.ndarray | None
    jaw_pose: np.ndarray | None
    betas: np.ndarray | None
    expression: np.ndarray | None
    expression_names: tuple[str, ...]
    frame_rate: float

    def smplh_pose(self) -> np.ndarray:
        """(52, 3) axis-angle of SMPL-H joints 0..51: root, body 1..21, left hand, right hand."""
        return np.concatenate([self.root_orient[None], self.body_pose, self.left_hand_pose, self.right_hand_pose])

    def full_pose(self) -> np.ndarray:
        """(54, 3) in :mod:`assetkit.poses.layout` order: :meth:`smplh_pose` then the eyes (zero if absent)."""
        eyes = self.eye_pose if self.eye_pose is not None else np.zeros((2, 3), np.float32)
        return np.concatenate([self.smplh_pose(), eyes])


def read_pose_row(table: str | Path, row: int) -> PoseRow:
    """Read row ``row`` (0-based) of ``table``: a pose/recipe table file, a shard folder or its manifest."""
    path = Path(table)
    if isinstance(row, bool) or not isinstance(row, int | np.integer):
        raise BadArgument(f"row must be an integer, got {row!r}")
    row = int(row)
    if row < 0:
        raise BadArgument(f"row must be >= 0, got {row}", path=path)
    if not path.exists():
        raise UnreadableFile("table does not exist", path=path)
    if path.is_dir() or path.name == MANIFEST_NAME:
        manifest = path / MANIFEST_NAME if path.is_dir() else path
        shard, start = _shard_of(manifest, row)
        return _read_file(shard, row, row - start)
    return _read_file(path, row, row)


def _shard_of(manifest: Path, row: int) -> tuple[Path, int]:
    """The shard file holding global ``row`` and the shard's first global row.

    The manifest is read by :func:`assetkit.recipes.shards.read_manifest` (table kind and schema
    version checked there). Shard hashes are not verified: that would read whole shards.
    """
    from ..recipes.shards import read_manifest

    data = read_manifest(manifest.parent)
    shards = data.get("shards") if isinstance(data, dict) else None
    if not isinstance(shards, list) or not shards:
        raise MissingKey("manifest has no 'shards' list", path=manifest)
    total = 0
    for i, entry in enumerate(shards):
        rows = entry.get("rows") if isinstance(entry, dict) else None
        name = entry.get("file") if isinstance(entry, dict) else None
        ints = isinstance(rows, list) and len(rows) == 2 and all(type(v) is int for v in rows)
        if not isinstance(name, str) or not isinstance(rows, list) or not ints or not 0 <= rows[0] <= rows[1]:
            raise BadManifest(
                f"shard {i} needs 'file' (string) and 'rows' [start, stop) with 0 <= start <= stop", path=manifest
            )
        start, stop = rows
        total = max(total, stop)
        if start <= row < stop:
            shard = manifest.parent / name
            if not shard.is_file():
                raise UnreadableFile(f"shard {i} named in {manifest} does not exist", path=shard)
            return shard, start
    raise BadArgument(f"row {row} is out of range: the shards hold rows 0..{total - 1}", path=manifest)


def _read_file(path: Path, row: int, local: int) -> PoseRow:
    if not path.is_file():
        raise UnreadableFile("table is not a regular file", path=path)
    suffix = path.suffix.lower()
    if suffix in (".csv", ".jsonl", ".ndjson"):
        record, meta = _read_text_row(path, local, suffix)
    else:
        record, meta = _read_parquet_row(path, local)
    return _to_pose_row(record, meta, path, row, local)


READABLE_TABLES = ("poses", "recipes")


def _check_table(meta: dict, path: Path) -> None:
    """The table is one assetkit wrote (its metadata names the kind) of a version this assetkit reads."""
    from ..errors import SchemaVersionError
    from ..schema import check_version, table_readable

    kind = meta.get("table")
    if not meta:
        raise SchemaVersionError(
            "table carries no assetkit metadata (Parquet key 'assetkit', or the .meta.json beside a "
            "CSV/JSONL); it was not written by assetkit sample-poses / sample",
            path=path,
        )
    if kind not in READABLE_TABLES:
        raise UnreadableFile(f"table is a {kind!r} table, not a pose or recipe table", path=path)
    check_version(meta.get("schema_version"), table_readable(kind), f"{kind} table", str(path))


def _columns_wanted(names: list[str], path: Path) -> tuple[str, list[str]]:
    """(prefix, column names to read) from the table's column names; raises when pose columns are missing."""
    prefix = RECIPE_PREFIX if RECIPE_PREFIX + "root_orient" in names else ""
    missing = [prefix + c for c in REQUIRED if prefix + c not in names]
    if missing:
        raise MissingKey(
            f"not a pose or recipe table: missing column(s) {', '.join(missing)} "
            f"(expected the columns of 'assetkit sample-poses' or 'assetkit sample')",
            path=path,
        )
    wanted = [prefix + c for c in (*REQUIRED, *OPTIONAL)] + [
        prefix + "expression",
        "expression",
        prefix + "gender",
        "gender",
        "body_betas",
    ]
    return prefix, [c for c in dict.fromkeys(wanted) if c in names]


def _read_parquet_row(path: Path, local: int) -> tuple[dict, dict]:
    import pyarrow.parquet as pq

    try:
        pf = pq.ParquetFile(str(path))
    except Exception as exc:  # pyarrow raises ArrowInvalid / OSError variants for non-Parquet bytes
        raise UnreadableFile(f"not a readable Parquet table ({exc})", path=path) from None
    meta = _parquet_meta(pf)
    _check_table(meta, path)
    _, columns = _columns_wanted(pf.schema_arrow.names, path)
    n = pf.metadata.num_rows
    if local >= n:
        raise BadArgument(f"row {local} is out of range: the table has {n} rows (0..{n - 1})", path=path)
    start = 0
    for group in range(pf.metadata.num_row_groups):
        size = pf.metadata.row_group(group).num_rows
        if local < start + size:
            try:
                part = pf.read_row_group(group, columns=columns).slice(local - start, 1)
            except Exception as exc:
                raise UnreadableFile(f"row group {group} does not decode ({exc})", path=path) from None
            return {k: v[0] for k, v in part.to_pydict().items()}, meta
        start += size
    raise UnreadableFile("row groups hold fewer rows than the footer says", path=path)


def _parquet_meta(pf) -> dict:
    from ..tables import METADATA_KEY

    raw = (pf.metadata.metadata or {}).get(METADATA_KEY)
    try:
        meta = json.loads(raw) if raw else {}
    except (UnicodeDecodeError, json.JSONDecodeError):
        meta = {}
    return meta if isinstance(meta, dict) else {}


def _read_text_row(path: Path, local: int, suffix: str) -> tuple[dict, dict]:
    import csv

    from ..tables import meta_sidecar

    meta: dict = {}
    side = meta_sidecar(path)
    if side.is_file():
        try:
            meta = json.loads(side.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            meta = {}
    _check_table(meta if isinstance(meta, dict) else {}, path)
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            if suffix == ".csv":
                reader = csv.DictReader(fh)
                _columns_wanted(list(reader.fieldnames or []), path)
                count = 0
                for count, rec in enumerate(reader, start=1):
                    if count - 1 == local:
                        return {k: _csv_value(v) for k, v in rec.items()}, meta
            else:
                count = 0
                for count, line in enumerate(fh, start=1):
                    if count - 1 == local:
                        rec = json.loads(line)
                        if not isinstance(rec, dict):
                            raise UnreadableFile(f"line {count} is not a JSON object", path=path)
                        _columns_wanted(list(rec), path)
                        return rec, meta
    except (UnicodeDecodeError, json.JSONDecodeError, csv.Error) as exc:
        raise UnreadableFile(f"table does not parse ({exc})", path=path) from None
    raise BadArgument(
        f"row {local} is out of range: the table has {count} rows" + (f" (0..{count - 1})" if count else ""), path=path
    )


def _csv_value(cell: str | None):
    # assetkit's CSV writer stores lists as JSON arrays; scalars stay strings.
    if cell and cell[:1] == "[":
        try:
            return json.loads(cell)
        except json.JSONDecodeError:
            return cell
    return cell


def _vector(record: dict, column: str, width: int | None, path: Path, local: int) -> np.ndarray:
    value = record.get(column)
    if value is None:
        raise MissingKey(f"row {local}: column {column} is null", path=path)
    try:
        arr = np.asarray(value, dtype=np.float32)
    except (TypeError, ValueError):
        raise BadShape(f"row {local}: column {column} is not a list of numbers", path=path) from None
    if arr.ndim != 1 or (width is not None and arr.size != width):
        raise BadShape(f"row {local}: column {column} has {arr.size} values, expected {width}", path=path)
    if not np.isfinite(arr).all():
        raise NonFiniteValues(f"row {local}: column {column} holds NaN or Inf", path=path)
    return arr


def _pose_meta(meta: dict) -> dict:
    """The pose sampler's part of a table's metadata: top level (pose table) or ``pose`` (recipes)."""
    nested = meta.get("pose")
    return nested if isinstance(nested, dict) else meta


def _rate(v) -> float | None:
    if isinstance(v, list) and len(v) == 1:  # "stored_fps": the distinct rates of the sequences
        v = v[0]
    if isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v) and v > 0:
        return float(v)
    return None


def _frame_rate(meta: dict) -> float:
    """The frame store's rate when the metadata records one rate, else :data:`DEFAULT_FRAME_RATE`.

    A table drawn from sequences stored at several rates has no single rate for a row, so it
    gets the default too; a single exported frame does not depend on it.
    """
    pose = _pose_meta(meta)
    found = meta.get("parameters")
    params: dict = found if isinstance(found, dict) else {}
    for source in (pose, meta, params):
        for key in ("frame_rate", "fps", "stored_fps"):
            rate = _rate(source.get(key))
            if rate is not None:
                return rate
    return DEFAULT_FRAME_RATE


def _to_pose_row(record: dict, meta: dict, path: Path, row: int, local: int) -> PoseRow:
    prefix, _ = _columns_wanted(list(record), path)
    req = {name: _vector(record, prefix + name, width, path, local) for name, width in REQUIRED.items()}
    opt = {
        name: (_vector(record, prefix + name, width, path, local) if record.get(prefix + name) is not None else None)
        for name, width in OPTIONAL.items()
    }
    gender = record.get("gender", record.get(prefix + "gender"))
    gender = "neutral" if gender is None else str(gender).strip().lower()
    if gender not in L.GENDERS:
        raise UnknownGender(f"row {local}: gender {gender!r} is not one of {', '.join(L.GENDERS)}", path=path)
    betas = _vector(record, "body_betas", None, path, local) if record.get("body_betas") is not None else None
    expr = None
    for col in (prefix + "expression", "expression"):
        if record.get(col) is not None:
            expr = _vector(record, col, None, path, local)
            break
    if expr is not None and expr.size == 0:
        expr = None  # the pose sampler writes empty lists when the library has no expressions
    names = _pose_meta(meta).get("expression_names") or []
    named = isinstance(names, list) and expr is not None and len(names) == expr.size
    names = tuple(str(n) for n in names) if named else ()
    return PoseRow(
        source=path,
        row=row,
        row_in_file=local,
        kind="recipes" if prefix else "poses",
        gender=gender,
        root_orient=req["root_orient"],
        body_pose=req["body_pose"].reshape(21, 3),
        left_hand_pose=req["left_hand_pose"].reshape(15, 3),
        right_hand_pose=req["right_hand_pose"].reshape(15, 3),
        trans=req["trans"],
        eye_pose=None if opt["eye_pose"] is None else opt["eye_pose"].reshape(2, 3),
        jaw_pose=opt["jaw_pose"],
        betas=betas,
        expression=expr,
        expression_names=names,
        frame_rate=_frame_rate(meta),
    )


LABEL_COLUMNS = ("sample_id", "dataset", "sequence_id", "frame", "pose_class", "is_tpose", "tpose_prob", "mirrored")
"""Columns :func:`read_pose_rows` returns beside each row when the table has them (pose tables do)."""


def read_pose_rows(table: str | Path, start: int, stop: int) -> list[tuple[PoseRow, dict]]:
    """Rows ``start:stop`` (0-based, ``stop`` clipped to the table) of a pose/recipe table file or
    shard folder, each with its :data:`LABEL_COLUMNS` values present in the table (a dict).

    Parquet reads only the row groups that overlap the range; CSV and JSONL stream up to ``stop``.
    Raises :class:`BadArgument` for an empty or inverted range or a ``start`` past the end.
    """
    path = Path(table)
    if start < 0 or stop <= start:
        raise BadArgument(f"rows {start}:{stop} is not a range of rows (need 0 <= start < stop)", path=path)
    if not path.exists():
        raise UnreadableFile("table does not exist", path=path)
    if path.is_dir() or path.name == MANIFEST_NAME:
        out: list[tuple[PoseRow, dict]] = []
        row = start
        while row < stop:
            manifest = path / MANIFEST_NAME if path.is_dir() else path
            try:
                shard, first = _shard_of(manifest, row)
            except BadArgument:
                if out:
                    break  # the range runs past the last shard: clip, as for one file
                raise
            part = _read_file_range(shard, row - first, stop - first, row)
            out.extend(part)
            row += len(part)
            if not part:
                break
        return out
    return _read_file_range(path, start, stop, start)


_LABEL_TYPES = {"sample_id": int, "frame": int, "pose_class": int, "tpose_prob": float}


def _label(key: str, value):
    """A label cell typed as Parquet stores it (CSV cells are text, JSON ones may be too)."""
    if not isinstance(value, str):
        return value
    if key in ("is_tpose", "mirrored"):
        return value.strip().lower() in ("true", "1")
    kind = _LABEL_TYPES.get(key)
    try:
        return kind(value) if kind is not None and value != "" else value
    except ValueError:
        return value


def _labels(record: dict) -> dict:
    return {k: _label(k, record[k]) for k in LABEL_COLUMNS if k in record}


def _read_file_range(path: Path, start: int, stop: int, first_global: int) -> list[tuple[PoseRow, dict]]:
    if not path.is_file():
        raise UnreadableFile("table is not a regular file", path=path)
    suffix = path.suffix.lower()
    records: list[dict]
    if suffix in (".csv", ".jsonl", ".ndjson"):
        records, meta = _read_text_range(path, start, stop, suffix)
    else:
        records, meta = _read_parquet_range(path, start, stop)
    return [(_to_pose_row(rec, meta, path, first_global + i, start + i), _labels(rec)) for i, rec in enumerate(records)]


def _read_parquet_range(path: Path, start: int, stop: int) -> tuple[list[dict], dict]:
    import pyarrow.parquet as pq

    try:
        pf = pq.ParquetFile(str(path))
    except Exception as exc:  # pyarrow raises ArrowInvalid / OSError variants for non-Parquet bytes
        raise UnreadableFile(f"not a readable Parquet table ({exc})", path=path) from None
    meta = _parquet_meta(pf)
    _check_table(meta, path)
    names = pf.schema_arrow.names
    _, columns = _columns_wanted(names, path)
    columns += [c for c in LABEL_COLUMNS if c in names and c not in columns]
    n = pf.metadata.num_rows
    if start >= n:
        raise BadArgument(f"row {start} is out of range: the table has {n} rows (0..{n - 1})", path=path)
    stop = min(stop, n)
    groups, first, offset = [], None, 0
    for group in range(pf.metadata.num_row_groups):
        size = pf.metadata.row_group(group).num_rows
        if offset < stop and offset + size > start:
            groups.append(group)
            first = offset if first is None else first
        offset += size
    try:
        part = pf.read_row_groups(groups, columns=columns)
    except Exception as exc:
        raise UnreadableFile(f"row groups {groups} do not decode ({exc})", path=path) from None
    part = part.slice(start - (first or 0), stop - start)
    return part.to_pylist(), meta


def _read_text_range(path: Path, start: int, stop: int, suffix: str) -> tuple[list[dict], dict]:
    import csv

    from ..tables import meta_sidecar

    meta: dict = {}
    side = meta_sidecar(path)
    if side.is_file():
        try:
            meta = json.loads(side.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            meta = {}
    _check_table(meta if isinstance(meta, dict) else {}, path)
    out: list[dict] = []
    count = 0
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            if suffix == ".csv":
                reader = csv.DictReader(fh)
                _columns_wanted(list(reader.fieldnames or []), path)
                for count, rec in enumerate(reader, start=1):
                    if count > start:
                        out.append({k: _csv_value(v) for k, v in rec.items()})
                    if count >= stop:
                        break
            else:
                for count, line in enumerate(fh, start=1):
                    if count > start:
                        rec = json.loads(line)
                        if not isinstance(rec, dict):
                            raise UnreadableFile(f"line {count} is not a JSON object", path=path)
                        _columns_wanted(list(rec), path)
                        out.append(rec)
                    if count >= stop:
                        break
    except (UnicodeDecodeError, json.JSONDecodeError, csv.Error) as exc:
        raise UnreadableFile(f"table does not parse ({exc})", path=path) from None
    if not out:
        raise BadArgument(
            f"row {start} is out of range: the table has {count} rows" + (f" (0..{count - 1})" if count else ""),
            path=path,
        )
    return out, meta
