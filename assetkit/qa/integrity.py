"""Integrity rules: catalog layers open with a known schema version, every file a catalog
references exists and still has its recorded sha256, the frame store agrees with the pose
catalog, and ``data/`` holds nothing no catalog refers to."""

from __future__ import annotations

from collections.abc import Iterator

from .. import catalog_index, domains
from ..identity import paths as identity_paths
from ..layout import sublayer_paths
from ..poses import paths as poses_paths
from . import paths as qa_paths
from .context import FileRef, QAContext, walk_files
from .findings import CannotCheck, Finding
from .rule import Rule, register

STORE = poses_paths.STORE
# Derived data that no catalog names but that is legitimately there (caches and fits).
KNOWN_DERIVED = (
    poses_paths.CATALOG_INDEX,
    poses_paths.SOURCE_STATS,
    poses_paths.CLASSES + "/",
    qa_paths.DATA + "/",
    identity_paths.DATA + "/",
)


def referenced_files(ctx: QAContext) -> tuple[list[FileRef], list[CannotCheck]]:
    """Every file the catalogs reference (each domain's ``referenced_files``, registry order),
    and a CannotCheck per catalog that cannot be read."""
    cached = ctx.memo.get("referenced_files")
    if cached is not None:
        return cached
    refs: list[FileRef] = []
    problems: list[CannotCheck] = []
    for domain in domains.DOMAINS:
        if domain.referenced_files is None:
            continue
        try:
            catalog = ctx.catalog(domain.name)
        except CannotCheck as exc:
            problems.append(exc)
            continue
        if catalog is not None:
            refs += [FileRef(domain.name, *ref) for ref in domain.referenced_files(ctx.library, catalog)]
    ctx.memo["referenced_files"] = (refs, problems)
    return refs, problems


@register
class LayersRule(Rule):
    id = "integrity.layers"
    description = "the root layer and every domain layer exist, open as USD and carry a known schema version"
    catalog = "library"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        from .. import usd
        from ..errors import AssetkitError

        lib = ctx.library
        layer = None
        try:
            layer = usd.open_layer(lib.root_layer)
        except AssetkitError as exc:  # LibraryError / SchemaVersionError from open_layer
            yield self.failed(exc.message, "library", "catalogs/library.usda")
        if layer is not None:
            expected = sublayer_paths()
            missing = [p for p in expected if p not in list(layer.subLayerPaths)]
            if missing:
                yield self.failed(
                    f"root layer does not sublayer {', '.join(missing)}", "library", "catalogs/library.usda"
                )
        for domain in (d.name for d in domains.with_catalog()):
            rel = f"catalogs/{domain}.usda"
            try:
                dl = usd.open_layer(lib.catalog(domain))
            except AssetkitError as exc:
                yield self.failed(exc.message, domain, rel, catalog=domain)
                continue
            meta = dict(dict(dl.customLayerData).get(usd.NAMESPACE, {}))
            if meta.get("domain") != domain:
                yield self.failed(
                    f"layer says it is the {meta.get('domain')!r} catalog, expected {domain!r}",
                    domain,
                    rel,
                    catalog=domain,
                )


@register
class PresentRule(Rule):
    id = "integrity.present"
    description = "every file a catalog references (maps, meshes, hand/expression arrays, store columns) exists"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        refs, problems = referenced_files(ctx)
        for p in problems:
            yield self.could_not_check(p.reason, file=p.file, catalog=p.file.split("/")[-1].split(".")[0])
        for r in refs:
            if not (ctx.library.root / r.file).is_file():
                yield self.failed("catalogued file is missing", r.asset, r.file, catalog=r.catalog)


@register
class Sha256Rule(Rule):
    id = "integrity.sha256"
    description = "every catalogued file still has the sha256 recorded at ingest (hashed in parallel, cached)"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        refs, _ = referenced_files(ctx)
        hashed = [r for r in refs if r.sha256]
        status = ctx.file_status(hashed)
        for r in hashed:
            if status[r.file] == "changed":
                yield self.failed(
                    f"content changed since ingest: expected {r.sha256}, found {ctx.digest(r.file)}",
                    r.asset,
                    r.file,
                    catalog=r.catalog,
                )
        unhashed: dict[tuple[str, str], list[str]] = {}
        for r in refs:
            if r.sha256 == "":
                unhashed.setdefault((r.catalog, r.asset), []).append(r.file)
        for (catalog, asset), files in sorted(unhashed.items()):
            # one finding per asset (a legacy segment has 7 unhashed columns)
            where = files[0] if len(files) == 1 else files[0].rsplit("/", 1)[0]
            what = "this file" if len(files) == 1 else f"{len(files)} files here"
            yield self.could_not_check(
                f"no sha256 recorded for {what} (written by an older assetkit; re-ingest to record it)",
                asset,
                where,
                catalog=catalog,
            )


@register
class StoreRule(Rule):
    id = "integrity.store"
    description = "frame-store segments the pose catalog uses exist, carry a known schema version and hold its rows"
    catalog = "poses"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        from ..errors import AssetkitError
        from ..poses.store import Segment

        poses = ctx.poses
        if poses is None:
            return
        by_segment: dict[str, list] = {}
        for e in poses.sorted_sequences():
            by_segment.setdefault(e.store.segment, []).append(e)
        for name, entries in sorted(by_segment.items()):
            folder = ctx.library.root / STORE / name
            rel = f"{STORE}/{name}"
            if not folder.is_dir():
                yield self.failed(f"frame-store segment is missing ({len(entries)} sequences use it)", name, rel)
                continue
            try:
                seg = Segment(folder)
            except AssetkitError as exc:
                yield self.failed(exc.message, name, f"{rel}/segment.json")
                continue
            listed = {s["id"]: (int(s["start"]), int(s["count"])) for s in seg.meta.get("sequences", [])}
            for e in entries:
                if e.store.start < 0 or e.store.start + e.store.count > seg.rows:
                    yield self.failed(
                        f"rows {e.store.start}..{e.store.start + e.store.count} lie outside the "
                        f"segment's {seg.rows} rows",
                        e.sequence_id,
                        rel,
                    )
                elif listed.get(e.sequence_id) != (e.store.start, e.store.count):
                    yield self.failed(
                        "the catalog's store range differs from the segment's record of it", e.sequence_id, rel
                    )
                elif e.store.count != e.frame_count:
                    yield self.failed(
                        f"catalog says {e.frame_count} frames, the store holds {e.store.count}", e.sequence_id, rel
                    )


@register
class StatsTableRule(Rule):
    id = "integrity.tables"
    description = "the texture stats table carries a known schema version and one row per catalogued texture set"
    catalog = "textures"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        import pyarrow.parquet as pq

        from ..errors import AssetkitError
        from ..schema import check_version, table_readable
        from ..tables import read_metadata

        catalog = ctx.textures
        if catalog is None or not catalog.entries:
            return
        rel = catalog.stats_table
        if not rel:
            yield self.failed("the texture catalog names no stats table", "stats-table", "catalogs/textures.usda")
            return
        path = ctx.library.root / rel
        if not path.is_file():
            return  # integrity.present reports it
        try:
            meta = read_metadata(path)
            check_version(
                meta.get("schema_version"),
                table_readable("textures"),
                "texture stats table",
                str(path),
            )
            ids = set(pq.read_table(str(path), columns=["texture_id"]).column("texture_id").to_pylist())
        except AssetkitError as exc:
            yield self.failed(exc.message, "stats-table", rel)
            return
        missing, extra = sorted(set(catalog.entries) - ids), sorted(ids - set(catalog.entries))
        if missing or extra:
            yield self.failed(
                f"stats table disagrees with the catalog: {len(missing)} sets missing "
                f"{missing[:3]}, {len(extra)} extra {extra[:3]}",
                "stats-table",
                rel,
            )


@register
class OrphansRule(Rule):
    id = "integrity.orphans"
    description = "no derived data in data/ that no catalog refers to (dead segments, stale maps, temp files)"
    severity = "warning"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        refs, problems = referenced_files(ctx)
        if problems:
            raise CannotCheck("a catalog cannot be read, so what is unreferenced is unknown")
        known = {r.file for r in refs}
        dead_segments: set[str] = set()
        for domain in (d.name for d in domains.with_catalog()):
            data = ctx.library.domain_data(domain).relative_to(ctx.library.root).as_posix()
            entries_index = f"{data}/{catalog_index.INDEX_NAME}"  # a reader's index of the layer
            for rel in walk_files(ctx.library.root, data):
                if rel in known or rel == entries_index or rel.startswith(KNOWN_DERIVED):
                    continue
                if rel.startswith(STORE + "/"):
                    seg = rel.split("/")[3]
                    if seg not in dead_segments:
                        dead_segments.add(seg)
                        yield self.failed(
                            "frame-store segment no catalogued sequence uses", seg, f"{STORE}/{seg}", catalog="poses"
                        )
                    continue
                what = "temp file of a killed writer" if "/.tmp-" in rel else "file no catalog refers to"
                yield self.failed(what, "", rel, catalog=domain)
