"""The embedded default library: a small synthetic library generated from a seed on first use.

No download and no network: each part module (``PARTS``) writes source files in the real
layouts (AMASS npz, MANO npy, expression npz/CSV, later textures and clothing), then they are
ingested like a user's own. The result is cached under ``$ASSETKIT_CACHE`` (default
``$XDG_CACHE_HOME/assetkit`` or ``~/.cache/assetkit``) in a folder keyed by a hash of this
package's code and the seed, so a changed generator never serves a stale library.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import shutil
from pathlib import Path

from .. import __version__
from ..atomic import TEMP_PREFIX
from ..errors import LibraryError
from ..library import Library
from ..lock import LibraryLock

DEFAULT_SEED = 20240613
ENV_CACHE = "ASSETKIT_CACHE"

# Each part provides ``make_sources(folder: Path, seed: int) -> list[Path]`` (folders or files
# to ingest) and optionally ``after_ingest(library: Library, sources: Path, seed: int)``.
PARTS: list[str] = [
    "assetkit.default_library.poses",
    "assetkit.default_library.identity",
    "assetkit.default_library.textures",
    "assetkit.default_library.clothing",
    "assetkit.default_library.environments",
]


def cache_root() -> Path:
    env = os.environ.get(ENV_CACHE)
    if env:
        return Path(env).expanduser().absolute()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return (base / "assetkit").absolute()


def build_key(seed: int = DEFAULT_SEED) -> str:
    """Hash of the generator code (this package), the assetkit version and the seed."""
    h = hashlib.sha256(f"{__version__}\0{seed}\0".encode())
    pkg = Path(__file__).parent
    for path in sorted(pkg.glob("*.py")):
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    for modname in (
        "assetkit.poses.ingest",
        "assetkit.poses.catalog",
        "assetkit.poses.store",
        "assetkit.identity.body_transfer",
        "assetkit.identity.face_gaussians",
        "assetkit.identity.store",
        "assetkit.clothing.ingest",
        "assetkit.clothing.catalog",
        "assetkit.clothing.maps",
        "assetkit.clothing.meshes",
        "assetkit.clothing.payload",
        "assetkit.clothing.sidecar",
        "assetkit.environments.ingest",
        "assetkit.environments.catalog",
        "assetkit.environments.latlong",
        "assetkit.environments.sidecar",
    ):
        mod = importlib.import_module(modname)
        h.update(Path(mod.__file__).read_bytes())
    return h.hexdigest()[:16]


def build_library(dest: Path, seed: int = DEFAULT_SEED) -> Library:
    """Generate all parts' sources under ``dest/sources`` and ingest them into ``dest``."""
    from ..ingest import IngestOptions, ingest

    lib = Library(dest)
    sources = dest / "sources"
    sources.mkdir(parents=True, exist_ok=True)
    modules = [importlib.import_module(name) for name in PARTS]
    roots: list[Path] = []
    for mod in modules:
        roots.extend(mod.make_sources(sources, seed))
    report = ingest(lib, roots, IngestOptions(fps=30.0, workers=1))
    if not report.ok:
        bad = "; ".join(f"{o.path}: {o.message}" for o in report.rejected[:3])
        raise LibraryError(f"the embedded default library did not build: {bad}", path=dest)
    for mod in modules:
        hook = getattr(mod, "after_ingest", None)
        if hook is not None:
            hook(lib, sources, seed)
    return lib


def default_library(seed: int = DEFAULT_SEED) -> Library:
    """The cached default library, built first if needed (safe against concurrent builders)."""
    root = cache_root()
    key = build_key(seed)
    final = root / f"default-{key}"
    if (final / "catalogs" / "library.usda").is_file():
        return Library(final)
    root.mkdir(parents=True, exist_ok=True)
    with LibraryLock(root, timeout=600):
        if (final / "catalogs" / "library.usda").is_file():
            return Library(final)
        tmp = root / f"{TEMP_PREFIX}default-{key}"
        if tmp.exists():
            shutil.rmtree(tmp)
        build_library(tmp, seed)
        os.replace(tmp, final)
    return Library(final)
