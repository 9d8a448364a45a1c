"""Render bundles: a recipe folder plus exactly the library files its rows reference, in one
self-contained folder that opens anywhere (see docs/bundles.md for the layout a renderer reads).

::

    BUNDLE/
      bundle.json                 format, schema_version, library_content_hash, files: {rel: {sha256, bytes}}
      catalogs/library.usda       the library's root layer; sublayers the pruned domain layers:
      catalogs/<domain>.usda      only the asset prims the recipes reference, under /Library/<Domain>
      data/...                    the referenced files, at their library paths
      recipes/manifest.json       the recipe manifest; asset_root ".." (= BUNDLE)
      recipes/shard-*.parquet     unchanged: path columns are relative to the asset root
      recipes/shard-*.usdc        the rows' USD; references go through recipes/assets.usda
      recipes/assets.usda         sublayers ../catalogs/library.usda

The bundle is laid out like a library, so a path column's value (relative to the library root)
is the same relative to the bundle root, and the shards' Parquet and USD bytes are the
originals (hard-linked when on one filesystem); only ``manifest.json``'s ``asset_root``, the
pruned catalogs and ``assets.usda`` are written anew. Everything inside is relative, so the
folder can be moved or copied to another machine.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .. import catalog_index, domains, usd
from ..atomic import TEMP_PREFIX, atomic_write_text
from ..errors import BadArgument, LibraryError, SchemaVersionError, UnreadableFile
from ..hashing import sha256_file
from ..library import Library
from ..progress import NULL_PROGRESS, ProgressSink
from ..schema import BUNDLE_READABLE, BUNDLE_SCHEMA_VERSION, RECIPES_WITH_PATHS, check_version
from ..tables import path_columns
from ..version import __version__
from .shards import MANIFEST, asset_root, read_manifest
from .usd_shard import ASSETS_LAYER, AssetPrims, write_assets_layer, write_usd_shard

BUNDLE_FILE = "bundle.json"
FORMAT = "assetkit-bundle"
RECIPES = "recipes"


@dataclass
class BundleResult:
    """What :func:`make_bundle` wrote: ``files`` gathered from the library (count, bytes),
    ``linked`` of them hard-linked rather than copied, ``usd_written`` shards whose USD had to
    be authored (the recipe folder had none)."""

    bundle: Path
    rows: int
    shards: int
    library_files: int
    library_bytes: int
    linked: int
    usd_written: int
    manifest: dict = field(repr=False)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["bundle"] = str(self.bundle)
        del d["manifest"]
        return d


def make_bundle(
    recipes_dir: str | Path,
    out: str | Path,
    *,
    library: Library | None = None,
    link: bool = True,
    progress: ProgressSink = NULL_PROGRESS,
) -> BundleResult:
    """Gather the recipes in ``recipes_dir`` and the library files they reference into ``out``.

    ``library``: the library the recipes were sampled from (default: the manifest's
    ``asset_root``); its content hash must equal the recipes' ``library_content_hash``.
    ``link``: hard-link files when ``out`` is on the library's filesystem (copy otherwise, or
    always with ``link=False``). ``out`` must not exist or be an empty folder; the bundle is
    built in a temporary sibling and renamed into place, so a killed run leaves no half bundle.
    """
    recipes_dir, out = Path(recipes_dir), Path(out)
    manifest = read_manifest(recipes_dir)
    if manifest["schema_version"] < RECIPES_WITH_PATHS:
        raise SchemaVersionError(
            f"recipes of schema version {manifest['schema_version']} have no path columns; bundling needs "
            f"{RECIPES_WITH_PATHS} or later: sample them again with this assetkit (same seed and arguments)",
            path=recipes_dir / MANIFEST,
        )
    lib = library or Library(asset_root(recipes_dir, manifest))
    lib.require()
    if lib.content_hash() != manifest["library_content_hash"]:
        raise LibraryError(
            f"library content hash {lib.content_hash()} differs from the recipes' "
            f"{manifest['library_content_hash']}: the library changed after sampling; sample the recipes again",
            path=lib.root,
        )
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise BadArgument("--out must be a new or empty folder (the bundle is written there)", path=out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f"{TEMP_PREFIX}bundle-{out.name}-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    try:
        result = _build(recipes_dir, manifest, lib, tmp, link, progress)
        if out.exists():
            out.rmdir()
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    result.bundle = out
    return result


def _build(recipes_dir: Path, manifest: dict, lib: Library, tmp: Path, link: bool, progress) -> BundleResult:
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    (tmp / RECIPES).mkdir(parents=True)
    files: dict[str, dict] = {}
    linked = 0

    def place(src: Path, rel: str, expected: str | None = None) -> None:
        nonlocal linked
        dst = tmp / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        if not src.is_file():
            raise UnreadableFile("a file the recipes reference is missing", path=src)
        if link:
            try:
                os.link(src, dst)
                linked += 1
            except OSError:  # another filesystem, or links not allowed: copy
                shutil.copy2(src, dst)
        else:
            shutil.copy2(src, dst)
        digest = sha256_file(dst)
        if expected is not None and digest != expected:
            raise UnreadableFile(f"file does not match the recipe manifest's sha256 ({expected})", path=src)
        files[rel] = {"sha256": digest, "bytes": dst.stat().st_size}

    prims = AssetPrims(lib)
    wanted: set[str] = set()
    referenced: set[str] = set()
    shards = manifest["shards"]
    with progress.task("bundle shards", total=len(shards), unit="shards") as task:
        for s in shards:
            src = recipes_dir / s["file"]
            place(src, f"{RECIPES}/{s['file']}", s["sha256"])
            schema = pq.read_schema(tmp / RECIPES / s["file"])
            paths = path_columns(schema)
            # only the columns naming files or assets: a shard's pose values are most of its bytes
            ids = [c for c in (*prims.columns, "env_id") if c in schema.names]
            table = pq.read_table(tmp / RECIPES / s["file"], columns=[*paths, *ids])
            for col in paths:
                wanted.update(v for v in pc.unique(table.column(col)).to_pylist() if v)
            referenced |= prims.referenced(table)
            task.advance()
    # Catalogs pruned to what the rows reference; files their asset paths name are gathered too
    # (a material's textures, a payload and its textures), so a domain's USD resolves whether or
    # not the domain listed the file in a path column.
    (tmp / "catalogs").mkdir()
    for domain in domains.with_catalog():
        assert domain.prim is not None
        path = lib.catalog(domain.name)
        if not path.is_file():
            continue
        layer = _pruned(usd.open_layer(path), domain.prim, referenced)
        usd.save_layer(layer, tmp / "catalogs" / path.name)
        wanted |= _asset_files(tmp / "catalogs" / path.name, lib)
    root = usd.open_layer(lib.root_layer)
    usd.save_layer(root, tmp / "catalogs" / lib.root_layer.name)
    for rel in sorted(wanted):
        place(lib.root / rel, rel)
    library_files = len(wanted)
    library_bytes = sum(files[r]["bytes"] for r in wanted)
    for name in sorted(os.listdir(tmp / "catalogs")):
        rel = f"catalogs/{name}"
        files[rel] = {"sha256": sha256_file(tmp / rel), "bytes": (tmp / rel).stat().st_size}
    # USD of the shards: the recipe folder's own when it has them (their bytes do not depend on
    # where the library is), else authored now; references go through the bundle's assets.usda.
    bundle_lib = Library(tmp)
    write_assets_layer(bundle_lib, tmp / RECIPES)
    usd_written = 0
    new_shards = []
    with progress.task("shard USD", total=len(shards), unit="shards") as task:
        for s in shards:
            s = dict(s)
            name = s.get("usd", {}).get("file") or Path(s["file"]).with_suffix(".usdc").name
            src = recipes_dir / name
            if "usd" in s and src.is_file() and (recipes_dir / ASSETS_LAYER).is_file():
                place(src, f"{RECIPES}/{name}", s["usd"]["sha256"])
            else:
                write_usd_shard(bundle_lib, tmp / RECIPES / s["file"], tmp / RECIPES / name, prims)
                files[f"{RECIPES}/{name}"] = {
                    "sha256": sha256_file(tmp / RECIPES / name),
                    "bytes": (tmp / RECIPES / name).stat().st_size,
                }
                s["usd"] = {"file": name, "sha256": files[f"{RECIPES}/{name}"]["sha256"]}
                usd_written += 1
            new_shards.append(s)
            task.advance()
    rel = f"{RECIPES}/{ASSETS_LAYER}"
    files[rel] = {"sha256": sha256_file(tmp / rel), "bytes": (tmp / rel).stat().st_size}
    new_manifest = {**manifest, "asset_root": "..", "shards": new_shards, "bundled_from": str(recipes_dir.absolute())}
    text = json.dumps(new_manifest, sort_keys=True, indent=1, allow_nan=False) + "\n"
    atomic_write_text(tmp / RECIPES / MANIFEST, text)
    files[f"{RECIPES}/{MANIFEST}"] = {"sha256": sha256_file(tmp / RECIPES / MANIFEST), "bytes": len(text.encode())}
    bundle = {
        "format": FORMAT,
        "schema_version": BUNDLE_SCHEMA_VERSION,
        "assetkit_version": __version__,
        "library_content_hash": manifest["library_content_hash"],
        "source_library": str(lib.root.absolute()),
        "recipes": RECIPES,
        "rows": manifest["rows"],
        "files": dict(sorted(files.items())),
    }
    atomic_write_text(tmp / BUNDLE_FILE, json.dumps(bundle, sort_keys=True, indent=1) + "\n")
    return BundleResult(
        tmp, manifest["rows"], len(shards), library_files, library_bytes, linked, usd_written, new_manifest
    )


def _pruned(layer, prim: str, keep: set[str]):
    """``layer`` (a domain catalog) with only the prims in ``keep`` (and their subtrees and
    ancestors) under its domain root ``/Library/<prim>``; the domain root itself stays."""
    from pxr import Sdf

    keep_paths = [Sdf.Path(p) for p in keep]
    root = usd.domain_root(layer, prim)
    if root is None:
        return layer

    def visit(spec) -> None:
        for child in list(spec.nameChildren):
            if any(k == child.path for k in keep_paths):
                continue  # kept whole
            if any(k.HasPrefix(child.path) for k in keep_paths):
                visit(child)
            else:
                del spec.nameChildren[child.name]

    visit(root)
    return layer


def _asset_files(layer_path: Path, lib: Library) -> set[str]:
    """Library-relative paths of the files the asset-valued attributes and payloads of a
    (pruned) catalog layer name, recursively through the USD files among them (payloads)."""
    from pxr import Sdf

    out: set[str] = set()
    pending = [(layer_path, lib.catalogs_dir)]  # (layer to scan, folder its paths are relative to)
    seen: set[Path] = set()
    while pending:
        path, anchor = pending.pop()
        layer = Sdf.Layer.OpenAsAnonymous(str(path))
        found: list[str] = []

        def collect(spec_path, found=found, layer=layer) -> None:
            spec = layer.GetObjectAtPath(spec_path)
            if isinstance(spec, Sdf.AttributeSpec) and spec.typeName == Sdf.ValueTypeNames.Asset:
                value = spec.default
                if value is not None and value.path:
                    found.append(value.path)
            elif isinstance(spec, Sdf.PrimSpec):
                for item in (
                    *spec.payloadList.GetAddedOrExplicitItems(),
                    *spec.referenceList.GetAddedOrExplicitItems(),
                ):
                    if item.assetPath:
                        found.append(item.assetPath)

        layer.Traverse(Sdf.Path.absoluteRootPath, collect)
        for ref in found:
            target = (anchor / ref).resolve()
            try:
                rel = target.relative_to(lib.root.resolve()).as_posix()
            except ValueError:
                raise LibraryError(f"catalog names a file outside the library: {ref}", path=path) from None
            if rel.startswith("catalogs/"):
                continue  # the catalogs are written into the bundle on their own
            out.add(rel)
            if target.suffix in (".usd", ".usda", ".usdc") and target not in seen:
                seen.add(target)
                pending.append((target, target.parent))
    return out


@dataclass
class VerifyResult:
    """:func:`verify_bundle`'s findings: files listed in ``bundle.json`` that are ``missing`` or
    ``modified`` (sha256 or size differs), files present but not listed (``unlisted``, not a
    failure), and how many were checked."""

    bundle: Path
    checked: int
    missing: list[str] = field(default_factory=list)
    modified: list[str] = field(default_factory=list)
    unlisted: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.missing and not self.modified

    def to_dict(self) -> dict:
        return {**asdict(self), "bundle": str(self.bundle), "ok": self.ok}


def read_bundle(bundle: str | Path) -> dict:
    """The ``bundle.json`` of a bundle folder (checks its format and schema version)."""
    path = Path(bundle) / BUNDLE_FILE
    try:
        obj = json.loads(path.read_text())
    except FileNotFoundError:
        raise UnreadableFile(
            "no bundle.json: not an assetkit bundle (or its write did not finish)", path=path
        ) from None
    except (OSError, ValueError) as exc:
        raise UnreadableFile(f"bundle.json is unreadable ({exc})", path=path) from None
    if not isinstance(obj, dict) or obj.get("format") != FORMAT or not isinstance(obj.get("files"), dict):
        raise UnreadableFile(f"bundle.json is not an {FORMAT} manifest", path=path)
    check_version(obj.get("schema_version"), BUNDLE_READABLE, "bundle", str(path))
    return obj


def _reader_cache(rel: str) -> bool:
    """Whether ``rel`` is an index a reader writes beside a catalog it read (the bundle's own
    content is unchanged by it): ``data/<domain>/catalog-entries.json``, the poses'
    ``catalog-index.json``."""
    from ..poses.paths import CATALOG_INDEX

    parts = rel.split("/")
    return rel == CATALOG_INDEX or (len(parts) == 3 and parts[0] == "data" and parts[2] == catalog_index.INDEX_NAME)


def verify_bundle(bundle: str | Path, progress: ProgressSink = NULL_PROGRESS) -> VerifyResult:
    """Recheck every file ``bundle.json`` lists: present, same size, same sha256."""
    bundle = Path(bundle)
    listed = read_bundle(bundle)["files"]
    result = VerifyResult(bundle, len(listed))
    with progress.task("verify", total=len(listed), unit="files") as task:
        for rel, want in sorted(listed.items()):
            path = bundle / rel
            if not path.is_file():
                result.missing.append(rel)
            elif path.stat().st_size != want.get("bytes") or sha256_file(path) != want.get("sha256"):
                result.modified.append(rel)
            task.advance()
    for dirpath, _, names in os.walk(bundle):
        for name in names:
            rel = (Path(dirpath) / name).relative_to(bundle).as_posix()
            if rel != BUNDLE_FILE and rel not in listed and not _reader_cache(rel):
                result.unlisted.append(rel)
    result.unlisted.sort()
    return result
