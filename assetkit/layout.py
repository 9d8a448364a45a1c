"""Creating a library's layout: the folders, every domain's (empty) layer and the root layer.

Above the registry (it needs the list of domains), below the orchestrators that write.
"""

from __future__ import annotations

from . import domains
from .atomic import remove_stale_temps
from .library import Library
from .staging import sweep_staging


def ensure_layout(library: Library) -> None:
    """Create the folders and any missing catalog layer (empty), and migrate layers of an older
    catalog schema in place (see :func:`assetkit.usd.migrate_catalog_layer`). Call under the
    write lock.

    The root layer sublayers every registered domain's layer; a root layer written by an
    assetkit that knew fewer domains gets the new ones added (in registry order).
    """
    from . import usd

    library.catalogs_dir.mkdir(parents=True, exist_ok=True)
    library.data_dir.mkdir(parents=True, exist_ok=True)
    remove_stale_temps(library.catalogs_dir)
    sweep_staging(library)  # what the workers of a killed cluster ingest staged
    for domain in domains.with_catalog():
        assert domain.prim is not None
        path = library.catalog(domain.name)
        if not path.exists():
            layer, _ = usd.new_domain_layer(domain.name, domain.prim)
            usd.save_layer(layer, path)
        else:
            usd.migrate_catalog_layer(path, domain.prim)
    wanted = sublayer_paths()
    if not library.root_layer.exists():
        layer, _ = usd.new_layer("library", usd.LIBRARY_PRIM)
        layer.subLayerPaths = wanted
        usd.save_layer(layer, library.root_layer)
        return
    # last: a library whose root layer is current has every domain layer current
    usd.migrate_catalog_layer(library.root_layer, None)
    layer = usd.open_layer(library.root_layer)
    have = list(layer.subLayerPaths)
    missing = [p for p in wanted if p not in have]
    if missing:
        layer.subLayerPaths = have + missing
        usd.save_layer(layer, library.root_layer)


def sublayer_paths() -> list[str]:
    """What the root layer sublayers: ``./<domain>.usda`` for every domain with a catalog."""
    return [f"./{d.layer_name}" for d in domains.with_catalog()]
