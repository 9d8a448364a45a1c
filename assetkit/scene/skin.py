"""A row's body surface as one texture: the skin with its colour adjustment, garments composited over it.

This is the compositing the pipeline does for displacement-map garments (clothing/ docs):

1. the body albedo is decoded to linear sRGB, its gutter (texels outside the skin mask: UV
   island borders, painted black) filled with the masked mean so filtering never bleeds black
   into the skin, then the row's adjustment ``Lab' = scale · Lab + offset`` (CIELAB D65 from
   linear sRGB, :mod:`assetkit.textures.transfer`) is applied;
2. garments, lowest ``layer`` first, are drawn over it: ``out = a · garment + (1 - a) · out`` in
   linear light, ``a`` the garment's opacity map, else its coverage (displacement off the
   midlevel, :mod:`assetkit.clothing.coverage`);
3. the displacement (metres along the surface normal) is, per texel, the outermost garment's
   ``(d - midlevel) · scale`` where it covers, else the body texture's own displacement (none for
   most sets).

Garment maps are resampled (nearest texel) to the body albedo's resolution. Results are
float32: ``albedo`` (H,W,3) linear, ``displacement`` (H,W) metres; image row 0 is v = 1.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import LibraryError


@dataclass(frozen=True)
class Garment:
    """One displacement-map garment of an outfit: its maps (role -> file) and sidecar numbers."""

    asset_id: str
    maps: dict[str, Path]
    layer: int
    displacement_scale: float
    displacement_midlevel: float


@dataclass(frozen=True)
class BodySurface:
    albedo: np.ndarray  # (H, W, 3) float32 linear sRGB
    displacement: np.ndarray  # (H, W) float32 metres along the normal
    garments: tuple[str, ...]  # asset ids composited, bottom first


def _read(path: Path, role: str) -> np.ndarray:
    from ..clothing.maps import read_map

    return read_map(path, role).pixels  # float32 (H, W, C), encoded values (sRGB for albedo)


def _resize_nearest(img: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    h, w = img.shape[:2]
    if (h, w) == shape:
        return img
    rows = (np.arange(shape[0]) * h) // shape[0]
    cols = (np.arange(shape[1]) * w) // shape[1]
    return img[rows][:, cols]


def adjusted_skin(
    albedo: Path, mask: Path | None, scale: np.ndarray, offset: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(H,W,3) linear skin with the gutter filled and the Lab adjustment applied, and the (H,W) skin mask."""
    from ..textures.mask import default_mask, mask_from_map
    from ..textures.skintone import encoded_to_linear, lab_to_linear, linear_to_lab
    from ..textures.transfer import apply_transfer

    px = _read(albedo, "albedo")
    rgb = encoded_to_linear(np.clip(px[..., :3], 0.0, 1.0), "sRGB")
    if mask is not None:
        skin = mask_from_map(_resize_nearest(_read(mask, "mask"), rgb.shape[:2]))
    else:
        skin = default_mask(px, 3 if px.shape[2] == 4 else -1, 1.0, False)
    if skin.any():
        rgb[~skin] = rgb[skin].mean(axis=0)
    lab = apply_transfer(linear_to_lab(rgb), np.asarray(scale, np.float64), np.asarray(offset, np.float64))
    return np.clip(lab_to_linear(lab), 0.0, 1.0).astype(np.float32), skin


def composite(skin_linear: np.ndarray, body_displacement: np.ndarray | None, garments: list[Garment]) -> BodySurface:
    """Composite ``garments`` over ``skin_linear`` (H,W,3); see the module docstring."""
    from ..clothing.coverage import coverage_texels, displacement_tolerance
    from ..textures.skintone import encoded_to_linear

    shape = skin_linear.shape[:2]
    out = skin_linear.astype(np.float32).copy()
    disp = np.zeros(shape, np.float32) if body_displacement is None else body_displacement.astype(np.float32)
    done = []
    for g in sorted(garments, key=lambda g: (g.layer, g.asset_id)):
        for role in ("albedo", "displacement"):
            if role not in g.maps:
                raise LibraryError(f"garment has no {role} map in the catalog", asset_id=g.asset_id)
        d_img = _read(g.maps["displacement"], "displacement")
        d = _resize_nearest(d_img[..., 0], shape)
        if "opacity" in g.maps:
            alpha = np.clip(_resize_nearest(_read(g.maps["opacity"], "opacity")[..., 0], shape), 0.0, 1.0)
        else:
            bits = None if g.maps["displacement"].suffix.lower() == ".exr" else 16
            alpha = coverage_texels(d, g.displacement_midlevel, displacement_tolerance(bits)).astype(np.float32)
        colour = encoded_to_linear(
            np.clip(_resize_nearest(_read(g.maps["albedo"], "albedo")[..., :3], shape), 0, 1), "sRGB"
        )
        out = alpha[..., None] * colour.astype(np.float32) + (1.0 - alpha[..., None]) * out
        covered = alpha > 0.5
        disp = np.where(covered, (d - g.displacement_midlevel) * g.displacement_scale, disp).astype(np.float32)
        done.append(g.asset_id)
    return BodySurface(out, disp, tuple(done))


def sample_uv(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear sample of ``img`` (H,W[,C]) at ``uv`` (N,2) (u right, v up; wraps in u, clamps in v)."""
    h, w = img.shape[:2]
    x = np.mod(uv[:, 0], 1.0) * w - 0.5
    y = (1.0 - np.clip(uv[:, 1], 0.0, 1.0)) * h - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    xa, xb = np.mod(x0, w), np.mod(x0 + 1, w)
    ya, yb = np.clip(y0, 0, h - 1), np.clip(y0 + 1, 0, h - 1)
    if img.ndim == 3:
        fx, fy = fx[:, None], fy[:, None]
    top = img[ya, xa] * (1 - fx) + img[ya, xb] * fx
    bottom = img[yb, xa] * (1 - fx) + img[yb, xb] * fx
    return top * (1 - fy) + bottom * fy


def write_png(path: Path, linear: np.ndarray) -> None:
    """Write (H,W,3) linear values as an 8-bit sRGB PNG, atomically."""
    import OpenImageIO as oiio

    from ..atomic import atomic_path
    from ..textures.skintone import linear_to_encoded

    enc = np.clip(np.rint(linear_to_encoded(np.clip(linear, 0.0, 1.0), "sRGB") * 255.0), 0, 255).astype(np.uint8)
    h, w, c = enc.shape
    with atomic_path(path, suffix=".png") as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None or not out.open(str(tmp), oiio.ImageSpec(w, h, c, "uint8")):
            raise LibraryError(f"cannot write a PNG ({oiio.geterror().strip()})", path=path)
        try:
            out.write_image(np.ascontiguousarray(enc))
        finally:
            out.close()
