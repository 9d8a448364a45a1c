"""The asset entries of a domain's catalog layer, read through a JSON index of the layer.

Reading a catalog with usd-core costs its import (~0.2 s, more than the rest of a small
``sample`` start-up) and a parse that grows with the catalog. So the readers of the asset
domains (textures, clothing, environments, hair) take the entries' ``assetkit:`` attributes
from ``data/<domain>/catalog-entries.json``, written by the first reader that parsed the layer.
The index names the sha256 of the layer bytes it was made from (and the layer schema versions
this assetkit reads), so it is only ever used for exactly those bytes: the layer stays the one
source of truth, and an index that does not match — stale, from another version, damaged — is
ignored and rewritten. The pose catalog keeps its own index of parsed entries
(:mod:`assetkit.poses.catalog`).

Values come back as plain Python, whichever way they were read: strings, numbers, booleans and
lists (a USD vector such as ``double3`` as a list of floats), so a reader gives the same
entries from the index as from the layer.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from . import usd
from .atomic import atomic_write_text
from .errors import AssetkitError, LibraryError
from .library import Library
from .schema import CATALOG_INDEX_VERSION, CATALOG_READABLE

INDEX_NAME = "catalog-entries.json"  # in each asset domain's data folder

WALKS = ("assets", "groups")  # how entries are found below the domain root, see read_entries


@dataclass
class CatalogEntries:
    """What a catalog layer holds: the ``assetkit:`` attributes of the domain root (empty when
    the layer has no such root) and ``(prim path, attributes)`` of every asset entry, in the
    layer's walk order. Missing attributes raise :class:`~assetkit.errors.LibraryError` naming
    the prim and the layer (:class:`assetkit.usd.PrimAttrs`)."""

    root: usd.PrimAttrs
    entries: list[tuple[str, usd.PrimAttrs]] = field(default_factory=list)


def index_path(library: Library, domain: str) -> Path:
    """``data/<domain>/catalog-entries.json``."""
    return library.domain_data(domain) / INDEX_NAME


def read_entries(library: Library, domain: str, id_attr: str, prim: str | None, walk: str = "assets") -> CatalogEntries:
    """The entries of ``catalogs/<domain>.usda`` that carry the attribute ``id_attr``.

    ``prim``: the domain root's name (``/Library/<prim>``), or None to walk every root prim of
    the layer. ``walk``: ``"assets"`` finds entries at any depth below the root, depth first and
    last child first, not inside another entry (:func:`assetkit.usd.asset_specs`); ``"groups"``
    takes the children of the root's children, in order. An absent layer has no entries.
    """
    if walk not in WALKS:
        raise ValueError(f"walk must be one of {WALKS}, got {walk!r}")
    path = library.catalog(domain)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return CatalogEntries(usd.PrimAttrs({}, "", str(path)))
    except OSError as exc:
        raise LibraryError(f"catalog layer cannot be read ({exc.strerror or exc})", path=path) from None
    key = {
        "version": CATALOG_INDEX_VERSION,
        "readable": sorted(CATALOG_READABLE),
        "catalog_sha256": hashlib.sha256(data).hexdigest(),
        "id_attr": id_attr,
        "prim": prim,
        "walk": walk,
    }
    where = str(path)
    cached = _read_index(index_path(library, domain), key, where)
    if cached is not None:
        return cached
    root, entries = _parse(path, data, id_attr, prim, walk)
    plain = {"root": root, "entries": [[p, a] for p, a in entries]}
    if _is_plain(plain):
        try:
            text = json.dumps({**key, **plain}, sort_keys=True, separators=(",", ":"), allow_nan=False)
            atomic_write_text(index_path(library, domain), text)
        except (OSError, ValueError, AssetkitError):
            pass  # a read-only library (or no regular file where the index goes) still works, only slower
    return CatalogEntries(
        usd.PrimAttrs(root, _root_path(prim), where), [(p, usd.PrimAttrs(a, p, where)) for p, a in entries]
    )


def _root_path(prim: str | None) -> str:
    return f"/{usd.LIBRARY_PRIM}/{prim}" if prim else "/"


def _parse(path: Path, data: bytes, id_attr: str, prim: str | None, walk: str) -> tuple[dict, list[tuple[str, dict]]]:
    """Parse the layer bytes with usd-core (checking its schema version): root attributes and
    entries, values made plain."""
    layer = usd.open_layer(path, data)
    if prim is None:
        root = None
        specs = list(layer.rootPrims)
    else:
        root = usd.domain_root(layer, prim)
        specs = list(root.nameChildren) if root is not None else []
    root_attrs = _plain_attrs(usd.get_attrs(root)) if root is not None else {}
    if walk == "groups":
        found: Iterator = ((s, usd.get_attrs(s)) for g in specs for s in g.nameChildren)
        pairs = [(s, a) for s, a in found if id_attr in a]
    else:
        pairs = list(usd.asset_specs(specs, id_attr))
    return root_attrs, [(str(s.path), _plain_attrs(a)) for s, a in pairs]


def _plain_attrs(attrs: dict) -> dict:
    return {k: _plain(v) for k, v in attrs.items()}


def _plain(value):
    """A USD attribute value as plain Python: vectors and arrays (already lists) as lists."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    try:
        return [_plain(v) for v in value]  # lists, and Gf.Vec3d and the like, iterate as Python values
    except TypeError:
        return value  # left as it is; _is_plain then keeps such a layer out of the index


def _is_plain(obj) -> bool:
    if obj is None or isinstance(obj, (bool, int, str)):
        return True
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, list):
        return all(_is_plain(v) for v in obj)
    if isinstance(obj, dict):
        return all(isinstance(k, str) and _is_plain(v) for k, v in obj.items())
    return False


def _read_index(path: Path, key: dict, where: str) -> CatalogEntries | None:
    """The index at ``path`` if it was made for ``key`` (the same layer bytes, walk and
    versions) and is whole; None otherwise."""
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(obj, dict) or any(obj.get(k) != v for k, v in key.items()):
        return None
    root, entries = obj.get("root"), obj.get("entries")
    if not isinstance(root, dict) or not isinstance(entries, list):
        return None
    out = []
    for item in entries:
        if not (isinstance(item, list) and len(item) == 2 and isinstance(item[0], str) and isinstance(item[1], dict)):
            return None
        out.append((item[0], usd.PrimAttrs(item[1], item[0], where)))
    return CatalogEntries(usd.PrimAttrs(root, _root_path(key["prim"]), where), out)
