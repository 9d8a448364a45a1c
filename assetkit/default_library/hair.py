"""Synthetic hair for the embedded default library, in the real ``hair/<kind>/<name>/`` layout
(``hair.usd[a|c]`` + ``asset.json``): one asset per kind, a few hundred linear BasisCurves
each, in metres in the head joint's frame (Y up, +Z forward; the skull's centre ~9 cm above
the joint, the eyes at (±3.2, 7, 5.5) cm, as :mod:`assetkit.interchange.skeleton` places them).

- ``scalp/short_crop`` (unisex, short, brown): 400 strands of 6-10 cm over the upper skull;
- ``eyebrows/arched`` (unisex, dark brown): 2 x 100 short strands along each brow ridge;
- ``eyelashes/natural`` (unisex, near black): 2 x 80 curled strands on the upper lids;
- ``beard/stubble_full`` (male, short, brown): 300 strands of 1-2 cm over the jaw and chin.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

LICENCE = "CC0-1.0 (synthetic, assetkit embedded default library)"
SKULL_CENTRE = np.array([0.0, 0.09, 0.0])
SKULL_RADIUS = 0.095
EYES = np.array([[0.032, 0.07, 0.055], [-0.032, 0.07, 0.055]])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _scalp(rng):
    from ..hair.curves import make_strands

    d = _unit(rng.normal(size=(1200, 3)))
    d = d[(d[:, 1] > 0.15) & ~((d[:, 2] > 0.55) & (d[:, 1] < 0.6))][:400]  # crown and sides, not the forehead
    roots = SKULL_CENTRE + SKULL_RADIUS * d
    out = _unit(d + np.array([0.0, -0.2, -0.3]))
    return make_strands(roots, out, rng.uniform(0.06, 0.10, len(d)), 0.03, rng, vertices=8)


def _brows(rng):
    from ..hair.curves import make_strands

    pts, counts, widths = [], [], []
    for eye in EYES:
        side = np.sign(eye[0])
        t = rng.uniform(-1, 1, 100)
        roots = eye + np.stack([side * 0.006 + 0.02 * t, 0.025 - 0.004 * t**2, 0.012 + np.zeros(100)], axis=1)
        direction = _unit(np.stack([side * np.ones(100) * 0.8, 0.3 * np.ones(100), 0.3 * np.ones(100)], axis=1))
        p, c, w = make_strands(roots, direction, rng.uniform(0.006, 0.01, 100), 0.001, rng, vertices=4, width=5e-5)
        pts.append(p), counts.append(c), widths.append(w)
    return np.concatenate(pts), np.concatenate(counts), np.concatenate(widths)


def _lashes(rng):
    from ..hair.curves import make_strands

    pts, counts, widths = [], [], []
    for eye in EYES:
        a = rng.uniform(-1.1, 1.1, 80)
        roots = eye + np.stack([0.011 * np.sin(a), 0.004 * np.cos(a), 0.012 + 0.002 * np.cos(a)], axis=1)
        direction = _unit(np.stack([0.2 * np.sin(a), 0.5 * np.ones(80), np.ones(80)], axis=1))
        p, c, w = make_strands(roots, direction, rng.uniform(0.007, 0.011, 80), -0.002, rng, vertices=4, width=4e-5)
        pts.append(p), counts.append(c), widths.append(w)
    return np.concatenate(pts), np.concatenate(counts), np.concatenate(widths)


def _beard(rng):
    from ..hair.curves import make_strands

    a = rng.uniform(-1.6, 1.6, 300)
    h = rng.uniform(-0.045, 0.035, 300)
    roots = np.stack([0.065 * np.sin(a), h, 0.02 + 0.06 * np.cos(a)], axis=1)
    out = _unit(np.stack([np.sin(a), -0.6 * np.ones(300), np.cos(a)], axis=1))
    return make_strands(roots, out, rng.uniform(0.01, 0.02, 300), 0.003, rng, vertices=5, width=7e-5)


ASSETS = {  # (kind, name) -> (generator, file name, sidecar)
    ("scalp", "short_crop"): (
        _scalp,
        "hair.usdc",
        {"gender_fit": "unisex", "melanin": 0.6, "redness": 0.3, "length": "short"},
    ),
    ("eyebrows", "arched"): (_brows, "hair.usda", {"gender_fit": "unisex", "melanin": 0.75, "redness": 0.25}),
    ("eyelashes", "natural"): (_lashes, "hair.usda", {"gender_fit": "unisex", "melanin": 0.9, "redness": 0.1}),
    ("beard", "stubble_full"): (
        _beard,
        "hair.usda",
        {"gender_fit": "male", "melanin": 0.6, "redness": 0.35, "length": "short"},
    ),
}


def make_sources(folder: Path, seed: int) -> list[Path]:
    """Write the hair root ``folder/hair`` and return it."""
    from ..hair.curves import write_curves_file

    root = folder / "hair"
    for k, ((kind, name), (make, file_name, sidecar)) in enumerate(ASSETS.items()):
        asset = root / kind / name
        asset.mkdir(parents=True, exist_ok=True)
        pts, counts, widths = make(np.random.default_rng([seed, 17, k]))
        write_curves_file(asset / file_name, {"Strands": (pts, counts, widths)})
        meta = {"kind": kind, "name": name, "licence": LICENCE, "tags": ["synthetic"], **sidecar}
        (asset / "asset.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    return [root]
