"""Schema versions of every on-disk format assetkit writes.

A reader accepts the versions listed in ``*_READABLE``; a file without a version is treated
as unreadable (it was not written by assetkit) rather than guessed at.
"""

from __future__ import annotations

from .errors import SchemaVersionError

# Catalog layers (catalogs/*.usda): customLayerData["assetkit"]["schemaVersion"].
# 2: every domain root under the one default prim, /Library/<Domain> (1: /<Domain> beside /Library;
# refused by readers, migrated in place by the next ingest: assetkit.usd.migrate_catalog_layer).
# environments.usda (DomeLights) and hair.usda (payloads) were introduced at version 2.
CATALOG_SCHEMA_VERSION = 2
CATALOG_READABLE = frozenset({2})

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

# Render bundles (assetkit bundle): bundle.json "schema_version" (layout in docs/bundles.md).
BUNDLE_SCHEMA_VERSION = 1
BUNDLE_READABLE = frozenset({1})

# Sampling tables: Parquet key-value metadata "assetkit" -> JSON with "schema_version".
TABLE_SCHEMA_VERSIONS: dict[str, int] = {
    "poses": 2,  # 2: is_tpose = tpose_prob >= 0.5 over all T-pose components; metadata tpose_classes
    "clothing": 1,  # outfit samples (assetkit sample-clothing)
    "identities": 1,
    # render-recipe shards and manifest.json (assetkit sample); 2: path columns (tables.path_field)
    # for every file a renderer needs, relative to the manifest's asset_root, and the environment,
    # camera and hair columns (env_*, camera_*, image_*, ground_plane, hair_*; parameters.scene)
    "recipes": 2,
    "textures": 1,  # texture_stats (data/textures/stats-*.parquet) and texture_samples tables
}
# Recipe folders readers accept: 1 (no path columns) still gives its rows (export-pose); bundles
# need the path columns of 2 (assetkit.recipes.bundle refuses 1, saying to sample again).
RECIPES_READABLE = frozenset({1, 2})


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
