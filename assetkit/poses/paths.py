"""Where the pose domain keeps things in a library (paths relative to the library root, POSIX).

The one definition of the pose domain's on-disk layout: ingest, the readers, the samplers and
QA all build paths from here. A leaf module (no assetkit imports at run time).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..library import Library

NAME = "poses"
# Source files the pose readers take (a folder named like one is rejected, not walked).
SOURCE_SUFFIXES = frozenset({".npz", ".npy", ".pkl", ".pickle", ".csv"})
PRIM = "Poses"  # /Library/Poses in catalogs/poses.usda
LAYER = f"catalogs/{NAME}.usda"
DATA = f"data/{NAME}"
STORE = f"{DATA}/store"  # frame-store segments: <STORE>/seg-*/segment.json + column .npy
HANDS = f"{DATA}/hands"  # MANO hand-pose libraries, <key>-<sha12>.npy
EXPRESSIONS = f"{DATA}/expressions"  # expression libraries, <key>-<sha12>.npz
BETAS = f"{DATA}/betas"  # beta vectors longer than the layer's 16, <sha256 of float32 bytes, 24 hex>.npy
CLASSES = f"{DATA}/classes"  # fitted T-pose/GMM classes
CATALOG_INDEX = f"{DATA}/catalog-index.json"  # JSON index of poses.usda, keyed by its sha256
SOURCE_STATS = f"{DATA}/source-stats.json"  # stat of each ingested source file (skip unchanged)


def store_dir(library: Library) -> Path:
    """The frame store's folder."""
    return library.root / STORE


def betas_file(digest: str) -> str:
    """Relative path of a stored beta vector (named by its digest)."""
    return f"{BETAS}/{digest}.npy"


def classes_dir(library: Library) -> Path:
    return library.root / CLASSES


def catalog_index(library: Library) -> Path:
    return library.root / CATALOG_INDEX


def hand_library(key: str, sha256: str) -> str:
    """A stored MANO hand library: ``data/poses/hands/<safe key>-<sha12>.npy``."""
    return f"{HANDS}/{safe_file_name(key)}-{sha256.split(':', 1)[-1][:12]}.npy"


def expression_library(key: str, sha256: str) -> str:
    """A stored expression library: ``data/poses/expressions/<safe key>-<sha12>.npz``."""
    return f"{EXPRESSIONS}/{safe_file_name(key)}-{sha256.split(':', 1)[-1][:12]}.npz"


def segment(name: str) -> str:
    """A frame-store segment folder, ``data/poses/store/<name>``."""
    return f"{STORE}/{name}"


def safe_file_name(key: str) -> str:
    """``key`` (``dataset/subject/name``) as one file name: anything but ``[A-Za-z0-9_-]`` → ``_``."""
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in key)
