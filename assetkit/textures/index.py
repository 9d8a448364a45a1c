"""The skin-tone index: the statistics of every catalogued texture as arrays, read from the
stats table ``data/textures/stats-<hash>.parquet`` the catalog names, so matching and
sampling never decode an image.

The table is written before the catalog that points to it (the catalog is the commit point);
its name carries a hash of its rows, so a killed ingest never leaves the catalog pointing at a
table that does not describe it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import catalog_index
from ..errors import EmptyLibrary, LibraryError
from ..hashing import sha256_bytes
from ..library import Library
from ..schema import TABLE_SCHEMA_VERSIONS
from . import paths
from .catalog import TextureCatalog, TextureEntry, read_catalog

TABLE_KIND = "texture_stats"
_MAP_COLUMNS = ("albedo", "normal", "displacement", "bump", "mask")


def stats_schema():
    import pyarrow as pa

    v3 = pa.list_(pa.float64(), 3)
    fields = [
        pa.field("texture_id", pa.string()),
        pa.field("region", pa.string()),
        pa.field("gender", pa.string()),
        pa.field("monk", pa.int8()),
        pa.field("ita_deg", pa.float64()),
        pa.field("mean_linear", v3),
        pa.field("std_linear", v3),
        pa.field("srgb8_mean", v3),
        pa.field("lab_mean", v3),
        pa.field("lab_std", v3),
        pa.field("pixel_count", pa.int64()),
        pa.field("mask_source", pa.string()),
        pa.field("content_sha256", pa.string()),
    ]
    fields += [pa.field(f"{m}_file", pa.string()) for m in _MAP_COLUMNS]
    return pa.schema(fields)


def stats_table(entries: list[TextureEntry]):
    """The stats rows of ``entries`` (sorted by id) as a ``pyarrow.Table``."""
    import pyarrow as pa

    entries = sorted(entries, key=lambda e: e.texture_id)
    cols: dict[str, list] = {name: [] for name in stats_schema().names}
    for e in entries:
        s = e.stats
        cols["texture_id"].append(e.texture_id)
        cols["region"].append(e.region)
        cols["gender"].append(e.gender)
        cols["monk"].append(s.monk)
        cols["ita_deg"].append(s.ita_deg)
        for k in ("mean_linear", "std_linear", "srgb8_mean", "lab_mean", "lab_std"):
            cols[k].append(list(getattr(s, k)))
        cols["pixel_count"].append(s.pixel_count)
        cols["mask_source"].append(e.mask_source)
        cols["content_sha256"].append(e.content_sha256)
        for m in _MAP_COLUMNS:
            cols[f"{m}_file"].append(e.maps[m].file if m in e.maps else "")
    return pa.table(cols, schema=stats_schema())


def write_stats_table(library: Library, catalog: TextureCatalog) -> str:
    """Write the stats table of ``catalog`` (content-named, immutable); returns its path
    relative to the library root and sets ``catalog.stats_table``."""
    from ..tables import dumps_stable, table_metadata, write_table

    table = stats_table(list(catalog.entries.values()))
    rows_hash = sha256_bytes(dumps_stable(table.to_pylist()).encode("utf-8"))
    rel = paths.stats_table(rows_hash)
    path = library.root / rel
    if not path.exists():
        meta = table_metadata(
            table=TABLE_KIND,
            schema_version=TABLE_SCHEMA_VERSIONS["textures"],
            parameters={},
            seed=None,
            library_content_hash=rows_hash,
            extra={"rows": table.num_rows},
        )
        write_table(path, table, meta, fmt="parquet")
    catalog.stats_table = rel
    return rel


def remove_unreferenced(library: Library, catalog: TextureCatalog) -> list[Path]:
    """Delete stats tables and stored maps the committed catalog no longer names (call under
    the lock, after the catalog was written)."""
    keep = {catalog.stats_table} | {m.file for e in catalog.entries.values() for m in e.maps.values()}
    keep |= {f for f, _ in catalog.region_masks.values()}
    keep.add(catalog_index.index_path(library, paths.NAME).relative_to(library.root).as_posix())  # the layer's index
    base = library.path(paths.DATA)
    removed: list[Path] = []
    if not base.is_dir():
        return removed
    for path in sorted(base.rglob("*")):
        if path.is_file() and path.relative_to(library.root).as_posix() not in keep:
            path.unlink()
            removed.append(path)
    for folder in sorted((p for p in base.rglob("*") if p.is_dir()), key=lambda p: -len(p.parts)):
        if not any(folder.iterdir()):
            folder.rmdir()
    return removed


@dataclass
class TextureIndex:
    """Statistics of every catalogued texture set, one row per set, as numpy arrays.

    ``srgb8_mean``, ``lab_mean``, ``lab_std``: (N, 3) float64; ``gender``/``region``/``ids``:
    (N,) str arrays; ``monk``: (N,) int. File columns are relative to ``library_root``.
    """

    library_root: Path
    content_hash: str
    ids: np.ndarray
    region: np.ndarray
    gender: np.ndarray
    monk: np.ndarray
    srgb8_mean: np.ndarray
    lab_mean: np.ndarray
    lab_std: np.ndarray
    files: dict[str, np.ndarray]

    def rows(self, region: str) -> np.ndarray:
        """Row indices of one region, in id order."""
        return np.flatnonzero(self.region == region)

    def row_of(self, texture_id: str) -> int:
        hit = np.flatnonzero(self.ids == texture_id)
        if hit.size == 0:
            raise LibraryError(
                f"no texture {texture_id!r} in the library; ids look like face/<name>, body/<name>", asset_id=texture_id
            )
        return int(hit[0])


def load_index(library: Library) -> TextureIndex:
    """The index of ``library`` (reads the catalog and its stats table, no images)."""

    from ..schema import check_version, table_readable
    from ..tables import read_metadata, read_parquet

    catalog = read_catalog(library)
    if not catalog.entries or not catalog.stats_table:
        raise EmptyLibrary(
            "the library holds no skin textures; ingest a texture root "
            "(<root>/face/<id>_albedo.png, <root>/body/...) first",
            path=library.root,
        )
    path = library.root / catalog.stats_table
    meta = read_metadata(path)
    check_version(meta.get("schema_version"), table_readable("textures"), "texture stats table", str(path))
    t = read_parquet(str(path))

    def arr(name):
        return np.asarray(t.column(name).to_pylist())

    def vec(name):
        return np.asarray(t.column(name).to_pylist(), dtype=np.float64).reshape(-1, 3)

    return TextureIndex(
        library_root=library.root,
        content_hash=library.content_hash(("textures",)),
        ids=arr("texture_id").astype(str),
        region=arr("region").astype(str),
        gender=arr("gender").astype(str),
        monk=arr("monk").astype(np.int64),
        srgb8_mean=vec("srgb8_mean"),
        lab_mean=vec("lab_mean"),
        lab_std=vec("lab_std"),
        files={m: arr(f"{m}_file").astype(str) for m in _MAP_COLUMNS},
    )
