"""A library is a folder: USD catalogs in ``catalogs/``, derived data in the sibling ``data/``.

::

    <library>/
      catalogs/library.usda     root layer; sublayers the domain layers below, whose roots
                              compose under its default prim /Library (/Library/Poses, ...)
      catalogs/poses.usda       pose sequences, hand-pose and expression libraries
      catalogs/textures.usda    skin texture sets (Materials) with skin-tone statistics
      catalogs/clothing.usda    garments and mesh accessories
      data/                     frame store, derived tables, fitted models (see each domain)
      .assetkit.lock            write lock (see assetkit.lock)

Catalog layers are the commit points: everything in ``data/`` they refer to is written first
and never modified afterwards, so a reader that opens a catalog sees consistent data.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from .atomic import remove_stale_temps
from .errors import LibraryError
from .hashing import combine_hashes, sha256_file
from .lock import LibraryLock

ENV_LIBRARY = "ASSETKIT_LIBRARY"
DOMAINS = ("poses", "textures", "clothing")
ROOT_PRIMS = {"poses": "Poses", "textures": "Textures", "clothing": "Clothing"}


@dataclass(frozen=True)
class Library:
    """Paths of one library folder. Cheap to construct; touches no file."""

    root: Path

    def __post_init__(self) -> None:
        if not isinstance(self.root, Path):  # Library("/some/dir") works too
            object.__setattr__(self, "root", Path(self.root))

    @property
    def catalogs_dir(self) -> Path:
        return self.root / "catalogs"

    @property
    def data_dir(self) -> Path:
        return self.root / "data"

    @property
    def root_layer(self) -> Path:
        return self.catalogs_dir / "library.usda"

    def catalog(self, domain: str) -> Path:
        """Path of a domain layer (``poses``, ``textures`` or ``clothing``)."""
        if domain not in DOMAINS:
            raise LibraryError(f"unknown catalog domain {domain!r}; expected one of {', '.join(DOMAINS)}")
        return self.catalogs_dir / f"{domain}.usda"

    def domain_data(self, domain: str) -> Path:
        """Folder for a domain's derived data, ``data/<domain>/``."""
        return self.data_dir / domain

    def exists(self) -> bool:
        return self.root_layer.is_file()

    def lock(self, timeout: float | None = 60.0) -> LibraryLock:
        """The library's write lock (a context manager)."""
        return LibraryLock(self.root, timeout=timeout)

    def ensure_layout(self) -> None:
        """Create the folders and any missing catalog layer (empty), and migrate layers of an older
        catalog schema in place (see :func:`assetkit.usd.migrate_catalog_layer`). Call under the
        write lock."""
        from . import usd

        self.catalogs_dir.mkdir(parents=True, exist_ok=True)
        self.data_dir.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(self.catalogs_dir)
        for domain in DOMAINS:
            path = self.catalog(domain)
            if not path.exists():
                layer, _ = usd.new_domain_layer(domain, ROOT_PRIMS[domain])
                usd.save_layer(layer, path)
            else:
                usd.migrate_catalog_layer(path, ROOT_PRIMS[domain])
        if not self.root_layer.exists():
            self._write_root_layer()
        else:  # last: a library whose root layer is current has every domain layer current
            usd.migrate_catalog_layer(self.root_layer, None)

    def _write_root_layer(self) -> None:
        from . import usd

        layer, root = usd.new_layer("library", "Library")
        layer.subLayerPaths = [f"./{d}.usda" for d in DOMAINS]
        usd.save_layer(layer, self.root_layer)

    def require(self) -> Library:
        """Raise :class:`LibraryError` unless this folder holds a library."""
        if self.root.exists() and not self.root.is_dir():
            raise LibraryError("is not a folder; a library is a folder with catalogs/library.usda", path=self.root)
        if not self.root.is_dir():
            raise LibraryError("library folder does not exist; run `assetkit ingest` first", path=self.root)
        if not self.exists():
            raise LibraryError(
                "not an assetkit library (no catalogs/library.usda); run `assetkit ingest` first",
                path=self.root,
            )
        return self

    def content_hash(self, domains: tuple[str, ...] = (*DOMAINS, "identity")) -> str:
        """``sha256:`` over the named catalog layers' bytes (and, for ``"identity"``, the identity
        fits in ``data/identity/``, which live outside the catalogs).

        Catalogs record every source file's hash and where derived data sits, so this hash
        changes exactly when the library's content does.
        """
        parts = []
        for domain in domains:
            if domain == "identity":
                folder = self.domain_data("identity")
                fits = sorted(folder.glob("*.npz")) if folder.is_dir() else []
                parts.extend((f"identity/{f.name}", sha256_file(f)) for f in fits)
                continue
            path = self.catalog(domain)
            parts.append((domain, sha256_file(path) if path.exists() else "sha256:absent"))
        return combine_hashes(parts)


def resolve_library(path: str | os.PathLike | None = None, *, create: bool = False) -> Library:
    """The library to use: ``path``, else ``$ASSETKIT_LIBRARY``, else the embedded default.

    The embedded default library is built on first use (see
    :mod:`assetkit.default_library`). With ``create=True`` a named folder that does not hold a
    library yet is accepted (ingest creates it); otherwise it must exist.
    """
    if path is None:
        env = os.environ.get(ENV_LIBRARY)
        path = env if env else None
    if path is None:
        from .default_library import default_library

        return default_library()
    lib = Library(Path(path).expanduser().absolute())
    if not create:
        lib.require()
    return lib
