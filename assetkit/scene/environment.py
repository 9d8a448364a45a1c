"""Environment lighting for scenes: equirectangular (latlong) HDR maps carried as ``UsdLux.DomeLight``.

A row's ``env_id`` names the library's environment (its catalog DomeLight is referenced). Tables
without environments, rows whose ``env_id`` is null (a library without environments) and tests use
built-in maps written beside the scenes (``<out>/environments/<name>.exr``, linear Rec.709
radiance, 32-bit float):

- ``sky``: a daylight sky — a blue zenith fading to a brighter horizon, a grey ground below the
  horizon and a small sun (40° up) bright enough to cast a clear shadow; the default.
- ``sun``: a dim uniform sky (0.05) and the same sun: shadows for tests.
- ``uniform``: no map, a constant white dome (radiance 1): a diffuse surface of albedo ``a``
  under it, unoccluded, reflects exactly ``a``; for colour tests.

Latlong layout as OpenEXR and UsdLux define it: the top row looks at +Y, the centre column at +Z,
a quarter of the width from the left edge at +X; the sun sits at image column :data:`SUN_U`
(+X). Rendered through Blender's importer, an unrotated sun at +X lights the body from its left
and casts the shadow towards -X (tested). The dome is rotated by the row's ``env_rotation_deg``
about +Y and its exposure is the row's ``env_exposure_ev`` (``inputs:exposure``: radiance × 2^ev).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import BadArgument

BUILTIN = ("sky", "sun", "uniform")
WIDTH, HEIGHT = 512, 256
SUN_ELEVATION_DEG = 40.0
SUN_U = 0.25  # image column of the sun (fraction of the width)
SUN_RADIUS_DEG = 2.5  # a wider-than-real disc: few samples still find it
SUN_RADIANCE = 400.0  # the sun disc's radiance: ~3 W/m² irradiance against a sky of ~1


def builtin_map(name: str) -> np.ndarray | None:
    """(HEIGHT, WIDTH, 3) float32 linear radiance of a built-in environment (None for ``uniform``)."""
    if name not in BUILTIN:
        raise BadArgument(f"unknown built-in environment {name!r}; expected one of {', '.join(BUILTIN)}")
    if name == "uniform":
        return None
    v = (np.arange(HEIGHT) + 0.5) / HEIGHT
    u = (np.arange(WIDTH) + 0.5) / WIDTH
    elev = np.pi * (0.5 - v)[:, None] * np.ones((1, WIDTH))  # radians, +pi/2 at the top row
    azim = 2 * np.pi * u[None, :] * np.ones((HEIGHT, 1))
    if name == "sky":
        t = np.clip(elev / (np.pi / 2), 0.0, 1.0)[..., None]
        zenith, horizon = np.array([0.25, 0.45, 0.95]), np.array([0.95, 0.95, 1.0])
        img = np.where(elev[..., None] > 0, (1 - t) * horizon + t * zenith, np.array([0.35, 0.33, 0.3]))
    else:
        img = np.full((HEIGHT, WIDTH, 3), 0.05)
    se, sa = np.radians(SUN_ELEVATION_DEG), 2 * np.pi * SUN_U
    cos_angle = np.sin(elev) * np.sin(se) + np.cos(elev) * np.cos(se) * np.cos(azim - sa)
    sun = cos_angle > np.cos(np.radians(SUN_RADIUS_DEG))
    img[sun] = SUN_RADIANCE * np.array([1.0, 0.95, 0.88])
    return img.astype(np.float32)


def write_builtin(name: str, folder: Path) -> Path | None:
    """Write the built-in map ``name`` to ``folder/<name>.exr`` (unless present); None for ``uniform``."""
    import OpenImageIO as oiio

    from ..atomic import atomic_path

    img = builtin_map(name)
    if img is None:
        return None
    path = folder / f"{name}.exr"
    if path.is_file():
        return path
    with atomic_path(path, suffix=".exr") as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None:
            raise BadArgument(f"OpenImageIO cannot write EXR ({oiio.geterror().strip()})", path=path)
        spec = oiio.ImageSpec(WIDTH, HEIGHT, 3, "float")
        spec.attribute("DateTime", "2000:01:01 00:00:00")  # a fixed stamp: same inputs, same bytes
        out.open(str(tmp), spec)
        out.write_image(np.ascontiguousarray(img))
        out.close()
    return path


def resolve_environment(library, env_id: str, folder: Path) -> tuple[str, Path | None]:
    """(environment name, latlong map file or None for a uniform dome) of a built-in ``env_id``:
    ``""`` is ``builtin:sky``; ``builtin:<name>`` a built-in map (catalog ids are resolved by the
    scene builder)."""
    name = env_id or "builtin:sky"
    if not name.startswith("builtin:"):
        raise BadArgument(f"{env_id!r} is not a built-in environment; expected builtin:{', builtin:'.join(BUILTIN)}")
    return name, write_builtin(name.split(":", 1)[1], folder)
