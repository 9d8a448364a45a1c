"""Writing render recipes as K Parquet shards plus ``manifest.json``.

Shards split the identities into K contiguous, near-equal ranges (``floor(k * I / K)``), so no
row straddles two shards and an identity's frames stay in one. Each shard is written to a temp
file and renamed; the manifest is written last, so a folder with a manifest is complete.
Shards of an earlier run that the new manifest does not list are removed after it is written.

``manifest.json`` (keys sorted): ``table``, ``schema_version``, ``assetkit_version``,
``library_content_hash``, ``parameters``, ``seed``, ``rows``, ``identities``,
``frames_per_identity``, ``columns``, ``metadata`` (the samplers' provenance), ``asset_root``
and ``path_columns`` (below) and ``shards``:
``[{file, rows: [start, stop), identities: [start, stop), sha256, bytes, usd?: {file, sha256}}]``;
with USD shards, ``assets.usda`` beside them is the layer their references go through
(:func:`assetkit.recipes.usd_shard.write_assets_layer`).

**Path columns** (``path_columns``: the columns declared with :func:`assetkit.tables.path_field`:
``skin_{face,body}_{albedo,normal,displacement,bump,mask}``, ``outfit_<slot>_<role>``) hold, per
row, a file a renderer needs, as a POSIX path relative to ``asset_root`` (null or ``""``: none).
``asset_root`` is the library's absolute root for ``assetkit sample``'s output; a relative
``asset_root`` (a bundle's ``".."``) is relative to the folder holding the manifest. So a path
resolves as ``(manifest folder / asset_root / value)``; :func:`resolve_path` does exactly that.
"""

from __future__ import annotations

import json
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import __version__
from ..atomic import atomic_write_text
from ..errors import AssetkitWarning
from ..hashing import sha256_file
from ..library import Library
from ..progress import NULL_PROGRESS, ProgressSink
from ..safe_io import check_output_dir
from ..schema import RECIPES_READABLE, TABLE_SCHEMA_VERSIONS
from ..tables import TableWriter, path_columns, table_metadata
from .compose import RecipeSampler
from .params import RecipeParams

CHUNK_ROWS = 1 << 15
SHARD_NAME = re.compile(r"shard-\d+-of-\d+\.(parquet|usdc)")  # only files this module writes
MANIFEST = "manifest.json"
TABLE = "recipes"


def plan_shards(identities: int, frames_per_identity: int, n: int, shards: int) -> list[tuple[int, int, int, int]]:
    """``[(first identity, stop identity, first row, stop row)]`` of each shard."""
    out = []
    for k in range(shards):
        i0, i1 = k * identities // shards, (k + 1) * identities // shards
        out.append((i0, i1, i0 * frames_per_identity, min(i1 * frames_per_identity, n)))
    return out


@dataclass
class RecipeResult:
    out_dir: Path
    manifest: dict

    def to_dict(self) -> dict:
        return {"out_dir": str(self.out_dir), "manifest": self.manifest}


def write_recipes(
    library: Library,
    params: RecipeParams,
    out_dir: str | Path,
    *,
    usd: bool = False,
    progress: ProgressSink = NULL_PROGRESS,
) -> RecipeResult:
    """Sample ``params.n`` recipe rows into ``out_dir`` (shards + manifest); returns the manifest."""
    params.validate()
    out_dir = Path(out_dir)
    check_output_dir(out_dir)  # it receives the shards and manifest.json
    out_dir.mkdir(parents=True, exist_ok=True)
    sampler = RecipeSampler(library, params, progress)
    # An earlier run's manifest must not describe shards this run is about to overwrite: until
    # the new manifest is written, the folder has none (and so reads as incomplete).
    (out_dir / MANIFEST).unlink(missing_ok=True)
    for msg in sampler.pose.notes:
        warnings.warn(msg, AssetkitWarning, stacklevel=2)
    schema = sampler.schema()
    lib_hash = library.content_hash()
    extra = sampler.metadata()
    plan = plan_shards(params.identities, params.frames_per_identity, params.n, params.shards)
    width = max(5, len(str(params.shards)))
    entries = []
    prims = None
    if usd:
        from .usd_shard import AssetPrims, write_assets_layer, write_usd_shard

        prims = AssetPrims(library)
        write_assets_layer(library, out_dir)
    counts = {"gender": {g: 0 for g in ("male", "female", "neutral")}, "within_bound": 0}
    with progress.task("recipe rows", total=params.n, unit="rows") as task:
        for k, (i0, i1, r0, r1) in enumerate(plan):
            name = f"shard-{k:0{width}d}-of-{params.shards:0{width}d}"
            path = out_dir / f"{name}.parquet"
            with TableWriter(path, schema, "parquet") as writer:
                for a in range(r0, r1, CHUNK_ROWS):
                    table = sampler.rows(a, min(a + CHUNK_ROWS, r1))
                    _count(table, counts)
                    writer.write(table)
                    task.advance(table.num_rows)
                writer.finish(
                    table_metadata(
                        table=TABLE,
                        schema_version=TABLE_SCHEMA_VERSIONS[TABLE],
                        parameters=params.to_dict(),
                        seed=params.seed,
                        library_content_hash=lib_hash,
                        extra={
                            "shard": {"index": k, "of": params.shards, "rows": [r0, r1], "identities": [i0, i1]},
                            **extra,
                        },
                    )
                )
            entry = {
                "file": path.name,
                "rows": [r0, r1],
                "identities": [i0, i1],
                "sha256": sha256_file(path),
                "bytes": path.stat().st_size,
            }
            if prims is not None:
                upath = out_dir / f"{name}.usdc"
                write_usd_shard(library, path, upath, prims)
                entry["usd"] = {"file": upath.name, "sha256": sha256_file(upath)}
            entries.append(entry)
    manifest = {
        "table": TABLE,
        "schema_version": TABLE_SCHEMA_VERSIONS[TABLE],
        "assetkit_version": __version__,
        "library_content_hash": lib_hash,
        "parameters": params.to_dict(),
        "seed": params.seed,
        "rows": params.n,
        "identities": params.identities,
        "frames_per_identity": params.frames_per_identity,
        "columns": schema.names,
        "asset_root": str(library.root.absolute()),
        "path_columns": path_columns(schema),
        "metadata": extra,
        "counts": counts,
        "shards": entries,
    }
    atomic_write_text(out_dir / MANIFEST, json.dumps(manifest, sort_keys=True, indent=1, allow_nan=False) + "\n")
    keep = {e["file"] for e in entries} | {e["usd"]["file"] for e in entries if "usd" in e}
    for stale in out_dir.iterdir():
        if SHARD_NAME.fullmatch(stale.name) and stale.name not in keep:
            stale.unlink()
    return RecipeResult(out_dir, manifest)


def _count(table, counts: dict) -> None:
    g = np.asarray(table.column("gender").to_numpy(zero_copy_only=False))
    first = np.asarray(table.column("frame_in_identity")) == 0
    for name in counts["gender"]:
        counts["gender"][name] += int(np.count_nonzero(first & (g == name)))  # identities, not rows
    counts["within_bound"] += int(np.count_nonzero(np.asarray(table.column("skin_within_bound"))))


def read_manifest(out_dir: str | Path) -> dict:
    """The manifest of a recipe folder (checks its table kind and schema version)."""
    from ..errors import UnreadableFile
    from ..schema import check_version

    path = Path(out_dir) / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise UnreadableFile("no manifest.json: not a recipe folder (or its write did not finish)", path=path) from None
    except (OSError, ValueError) as exc:
        raise UnreadableFile(f"manifest is unreadable ({exc})", path=path) from None
    if not isinstance(manifest, dict):
        raise UnreadableFile(f"manifest holds a JSON {type(manifest).__name__}, not an object", path=path)
    if manifest.get("table") != TABLE:
        raise UnreadableFile(f"manifest is of table {manifest.get('table')!r}, not {TABLE!r}", path=path)
    check_version(manifest.get("schema_version"), RECIPES_READABLE, "recipe manifest", str(path))
    return manifest


def asset_root(out_dir: str | Path, manifest: dict) -> Path:
    """The folder a recipe folder's path columns are relative to (see the module docstring)."""
    root = Path(manifest["asset_root"])
    return root if root.is_absolute() else Path(out_dir) / root


def resolve_path(out_dir: str | Path, manifest: dict, value: str) -> Path:
    """The file a path-column ``value`` of the recipes in ``out_dir`` names."""
    return asset_root(out_dir, manifest) / value
