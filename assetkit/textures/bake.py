"""``bake-skin``: write a body albedo with the face's skin tone baked in.

The body albedo is streamed in row chunks (bounded memory at 8K): encoded -> linear sRGB ->
CIELAB, ``Lab' = scale * Lab + offset`` (:mod:`assetkit.textures.transfer`), back to linear
and to the file's encoding, quantised to the source's pixel type. Resolution, channel count,
bit depth and the colour-space tag are kept; alpha is copied unchanged. The result is then
measured over the body's own skin mask and compared with the face: the masked Lab mean should
be within 1 ΔE2000 of the face's and each channel's std within 5%. For integer outputs the scale
first aims at the face's variance minus the rounding variance the output's bit depth adds
(:func:`quantisation_variance_lab`), then is refined by simulating the bake on the measured
pixels (:func:`_refine`): dark tones vary by about one code step, so rounding is part of the
result. Clipping at the encodable range can still defeat extreme pairs, which the result reports.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..atomic import atomic_path
from ..errors import BadArgument, UnreadableFile
from ..library import Library
from . import imageio
from .catalog import TextureCatalog, TextureEntry, read_catalog
from .checks import skin_mask
from .delta import ciede2000_delta
from .mask import mask_from_map
from .skintone import encoded_to_linear, lab_to_linear, linear_to_encoded, linear_to_lab, skin_tone_stats
from .transfer import ADJUST_SPACE, apply_transfer, lab_transfer

BAKE_CHUNK_PIXELS = 1 << 20  # pixels per processed chunk (float64 temporaries ~100 MB)
# Pixel formats each output extension stores without conversion.
_FORMATS_BY_EXT = {
    ".png": ("uint8", "uint16"),
    ".tif": ("uint8", "uint16", "half", "float"),
    ".tiff": ("uint8", "uint16", "half", "float"),
    ".exr": ("half", "float"),
    ".jpg": ("uint8",),
    ".jpeg": ("uint8",),
}
TARGET_DELTA_E = 1.0
TARGET_STD_RATIO = 0.05


@dataclass(frozen=True)
class BakeResult:
    """What ``bake-skin`` wrote and how close the baked tone is to the face's."""

    out: str
    face_texture: str
    body_texture: str
    adjust_space: str
    adjust_scale: tuple[float, float, float]
    adjust_offset: tuple[float, float, float]
    width: int
    height: int
    pixel_format: str
    colour_space: str
    delta_e2000_before: float
    delta_e2000_after: float
    std_rel_error_after: tuple[float, float, float]  # |std_baked / std_face - 1| per L*, a*, b*
    meets_target: bool

    def to_dict(self) -> dict:
        return asdict(self)


def _entry(catalog: TextureCatalog, texture_id: str, region: str) -> TextureEntry:
    if "/" not in texture_id:
        texture_id = f"{region}/{texture_id}"
    e = catalog.entries.get(texture_id)
    if e is None:
        raise BadArgument(f"no texture {texture_id!r} in the library (ids look like {region}/<name>)")
    if e.region != region:
        raise BadArgument(f"{texture_id!r} is a {e.region} texture; expected a {region} texture")
    return e


def _quantise(values: np.ndarray, pixel_format: str) -> np.ndarray:
    if pixel_format == "uint8":
        return np.clip(np.rint(values * 255.0), 0, 255).astype(np.uint8)
    if pixel_format == "uint16":
        return np.clip(np.rint(values * 65535.0), 0, 65535).astype(np.uint16)
    return values.astype(np.float32)


def _region_mask(library: Library, catalog: TextureCatalog, region: str) -> np.ndarray | None:
    if region not in catalog.region_masks:
        return None
    _, px = imageio.read_full(library.root / catalog.region_masks[region][0], "mask")
    return mask_from_map(imageio.to_unit_float(px))


def quantisation_variance_lab(lab_mean: npt.ArrayLike, colour_space: str, bits: int) -> np.ndarray:
    """(3,) variance per CIELAB channel that rounding to ``bits``-bit codes adds at ``lab_mean``.

    Each encoded channel gains uniform rounding noise of variance ``step^2 / 12``; it reaches
    L*, a*, b* through the Jacobian of encoded -> Lab at the tone (central differences)."""
    step = 1.0 / (2**bits - 1)
    enc = linear_to_encoded(lab_to_linear(np.asarray(lab_mean, dtype=np.float64)), colour_space)
    jac = np.empty((3, 3))
    for c in range(3):
        lo, hi = enc.copy(), enc.copy()
        lo[c] -= step / 2
        hi[c] += step / 2
        jac[:, c] = (
            linear_to_lab(encoded_to_linear_float(hi, colour_space))
            - linear_to_lab(encoded_to_linear_float(lo, colour_space))
        ) / step
    return (jac**2).sum(axis=1) * step**2 / 12.0


def encoded_to_linear_float(enc: np.ndarray, colour_space: str) -> np.ndarray:
    """Linear RGB of unquantised encoded values (3,) (float; no lookup table)."""
    if colour_space == "sRGB":
        from .skintone import _colour

        return np.asarray(_colour().cctf_decoding(np.clip(enc, 0.0, None), function="sRGB"), dtype=np.float64)
    return np.asarray(enc, dtype=np.float64)


def _triple(values: np.ndarray) -> tuple[float, float, float]:
    a, b, c = (float(v) for v in values)
    return a, b, c


def bake_skin(library: Library, face_id: str, body_id: str, out: str | Path) -> BakeResult:
    """Write ``out``: body ``body_id``'s albedo adjusted to face ``face_id``'s skin tone."""
    import OpenImageIO as oiio

    catalog = read_catalog(library)
    face = _entry(catalog, face_id, "face")
    body = _entry(catalog, body_id, "body")
    scale, offset = lab_transfer(face.stats.lab_mean, face.stats.lab_std, body.stats.lab_mean, body.stats.lab_std)
    src = library.root / body.maps["albedo"].file
    out = Path(out)
    if out.suffix.lower() not in imageio.EXTENSIONS:
        raise BadArgument(f"--out must end in one of {' '.join(sorted(imageio.EXTENSIONS))}, got {out.name!r}")
    info = imageio.read_info(src, "albedo")
    if not info.is_float:
        # Re-quantising the result adds rounding noise on top of the scaled texture: aim the
        # scaled std at sqrt(face_var - q_var) so that the written map's std is the face's
        # (for dark tones q is a sizeable part of the face's own variation).
        q_var = quantisation_variance_lab(face.stats.lab_mean, info.colour_space, info.bits)
        face_var = np.asarray(face.stats.lab_std, dtype=np.float64) ** 2
        target = np.sqrt(np.maximum(face_var - q_var, 0.25 * face_var))
        scale, offset = lab_transfer(face.stats.lab_mean, target, body.stats.lab_mean, body.stats.lab_std)
        scale, offset = _refine(_masked_pixels(library, catalog, body), info, face, scale, offset)
    holds = _FORMATS_BY_EXT[out.suffix.lower()]
    if info.pixel_format not in holds:
        raise BadArgument(
            f"the body albedo is {info.pixel_format}; {out.suffix} cannot keep that bit depth "
            f"(use {' or '.join(e for e, f in _FORMATS_BY_EXT.items() if info.pixel_format in f)})"
        )
    rows = max(1, BAKE_CHUNK_PIXELS // max(info.width, 1))
    with atomic_path(out) as tmp:
        spec = oiio.ImageSpec(info.width, info.height, info.channels, info.pixel_format)
        spec.attribute("oiio:UnassociatedAlpha", 1)  # straight alpha in, straight alpha out
        if info.tagged_colour_space:
            spec.attribute("oiio:ColorSpace", info.tagged_colour_space)
        spec.attribute(
            "ImageDescription", f"assetkit bake-skin: {body.texture_id} adjusted to {face.texture_id} in {ADJUST_SPACE}"
        )
        writer = oiio.ImageOutput.create(str(tmp))
        if writer is None or not writer.open(str(tmp), spec):
            raise UnreadableFile(f"cannot write the baked albedo ({oiio.geterror().strip()})", path=out)
        try:
            for _, y0, chunk in imageio.iter_rows(src, "albedo", rows_per_chunk=rows):
                pixels = _transform(chunk, info, scale, offset)
                if not writer.write_scanlines(y0, y0 + chunk.shape[0], 0, np.ascontiguousarray(pixels)):
                    raise UnreadableFile(f"write failed ({writer.geterror().strip()})", path=out)
        finally:
            writer.close()
    after = _measure_against(library, catalog, body, out)
    de_after = float(ciede2000_delta(after.lab_mean, face.stats.lab_mean))
    de_before = float(ciede2000_delta(body.stats.lab_mean, face.stats.lab_mean))
    std_err = tuple(
        abs(a / f - 1.0) if f > 0 else abs(a) for a, f in zip(after.lab_std, face.stats.lab_std, strict=True)
    )
    return BakeResult(
        out=str(out),
        face_texture=face.texture_id,
        body_texture=body.texture_id,
        adjust_space=ADJUST_SPACE,
        adjust_scale=_triple(scale),
        adjust_offset=_triple(offset),
        width=info.width,
        height=info.height,
        pixel_format=info.pixel_format,
        colour_space=info.colour_space,
        delta_e2000_before=de_before,
        delta_e2000_after=de_after,
        std_rel_error_after=std_err,
        meets_target=bool(de_after <= TARGET_DELTA_E and max(std_err) <= TARGET_STD_RATIO),
    )


def _transform(chunk: np.ndarray, info, scale: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Encoded pixels (..., C) -> adjusted pixels in the file's type: decode, Lab transfer,
    re-encode, quantise; alpha and extra channels pass through."""
    lin = encoded_to_linear(chunk, info.colour_space)
    new_lin = lab_to_linear(apply_transfer(linear_to_lab(lin[..., :3]), scale, offset))
    enc = linear_to_encoded(np.clip(new_lin, 0.0, None), info.colour_space)
    if not info.is_float:
        enc = np.clip(enc, 0.0, 1.0)
    res = np.empty(chunk.shape, dtype=np.float64)
    res[..., :3] = enc
    if info.channels > 3:
        res[..., 3:] = imageio.to_unit_float(chunk[..., 3:])
    return _quantise(res, info.pixel_format)


def _refine(masked: np.ndarray, info, face, scale: np.ndarray, offset: np.ndarray, rounds: int = 16):
    """Correct ``scale``/``offset`` by simulating the bake on the body's masked pixels (n, C).

    Rounding and clipping make the written statistics differ from the transfer's model; damped
    fixed-point steps (std ratio into the scale, mean difference into the offset) on exactly the
    pixels the result is measured on close the gap where it can be closed. The best iterate is
    kept, so the refinement never ends worse than it started."""
    face_mean = np.asarray(face.stats.lab_mean, dtype=np.float64)
    face_std = np.asarray(face.stats.lab_std, dtype=np.float64)
    body_mean = np.asarray(skin_tone_stats(encoded_to_linear(masked[:, :3], info.colour_space)).lab_mean)
    best: tuple[float, np.ndarray, np.ndarray] | None = None
    for _ in range(rounds):
        got = skin_tone_stats(encoded_to_linear(_transform(masked, info, scale, offset)[:, :3], info.colour_space))
        std, mean = np.asarray(got.lab_std), np.asarray(got.lab_mean)
        err = np.abs(std / np.maximum(face_std, 1e-9) - 1.0)
        score = max(float(err.max()) / TARGET_STD_RATIO, float(ciede2000_delta(mean, face_mean)) / TARGET_DELTA_E)
        if best is None or score < best[0]:
            best = (score, scale, offset)
        if score <= 0.25:
            break
        ratio = np.where(std > 1e-9, face_std / np.maximum(std, 1e-9), 1.0)
        new_scale = scale * np.sqrt(np.clip(ratio, 0.25, 4.0))  # damped: rounding makes std(s) jumpy
        # Keep the body's mean mapped where it was, then shift by the remaining mean error.
        offset = offset + (scale - new_scale) * body_mean + 0.5 * (face_mean - mean)
        scale = new_scale
    if best is None:  # rounds >= 1 always scores once
        raise ValueError("_refine needs rounds >= 1")
    return best[1], best[2]


def _body_mask(library: Library, catalog: TextureCatalog, body: TextureEntry):
    """The body albedo's statistics subsample and its skin mask: (info, pixels (h, w, C), mask (h, w), step)."""
    src = library.root / body.maps["albedo"].file
    info, px, step = imageio.read_subsampled(src, "albedo", step=body.stats_step)
    maps = {"albedo": src}
    if body.mask_source == "map" and "mask" in body.maps:
        maps["mask"] = library.root / body.maps["mask"].file
    region = _region_mask(library, catalog, body.region) if body.mask_source == "region" else None
    mask, _ = skin_mask(maps, info, px, step, region)
    return info, px, mask, step


def _masked_pixels(library: Library, catalog: TextureCatalog, body: TextureEntry) -> np.ndarray:
    """The body's skin pixels (n, C) the statistics (and so the bake's check) are computed on."""
    _, px, mask, _ = _body_mask(library, catalog, body)
    return px[mask]


def _measure_against(library: Library, catalog: TextureCatalog, body: TextureEntry, baked: Path):
    """Skin-tone statistics of ``baked`` over the body's original skin mask (same subsample)."""
    info, _, mask, step = _body_mask(library, catalog, body)
    _, bpx, _ = imageio.read_subsampled(baked, "albedo", step=step)
    return skin_tone_stats(encoded_to_linear(bpx[mask][:, :3], info.colour_space))
