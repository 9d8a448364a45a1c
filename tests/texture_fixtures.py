"""Tiny texture files in the real layout, written with OpenImageIO inside each test's tmp_path."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .image_fixtures import write_image  # noqa: F401  (re-exported for the tests)


def skin8(rgb: tuple[int, int, int], size: int = 32, noise: float = 6.0, seed: int = 0, gutter: int = 2) -> np.ndarray:
    """An 8-bit sRGB albedo around ``rgb`` with pixel noise and a black gutter ``gutter`` px wide."""
    rng = np.random.default_rng(seed)
    a = np.clip(np.asarray(rgb, float)[None, None] + rng.normal(0, noise, (size, size, 3)), 3, 255)
    a = np.rint(a).astype(np.uint8)
    if gutter:
        a[:gutter] = 0
        a[-gutter:] = 0
        a[:, :gutter] = 0
        a[:, -gutter:] = 0
    return a


def sidecar(path: Path, **fields) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(fields))
    return path


def make_root(root: Path, faces: dict[str, tuple], bodies: dict[str, tuple], size: int = 32) -> Path:
    """A texture root: ``faces``/``bodies`` map name -> (rgb, gender or None)."""
    for region, sets in (("face", faces), ("body", bodies)):
        for i, (name, (rgb, gender)) in enumerate(sorted(sets.items())):
            write_image(
                root / region / f"{name}_albedo.png", skin8(rgb, size, seed=i + (100 if region == "body" else 0))
            )
            if gender:
                sidecar(root / region / f"{name}.json", gender=gender, source="test", licence="CC0")
    return root
