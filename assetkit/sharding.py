"""Tables written as K shards plus ``manifest.json`` — all at once, or one shard at a time.

Shared by ``assetkit sample`` (render recipes, :mod:`assetkit.recipes.shards`) and ``assetkit
sample-poses --shards`` (:mod:`assetkit.poses.shards`). A run writes its shards (each to a temp
file, renamed) and then ``manifest.json``, the commit point: a folder with a manifest is
complete. A run with a shard index writes one shard and its part of the manifest,
``shard-I-of-K.manifest.json`` (the manifest as a single run writes it, listing that shard
alone, with that shard's counts); once every part is there, :func:`merge_manifest` checks them
against each other and writes the manifest a single run writes, byte for byte.

Each table kind says how it plans rows into shards and sums its counts
(:class:`ShardedTable`); a part's ``table`` key picks the kind.
"""

from __future__ import annotations

import importlib
import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .atomic import atomic_write_text
from .errors import BadArgument, BadManifest
from .hashing import sha256_file

SHARD_NAME = re.compile(r"shard-\d+-of-\d+\.(parquet|usdc)")  # only files the shard writers write
PART_SUFFIX = ".manifest.json"  # one shard's part of the manifest (--shard-index)
PART_NAME = re.compile(r"shard-\d+-of-\d+\.manifest\.json")
MANIFEST = "manifest.json"
# table kind -> module whose SHARDED describes it (imported when a folder of that kind is merged)
KINDS = {"recipes": "assetkit.recipes.shards", "poses": "assetkit.poses.shards"}


@dataclass
class ShardsResult:
    """What a sharded write (or a manifest merge) produced: the folder and the manifest (or one
    shard's part of it). Each table kind names its own subclass."""

    out_dir: Path
    manifest: dict

    def to_dict(self) -> dict:
        return {"out_dir": str(self.out_dir), "manifest": self.manifest}


def shard_name(k: int, shards: int) -> str:
    """``shard-0000k-of-0000K`` (five digits at least, so names sort in shard order)."""
    width = max(5, len(str(shards)))
    return f"shard-{k:0{width}d}-of-{shards:0{width}d}"


def check_shard_index(shard_index: int | None, shards: int) -> None:
    """``--shard-index`` in ``0..shards-1`` (None: every shard)."""
    if shard_index is not None and not 0 <= shard_index < shards:
        raise BadArgument(f"--shard-index must be in 0..{shards - 1} (--shards {shards}), got {shard_index}")


def dumps_manifest(manifest: dict) -> str:
    """A manifest as written: keys sorted, one per line, strict JSON."""
    return json.dumps(manifest, sort_keys=True, indent=1, allow_nan=False) + "\n"


def read_manifest_json(path: Path, table: str, readable: frozenset[int], what: str) -> dict:
    """A manifest (or a shard's part of one) of table kind ``table``, its schema version checked
    against ``readable``; ``what`` names the folder kind in messages ("recipe", "pose-shard")."""
    from .errors import UnreadableFile
    from .schema import check_version

    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise UnreadableFile(
            f"no manifest.json: not a {what} folder (or its write did not finish)", path=path
        ) from None
    except (OSError, ValueError) as exc:
        raise UnreadableFile(f"manifest is unreadable ({exc})", path=path) from None
    if not isinstance(manifest, dict):
        raise UnreadableFile(f"manifest holds a JSON {type(manifest).__name__}, not an object", path=path)
    if manifest.get("table") != table:
        raise UnreadableFile(f"manifest is of table {manifest.get('table')!r}, not {table!r}", path=path)
    check_version(manifest.get("schema_version"), readable, f"{what} manifest", str(path))
    return manifest


def write_part(out_dir: Path, shard_index: int, shards: int, manifest: dict) -> Path:
    """Write one shard's part of the manifest (``shard-I-of-K.manifest.json``)."""
    path = out_dir / f"{shard_name(shard_index, shards)}{PART_SUFFIX}"
    atomic_write_text(path, dumps_manifest(manifest))
    return path


def commit_manifest(out_dir: Path, manifest: dict) -> None:
    """Write ``manifest.json`` (the commit point), then remove shard files and shard manifests
    of earlier runs that it does not list."""
    entries = manifest["shards"]
    atomic_write_text(out_dir / MANIFEST, dumps_manifest(manifest))
    keep = {e["file"] for e in entries} | {e["usd"]["file"] for e in entries if "usd" in e}
    for stale in out_dir.iterdir():
        if (SHARD_NAME.fullmatch(stale.name) and stale.name not in keep) or PART_NAME.fullmatch(stale.name):
            stale.unlink()


@dataclass(frozen=True)
class ShardedTable:
    """How one table kind shards: ``read`` a (part) manifest, checking its kind and version;
    ``plans(manifest)`` the ``[start, stop)`` rows of every shard; ``zero_counts(manifest)``
    and ``add_counts(total, part)`` to sum the parts' counts; ``writer`` the command that
    writes parts (for messages); ``result`` the :class:`ShardsResult` subclass a merge returns."""

    table: str
    read: Callable[[Path], dict]
    plans: Callable[[dict], list[tuple[int, int]]]
    zero_counts: Callable[[dict], dict]
    add_counts: Callable[[dict, dict], None]
    writer: str
    result: type[ShardsResult]


def _parts(out_dir: Path) -> list[Path]:
    parts = sorted(p for p in out_dir.iterdir() if PART_NAME.fullmatch(p.name)) if out_dir.is_dir() else []
    if not parts:
        raise BadManifest(
            f"no shard manifests (*{PART_SUFFIX}) to merge; run `assetkit sample --shard-index` "
            "or `assetkit sample-poses --shard-index`",
            path=out_dir,
        )
    return parts


def _check_part(path: Path, manifest: dict) -> None:
    """A shard manifest lists one shard: its file (a plain name in the folder), sha256, rows
    ``[start, stop)`` and a counts object; raises :class:`~assetkit.errors.BadManifest` naming
    the field that is missing or mistyped (a hand-edited or truncated part must not traceback)."""
    shards = manifest.get("shards")
    if not isinstance(shards, list) or len(shards) != 1 or not isinstance(shards[0], dict):
        raise BadManifest("a shard manifest lists exactly one shard", path=path)
    entry = shards[0]
    name = entry.get("file")
    if not isinstance(name, str) or not name or Path(name).name != name or name in (".", ".."):
        raise BadManifest(f"shard entry's file must be a plain file name, got {name!r}", path=path)
    if not isinstance(entry.get("sha256"), str):
        raise BadManifest("shard entry lacks its sha256", path=path)
    rows = entry.get("rows")
    if not (isinstance(rows, list) and len(rows) == 2 and all(type(r) is int for r in rows)):
        raise BadManifest(f"shard entry's rows must be [start, stop], got {rows!r}", path=path)
    if not isinstance(manifest.get("counts"), dict):
        raise BadManifest("shard manifest lacks its counts", path=path)


def merge_parts(out_dir: Path, kind: ShardedTable) -> dict:
    """Assemble and commit ``manifest.json`` of ``out_dir`` from its shard manifests.

    Every shard 0..K-1 must be there exactly once, written from the same library, parameters
    and assetkit version, its file present with the recorded hash; raises
    :class:`~assetkit.errors.BadManifest` naming what is missing or disagrees."""
    loaded = []
    for p in _parts(out_dir):
        m = kind.read(p)
        _check_part(p, m)
        loaded.append((p, m))
    first_path, first = loaded[0]
    same = {k: v for k, v in first.items() if k not in ("shards", "counts")}
    try:
        plans = kind.plans(first)
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise BadManifest(f"shard manifest lacks or mistypes the field {exc}", path=first_path) from None
    plan_index = {rows: k for k, rows in enumerate(plans)}
    by_index: dict[int, tuple[Path, dict]] = {}
    for p, m in loaded:
        diff = sorted(k for k in set(same) | set(m) if k not in ("shards", "counts") and m.get(k) != same.get(k))
        if diff:
            raise BadManifest(f"shard manifest disagrees with {first_path.name} on {', '.join(diff)}", path=p)
        index = plan_index.get(tuple(m["shards"][0].get("rows") or ()))
        if index is None:
            rows = m["shards"][0].get("rows")
            raise BadManifest(f"shard rows {rows} are not one of the {len(plans)} planned", path=p)
        if index in by_index:
            raise BadManifest(f"shard {index} is there twice ({by_index[index][0].name})", path=p)
        by_index[index] = (p, m)
    missing = [k for k in range(len(plans)) if k not in by_index]
    if missing:
        raise BadManifest(f"shards {missing} of {len(plans)} are not written yet (`{kind.writer}`)", path=out_dir)
    try:
        counts = kind.zero_counts(first)
    except (KeyError, TypeError, ValueError) as exc:
        raise BadManifest(f"shard manifest's counts lack or mistype {exc}", path=first_path) from None
    entries = []
    for k in range(len(plans)):
        p, m = by_index[k]
        entry = m["shards"][0]
        if not (out_dir / entry["file"]).is_file() or sha256_file(out_dir / entry["file"]) != entry["sha256"]:
            raise BadManifest(f"shard file {entry['file']} is missing or differs from its manifest", path=p)
        try:
            kind.add_counts(counts, m["counts"])
        except (KeyError, TypeError, ValueError) as exc:
            raise BadManifest(f"shard manifest's counts lack or mistype {exc}", path=p) from None
        entries.append(entry)
    manifest = {**same, "counts": counts, "shards": entries}
    commit_manifest(out_dir, manifest)
    return manifest


def merge_manifest(out_dir: str | Path) -> ShardsResult:
    """Merge the shard manifests of ``out_dir``, whichever command wrote them (a part's
    ``table`` picks the kind); returns that kind's result (``RecipeResult``,
    ``PoseShardsResult``), the manifest's ``table`` naming it."""
    from .errors import UnreadableFile

    out_dir = Path(out_dir)
    first = _parts(out_dir)[0]
    try:
        table = json.loads(first.read_text()).get("table")
    except (OSError, ValueError, AttributeError) as exc:
        raise UnreadableFile(f"shard manifest is unreadable ({exc})", path=first) from None
    if table not in KINDS:
        raise BadManifest(f"shard manifest of table {table!r}; merged are {', '.join(sorted(KINDS))}", path=first)
    kind: ShardedTable = importlib.import_module(KINDS[table]).SHARDED
    return kind.result(out_dir, merge_parts(out_dir, kind))
