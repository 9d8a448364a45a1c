"""Synthetic HDR environments for the embedded default library, in the real
``environments/<name>.<ext>`` + ``<name>.json`` layout.

Three 512 x 256 latlong maps in linear Rec. 709 (relative units; each sidecar's
``exposure_ev`` brings them to a similar brightness):

- ``sun_sky.hdr`` (Radiance RGBE): a blue sky brightening toward the horizon, a sun of 1.5°
  radius at 35° elevation carrying most of the light, and a grey-brown ground lit by both;
- ``overcast.exr`` (half): the CIE standard overcast sky, ``L(e) = Lz (1 + 2 sin e) / 3`` for
  elevation ``e``, over a darker ground;
- ``indoor_room.exr`` (half): a 5 x 3 x 4 m room seen from 1.5 m up, warm walls, a ceiling
  lamp panel and a window on one wall.

Directions use the latlong convention of :mod:`assetkit.environments.latlong`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

W, H = 512, 256
LICENCE = "CC0-1.0 (synthetic, assetkit embedded default library)"


def _dirs() -> np.ndarray:
    from ..environments.latlong import directions

    v, u = np.mgrid[0:H, 0:W]
    return directions(v, u, H, W)


def sun_sky(rng: np.random.Generator) -> np.ndarray:
    d = _dirs()
    up = d[..., 1]
    elev = np.radians(35.0)
    sun = np.array([np.cos(elev) * np.sin(0.8), np.sin(elev), np.cos(elev) * np.cos(0.8)])
    horizon = 1.0 - np.clip(up, 0, 1)
    sky = np.stack([0.9 + 1.6 * horizon, 1.6 + 1.4 * horizon, 3.2 + 0.4 * horizon], axis=-1)
    glow = np.exp((d @ sun - 1.0) * 12.0)[..., None] * np.array([4.0, 3.6, 3.0])
    ground = np.array([0.55, 0.48, 0.40]) * (1.0 + 0.05 * rng.standard_normal((H, W, 1)))
    rgb = np.where((up > 0)[..., None], sky + glow, ground * 1.2)
    in_sun = d @ sun > np.cos(np.radians(1.5))
    rgb[in_sun] = np.array([9000.0, 8600.0, 7800.0])
    return rgb.astype(np.float32)


def overcast(rng: np.random.Generator) -> np.ndarray:
    d = _dirs()
    up = d[..., 1]
    lum = 3.0 * (1.0 + 2.0 * np.clip(up, 0, 1)) / 3.0
    sky = lum[..., None] * np.array([0.97, 1.0, 1.05]) * (1.0 + 0.02 * rng.standard_normal((H, W, 1)))
    ground = np.array([0.30, 0.28, 0.25]) * (1.0 + 0.05 * rng.standard_normal((H, W, 1)))
    return np.where((up > 0)[..., None], sky, ground).astype(np.float32)


def indoor_room(rng: np.random.Generator) -> np.ndarray:
    d = _dirs()
    half = np.array([2.5, 1.5, 2.0])  # room half-sizes (x, y, z) with the viewer at the centre
    eye_y = 1.5 - half[1]  # viewer 1.5 m above the floor
    origin = np.array([0.0, eye_y, 0.0])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(d > 0, (half - origin) / d, np.where(d < 0, (-half - origin) / d, np.inf))
    axis = np.argmin(t, axis=-1)
    hit = origin + d * np.min(t, axis=-1, keepdims=True)
    wall = np.array([0.16, 0.13, 0.10])
    rgb = np.broadcast_to(wall, d.shape).copy()
    floor = (axis == 1) & (d[..., 1] < 0)
    ceiling = (axis == 1) & (d[..., 1] > 0)
    rgb[floor] = np.array([0.10, 0.07, 0.05])
    rgb[ceiling] = np.array([0.20, 0.20, 0.19])
    lamp = ceiling & (np.abs(hit[..., 0]) < 0.5) & (np.abs(hit[..., 2]) < 0.3)
    rgb[lamp] = np.array([60.0, 55.0, 45.0])
    window = (axis == 2) & (d[..., 2] < 0) & (np.abs(hit[..., 0]) < 0.9) & (np.abs(hit[..., 1] - 0.2) < 0.6)
    rgb[window] = np.array([8.0, 9.0, 11.0])
    rgb *= 1.0 + 0.03 * rng.standard_normal((H, W, 1))
    return rgb.astype(np.float32)


MAPS = {  # name -> (generator, file suffix, sidecar)
    "sun_sky": (sun_sky, ".hdr", {"setting": "outdoor", "tags": ["sky", "sun", "clear"], "exposure_ev": -2.0}),
    "overcast": (overcast, ".exr", {"setting": "outdoor", "tags": ["sky", "overcast"], "rotation_offset_deg": 90.0}),
    "indoor_room": (indoor_room, ".exr", {"setting": "indoor", "tags": ["room", "lamp", "window"], "exposure_ev": 1.0}),
}


def make_sources(folder: Path, seed: int) -> list[Path]:
    """Write ``folder/environments`` (three maps with sidecars) and return it."""
    from ..environments.latlong import write_map

    root = folder / "environments"
    root.mkdir(parents=True, exist_ok=True)
    for k, (name, (make, suffix, sidecar)) in enumerate(MAPS.items()):
        rgb = make(np.random.default_rng([seed, 13, k]))
        write_map(root / f"{name}{suffix}", np.clip(rgb, 0, None))
        (root / f"{name}.json").write_text(json.dumps({**sidecar, "licence": LICENCE}, indent=1, sort_keys=True) + "\n")
    return [root]
