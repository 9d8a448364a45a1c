"""Schema versions of every on-disk format assetkit writes, one per format, all here.

A reader accepts the versions listed in ``*_READABLE``; a file without a version is treated
as unreadable (it was not written by assetkit) rather than guessed at. Caches (the pose
catalog index, QA's hash, validation and check-result caches) are rebuilt, not refused, when their version
differs: they hold nothing that cannot be recomputed. Bump a version when the meaning of what
is written changes; ``tests/test_schema.py`` checks no module keeps a version of its own.
"""

from __future__ import annotations

from .errors import SchemaVersionError

# Catalog layers (catalogs/*.usda): customLayerData["assetkit"]["schemaVersion"].
# 2: every domain root under the one default prim, /Library/<Domain> (1: /<Domain> beside /Library;
# refused by readers, migrated in place by the next ingest: assetkit.usd.migrate_catalog_layer).
# environments.usda (DomeLights) and hair.usda (payloads) were introduced at version 2.
CATALOG_SCHEMA_VERSION = 2
CATALOG_READABLE = frozenset({2})
# Catalog schema 1 put each domain's root at the top of its layer (/Poses beside /Library);
# migrated in place by the next ingest (assetkit.usd.migrate_catalog_layer).
CATALOG_MIGRATABLE_VERSION = 1

# Frame store segments (data/poses/store/seg-*/segment.json).
STORE_SCHEMA_VERSION = 1
STORE_READABLE = frozenset({1})

# Pose classes (data/poses/classes/meta.json "schema_version"). 2: T-pose components chosen by
# their distance from the rest pose (1 had one T-pose class, the zero pose's); 1 is refitted.
POSE_CLASSES_SCHEMA_VERSION = 2
POSE_CLASSES_READABLE = frozenset({2})

# Identity fits (data/identity/*.npz): the "meta" member's JSON "schema_version".
IDENTITY_FIT_SCHEMA_VERSION = 1
IDENTITY_FIT_READABLE = frozenset({1})

# Cache: JSON index of the asset entries of a domain's catalog layer (data/<domain>/catalog-entries.json
# "version"), keyed by the layer's sha256 (assetkit.catalog_index).
CATALOG_INDEX_VERSION = 1

# Cache: JSON index of poses.usda (data/poses/catalog-index.json "version"), keyed by its sha256.
POSE_CATALOG_INDEX_VERSION = 1

# Cache: stat of each ingested pose source (data/poses/source-stats.json "version"), so a no-op
# re-ingest skips unchanged files without reading them (assetkit.poses.source_stats).
POSE_SOURCE_STATS_VERSION = 1

# Texture statistics: part of each texture set's content key, so a bump re-measures every set.
TEXTURE_STATS_VERSION = 1

# QA report (assetkit qa --json / the JSON file): "schema_version".
QA_REPORT_SCHEMA_VERSION = 1

# Caches of QA in data/qa/: file hashes (hash-cache.json) and USD validation results
# (usd-cache.json), "version".
QA_HASH_CACHE_VERSION = 2  # 2: entries carry ctime, inode and device (assetkit.file_stat)
QA_USD_CACHE_VERSION = 1
# Cache of QA check results (data/qa/check-cache.json "version"): the findings of each expensive
# content check, keyed by the sha256 of everything it reads, its parameters and its version here.
QA_CHECK_CACHE_VERSION = 1
# Version of what each cached check computes (part of every key it caches under): bump one when
# the check's logic changes in a way its parameters do not show, and its results are recomputed.
QA_CHECK_VERSIONS: dict[str, int] = {
    "textures.maps": 1,  # ingest's map checks of one stored texture set (assetkit.textures.checks)
    "environments.maps": 1,  # every texel of one stored environment map checked and measured
    "poses.store-scan": 1,  # NaN/Inf and joint-limit counts of one frame-store segment's sequences
    "clothing.checks": 1,  # ingest's map checks (garments) or mesh checks (accessories) of one asset
    "usd.opens": 1,  # whether one catalog layer opens as USD (before its validators' findings are reported)
}

# Render bundles (assetkit bundle): bundle.json "schema_version" (layout in docs/bundles.md).
BUNDLE_SCHEMA_VERSION = 1
BUNDLE_READABLE = frozenset({1})

# Sampling tables: Parquet key-value metadata "assetkit" -> JSON with "schema_version".
# Recipes 3, texture samples 2 and poses 3: absent values are null (were "" / []).
TABLE_SCHEMA_VERSIONS: dict[str, int] = {
    # 2: is_tpose = tpose_prob >= 0.5 over all T-pose components; metadata tpose_classes.
    # 3: absent values are null (expression_id / expression without an expression library; were "" / []).
    "poses": 3,
    "clothing": 1,  # outfit samples (assetkit sample-clothing)
    "identities": 1,
    # render-recipe shards and manifest.json (assetkit sample); 2: path columns (tables.path_field)
    # for every file a renderer needs, relative to the manifest's asset_root, and the environment,
    # camera and hair columns (env_*, camera_*, image_*, ground_plane, hair_*; parameters.scene);
    # 3: absent values null
    "recipes": 3,
    "textures": 1,  # texture_stats (data/textures/stats-*.parquet)
    "texture_samples": 2,  # assetkit sample-textures
}
# Versions readers accept, per kind: pose tables 1..3 hold the same pose columns (2 changed
# is_tpose and the metadata, 3 writes absent values as null, not "" / []), so their rows are read
# alike (export-pose, preview); likewise texture samples 1..2.
TABLE_READABLE: dict[str, frozenset[int]] = {
    **{kind: frozenset({version}) for kind, version in TABLE_SCHEMA_VERSIONS.items()},
    "poses": frozenset({1, 2, 3}),
    "recipes": frozenset({1, 2, 3}),
    "texture_samples": frozenset({1, 2}),
}
# Recipe folders readers accept: 1 (no path columns) still gives its rows (export-pose); bundles
# need the path columns of 2 and later (assetkit.recipes.bundle refuses 1, saying to sample again).
RECIPES_READABLE = TABLE_READABLE["recipes"]
RECIPES_WITH_PATHS = 2  # the first recipes version with path columns


def table_readable(kind: str) -> frozenset[int]:
    """The schema versions of sampling table ``kind`` this assetkit reads."""
    return TABLE_READABLE.get(kind, frozenset({TABLE_SCHEMA_VERSIONS[kind]}))


def check_version(found: object, readable: frozenset[int], what: str, path: str | None = None) -> int:
    """Return ``found`` as an int if this assetkit reads it, else raise :class:`SchemaVersionError`."""
    if found is None:
        raise SchemaVersionError(
            f"{what} carries no assetkit schema version; it was not written by assetkit", path=path
        )
    try:
        version = int(found)  # type: ignore[call-overload]  # any object: int() raises for what it cannot take
    except (TypeError, ValueError):
        raise SchemaVersionError(f"{what} has a malformed schema version {found!r}", path=path) from None
    if version not in readable:
        raise SchemaVersionError(
            f"{what} has schema version {version}; this assetkit reads {sorted(readable)}. "
            "Upgrade assetkit or re-ingest the library.",
            path=path,
        )
    return version
