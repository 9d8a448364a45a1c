"""Synthetic skin textures for the embedded default library, in the real texture-root layout.

``textures/face/f<MM>_<k>_{albedo,mask}.png`` + ``f<MM>_<k>.json``: two faces per Monk tone
(MM = 01..10), 256x256 8-bit sRGB, the tone of the published MST swatch with mild variation
(per-texture tint, low-frequency blotches, pixel noise), lips, brows and eyes painted in and
excluded by the set's mask map, a black UV gutter. ``textures/body/b<MM>_<k>_albedo.png``:
two bodies per tone (one neutral, one gendered) with gutter black around the UV islands (masked by the default
rule); some have a flat normal map and a 16-bit displacement map. Genders cycle through male,
female, neutral.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

SIZE = 256
GENDERS = ("male", "female", "neutral")


def _write(path: Path, pixels: np.ndarray, fmt: str = "uint8") -> None:
    import OpenImageIO as oiio

    h, w, c = pixels.shape
    out = oiio.ImageOutput.create(str(path))
    if out is None:
        raise OSError(f"OpenImageIO cannot write {path}: {oiio.geterror()}")
    spec = oiio.ImageSpec(w, h, c, fmt)
    spec.attribute("oiio:UnassociatedAlpha", 1)  # straight alpha, as assetkit reads maps
    out.open(str(path), spec)
    out.write_image(np.ascontiguousarray(pixels))
    out.close()


def _blotches(rng: np.random.Generator, size: int) -> np.ndarray:
    """Smooth multiplicative variation around 1, (size, size)."""
    coarse = rng.normal(0.0, 1.0, (9, 9))
    idx = np.linspace(0, 8, size)
    i0 = np.floor(idx).astype(int).clip(0, 7)
    t = idx - i0
    rows = coarse[i0] * (1 - t)[:, None] + coarse[i0 + 1] * t[:, None]
    return rows[:, i0] * (1 - t)[None, :] + rows[:, i0 + 1] * t[None, :]


def _skin(linear_tone: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(SIZE, SIZE, 3) linear skin with tint, blotches and noise."""
    tint = linear_tone * rng.normal(1.0, 0.03, 3)
    var = 1.0 + 0.04 * _blotches(rng, SIZE)[..., None] + rng.normal(0.0, 0.02, (SIZE, SIZE, 3))
    return np.clip(tint[None, None, :] * var, 0.0, 1.0)


def _encode8(linear: np.ndarray) -> np.ndarray:
    from ..textures.skintone import linear_to_encoded

    return np.clip(np.rint(linear_to_encoded(linear, "sRGB") * 255.0), 0, 255).astype(np.uint8)


def _swatches_linear() -> np.ndarray:
    from ..textures.skintone import MONK_SWATCHES_HEX, decoding_lut

    rgb8 = np.array([[int(h[i : i + 2], 16) for i in (1, 3, 5)] for h in MONK_SWATCHES_HEX])
    return decoding_lut(8)[rgb8].astype(np.float64)


def make_sources(folder: Path, seed: int) -> list[Path]:
    rng = np.random.default_rng([seed, 4])
    root = folder / "textures"
    face_dir, body_dir = root / "face", root / "body"
    face_dir.mkdir(parents=True, exist_ok=True)
    body_dir.mkdir(parents=True, exist_ok=True)
    tones = _swatches_linear()
    yy, xx = np.mgrid[0:SIZE, 0:SIZE] / SIZE
    gutter = (xx < 0.04) | (xx > 0.96) | (yy < 0.04) | (yy > 0.96)
    lips = ((xx - 0.5) / 0.12) ** 2 + ((yy - 0.72) / 0.04) ** 2 < 1
    brows = ((np.abs(xx - 0.5) - 0.17) / 0.08) ** 2 + ((yy - 0.36) / 0.015) ** 2 < 1
    eyes = ((np.abs(xx - 0.5) - 0.17) / 0.06) ** 2 + ((yy - 0.43) / 0.025) ** 2 < 1
    count = 0
    for m, tone in enumerate(tones, start=1):
        for k in range(2):
            name = f"f{m:02d}_{k}"
            skin = _skin(tone, rng)
            skin[lips] = tone * np.array([1.3, 0.55, 0.6])
            skin[brows] = tone * 0.25
            skin[eyes] = np.array([0.8, 0.8, 0.78])
            skin[gutter] = 0.0
            _write(face_dir / f"{name}_albedo.png", _encode8(skin))
            mask = (~(lips | brows | eyes | gutter)).astype(np.uint8)[..., None] * 255
            _write(face_dir / f"{name}_mask.png", mask)
            gender = GENDERS[count % 3]
            (face_dir / f"{name}.json").write_text(
                json.dumps({"gender": gender, "source": "assetkit synthetic", "licence": "CC0-1.0"}, indent=1) + "\n"
            )
            count += 1
        # Two bodies per tone: a neutral one (matches faces of every gender) and a gendered one,
        # so every face has a gender-compatible body of its own Monk tone.
        for k in range(2):
            name = f"b{m:02d}_{k}"
            skin = _skin(tone, rng)
            islands = gutter | ((np.abs(xx - 0.5) < 0.02) & (yy > 0.3))  # a seam between two UV islands
            skin[islands] = 0.0
            _write(body_dir / f"{name}_albedo.png", _encode8(skin))
            if (m + k) % 2 == 0:
                normal = np.empty((SIZE, SIZE, 3), np.uint8)
                normal[:] = (128, 128, 255)
                _write(body_dir / f"{name}_normal.png", normal)
                disp = (32768 + 2000 * _blotches(rng, SIZE)).clip(0, 65535).astype(np.uint16)[..., None]
                _write(body_dir / f"{name}_displacement.png", disp, "uint16")
            (body_dir / f"{name}.json").write_text(
                json.dumps(
                    {
                        "gender": "neutral" if k == 0 else ("male" if m % 2 else "female"),
                        "source": "assetkit synthetic",
                        "licence": "CC0-1.0",
                    },
                    indent=1,
                )
                + "\n"
            )
    return [root]
