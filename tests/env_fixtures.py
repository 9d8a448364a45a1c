"""Environment-map fixtures: latlong maps written through OpenImageIO in the real
``environments/<name>.<ext>`` (+ ``<name>.json``) layout, with realistic variation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from assetkit.environments.latlong import directions, write_map


def sky(w: int = 256, seed: int = 0, sun: tuple[float, float, float] | None = (0.3, 0.8, 0.2)) -> np.ndarray:
    """(w/2, w, 3) float32: a noisy blue sky over a grey ground, with a 2° sun toward ``sun``."""
    h = w // 2
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:h, 0:w]
    d = directions(v, u, h, w)
    rgb = np.where((d[..., 1] > 0)[..., None], np.array([0.6, 0.8, 1.4]), np.array([0.3, 0.28, 0.25]))
    rgb = rgb * (1.0 + 0.05 * rng.standard_normal((h, w, 1)))
    if sun is not None:
        s = np.asarray(sun, dtype=float) / np.linalg.norm(sun)
        rgb[d @ s > np.cos(np.radians(2.0))] = 2000.0
    return rgb.astype(np.float32)


def write_env(
    folder: Path, name: str, rgb: np.ndarray, suffix: str = ".exr", sidecar: dict | str | None = None
) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}{suffix}"
    write_map(path, rgb, "float")
    if sidecar is not None:
        text = sidecar if isinstance(sidecar, str) else json.dumps(sidecar)
        (folder / f"{name}.json").write_text(text)
    return path


def write_ldr(path: Path, w: int = 256) -> Path:
    import OpenImageIO as oiio

    px = np.full((w // 2, w, 3), 128, np.uint8)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(w, w // 2, 3, "uint8"))
    out.write_image(px)
    out.close()
    return path
