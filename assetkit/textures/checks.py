"""Checks of one texture set, as findings the QA command can re-run on catalogued sets.

:func:`check_headers` reads only headers (resolution, channels, bit depth); :func:`measure_set`
decodes the albedo (and mask) and computes the skin-tone statistics, raising an
:class:`~assetkit.errors.AssetkitError` for content problems; :func:`check_texture_set` runs
both and returns every problem as a :class:`Finding` instead of raising.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import AssetkitError, BadImage
from ..findings import Finding, check_finding
from . import imageio
from .mask import default_mask, gutter_threshold, mask_from_map, resample_nearest
from .skintone import SkinToneStats, encoded_to_linear, skin_tone_stats


@dataclass(frozen=True)
class SetMeasurement:
    """Headers of every map, the skin-tone statistics and where the mask came from."""

    infos: dict[str, imageio.ImageInfo]
    stats: SkinToneStats
    mask_source: str  # "map" | "region" | "alpha"
    step: int  # subsample stride the statistics used


def check_headers(maps: dict[str, Path], asset_id: str = "") -> tuple[dict[str, imageio.ImageInfo], list[Finding]]:
    """Read every map's header. Errors: unreadable maps, albedo with fewer than 3 channels,
    normal map with fewer than 3, maps whose resolution differs from the albedo's. Warning:
    8-bit displacement (visible height steps)."""
    infos: dict[str, imageio.ImageInfo] = {}
    findings: list[Finding] = []
    for role in sorted(maps):
        try:
            infos[role] = imageio.read_info(maps[role], role)
        except AssetkitError as exc:
            findings.append(
                check_finding("error", type(exc).__name__, f"{role} map: {exc.message}", asset_id, str(maps[role]))
            )
    albedo = infos.get("albedo")
    if albedo is not None and albedo.channels < 3:
        kind = "single-channel" if albedo.channels == 1 else f"{albedo.channels}-channel"
        findings.append(
            check_finding(
                "error", "BadImage", f"albedo is {kind}; an RGB or RGBA albedo is required", asset_id, str(albedo.path)
            )
        )
    normal = infos.get("normal")
    if normal is not None and normal.channels < 3:
        findings.append(
            check_finding(
                "error",
                "BadImage",
                f"normal map has {normal.channels} channel(s); 3 are required",
                asset_id,
                str(normal.path),
            )
        )
    if albedo is not None:
        for role, info in sorted(infos.items()):
            if (info.width, info.height) != (albedo.width, albedo.height):
                findings.append(
                    check_finding(
                        "error",
                        "BadImage",
                        f"maps differ in resolution: albedo is {albedo.width}x{albedo.height}, "
                        f"{role} is {info.width}x{info.height}",
                        asset_id,
                        str(info.path),
                    )
                )
    disp = infos.get("displacement")
    if disp is not None and disp.bits == 8:
        findings.append(
            check_finding(
                "warning",
                "displacement-8bit",
                "displacement map is 8-bit; heights are quantised to 256 levels (prefer 16-bit or float)",
                asset_id,
                str(disp.path),
            )
        )
    return infos, findings


def check_map_pixels(path: Path, role: str) -> None:
    """Decode every row of a data map (normal, displacement, roughness, ...), not only its
    header: a truncated file raises :class:`UnreadableFile`, NaN/Inf in a float map raises
    :class:`BadImage` with the count. Memory: one read chunk."""
    bad = 0
    for info, _, chunk in imageio.iter_rows(path, role):
        if info.is_float:
            bad += int(chunk.size - np.count_nonzero(np.isfinite(chunk)))
    if bad:
        raise BadImage(f"{role} map holds {bad:,} NaN or Inf values", path=path)


def measure_set(
    maps: dict[str, Path],
    infos: dict[str, imageio.ImageInfo] | None = None,
    region_mask: np.ndarray | None = None,
    max_pixels: int = imageio.STATS_MAX_PIXELS,
) -> SetMeasurement:
    """Decode the albedo (strided subsample) and its mask and compute :class:`SkinToneStats`.

    ``region_mask``: the library's (H, W) bool mask for this region, used when the set has no
    mask map. Raises :class:`BadImage` for an all-black albedo or a mask selecting nothing.
    """
    if "albedo" not in maps:
        raise BadImage("texture set has no albedo map")
    info, px, step = imageio.read_subsampled(maps["albedo"], "albedo", max_pixels=max_pixels)
    if info.channels < 3:
        raise BadImage("albedo has fewer than 3 channels; an RGB or RGBA albedo is required", path=info.path)
    scale = imageio.full_scale(px)
    if info.is_float and not np.isfinite(px[..., :3]).all():
        raise BadImage("albedo holds NaN or Inf values", path=info.path)
    if float(px[..., :3].max(initial=0)) <= gutter_threshold(scale, info.colour_space == "linear"):
        raise BadImage("albedo is all black", path=info.path)
    mask, source = skin_mask(maps, info, px, step, region_mask)
    linear = encoded_to_linear(px[mask][:, :3], info.colour_space)
    stats = skin_tone_stats(linear)
    all_infos = dict(infos or {})
    all_infos["albedo"] = info
    return SetMeasurement(all_infos, stats, source, step)


def skin_mask(
    maps: dict[str, Path], info: imageio.ImageInfo, pixels: np.ndarray, step: int, region_mask: np.ndarray | None = None
) -> tuple[np.ndarray, str]:
    """The (h, w) bool skin mask of an albedo subsample ``pixels`` (as read, stride ``step``)
    and its origin ("map" | "region" | "alpha"); see :mod:`assetkit.textures.mask`.
    Raises :class:`BadImage` when it selects nothing."""
    if "mask" in maps:
        _, mpx, _ = imageio.read_subsampled(maps["mask"], "mask", step=step)
        mask = mask_from_map(imageio.to_unit_float(mpx))
        if mask.shape != pixels.shape[:2]:
            raise BadImage("mask map resolution differs from the albedo's", path=maps["mask"])
        source, where = "map", "the set's mask map"
    elif region_mask is not None:
        mask = resample_nearest(region_mask, info.height, info.width, step, pixels.shape[:2])
        source, where = "region", "the library's region mask"
    else:
        mask = default_mask(pixels, info.alpha_channel, imageio.full_scale(pixels), info.colour_space == "linear")
        source, where = "alpha", "alpha > 0 and not gutter black"
    if not mask.any():
        raise BadImage(f"the skin mask ({where}) selects no pixels", path=maps.get("mask", info.path))
    return mask, source


def check_texture_set(
    maps: dict[str, Path], asset_id: str = "", region_mask: np.ndarray | None = None, decode: bool = True
) -> list[Finding]:
    """Every problem of a texture set as findings (header checks, then content if ``decode``)."""
    if "albedo" not in maps:
        return [
            check_finding(
                "error", "BadImage", "texture set has no albedo map", asset_id, str(next(iter(maps.values()), ""))
            )
        ]
    infos, findings = check_headers(maps, asset_id)
    if decode and not any(f.severity == "error" for f in findings):
        try:
            measure_set(maps, infos, region_mask)
        except AssetkitError as exc:
            findings.append(check_finding("error", type(exc).__name__, exc.message, asset_id, exc.path or ""))
    return findings
