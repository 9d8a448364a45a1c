"""One pass over a decoded latlong map: every texel checked, the lighting statistics
(:class:`~.latlong.EnvStats`) and the tone-mapped thumbnail, with no full-size float32 copy.

The map is visited in blocks of rows (:data:`BLOCK_TEXELS`, cache-sized). Each block is widened
to float32 into one reused buffer (float16 exactly, by a bit shift: :func:`widen`) and, while it
is in cache, gives its luminance (kept, (H, W) float32, for the dominant-light search), the
luminance's maximum, the sums of Y per row and grid column, and the texels the thumbnail
samples. Every reduction is per row or per (row, grid column), so the block size changes no bit:
the same map gives the same statistics and thumbnail for any block size, and a float16 map the
same as its float32 widening.

The statistics are float64 from those per-row sums: ``∫ Y dΩ = (2 pi / W) sum_v band_v sum_u
Y_vu`` with the exact band solid angles of :func:`~.latlong.row_geometry`; the dominant light
starts from the brightest cell of a ~32 x 64 grid of ``Y dΩ`` and visits only the texels its
cone can reach.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import BadImage
from .latlong import CONE_DEG, LUMA, THUMB_SIZE, BadTexels, EnvStats, MapHeader, MapReader, row_geometry

BLOCK_TEXELS = 1 << 17  # texels per block of rows: 1.5 MiB of float32 RGB, cache-sized
GRID = (32, 64)  # rows, columns of the grid the dominant-light search starts from
# Texel centres on the cone's edge count as inside whatever the rounding: when 10° is a whole number
# of rows (H a multiple of 18) whole rows of them lie exactly on it.
COS_CONE = math.cos(math.radians(CONE_DEG)) - 1e-12

_HALF_TO_FLOAT = np.float32(2.0**112)  # 2^(127 - 15): float32 exponent bias over float16's
_HALF_SPECIAL = 0x7C00  # float16 bits at or above this: sign set (negative, -0) or exponent all ones (Inf, NaN)


@dataclass(frozen=True)
class _Grid:
    """The coarse grid: cells of ``bh`` rows x ``bw`` columns starting at ``row_starts`` x
    ``col_starts``; the last row and column of cells also hold the ``h % bh`` / ``w % bw``
    remainder, so every texel is in one cell."""

    h: int
    w: int
    bh: int
    bw: int
    row_starts: np.ndarray
    col_starts: np.ndarray

    @classmethod
    def of(cls, h: int, w: int) -> _Grid:
        bh, bw = max(1, h // GRID[0]), max(1, w // GRID[1])
        return cls(h, w, bh, bw, np.arange(h // bh) * bh, np.arange(w // bw) * bw)

    def cell(self, i: int, j: int) -> tuple[int, int, int, int]:
        """Rows ``[v0, v1)`` and columns ``[u0, u1)`` of cell ``(i, j)``."""
        last_i, last_j = i == self.row_starts.size - 1, j == self.col_starts.size - 1
        return (
            i * self.bh,
            self.h if last_i else (i + 1) * self.bh,
            j * self.bw,
            self.w if last_j else (j + 1) * self.bw,
        )


@dataclass(frozen=True)
class _Thumb:
    """The texels a thumbnail averages: a ``ky x kx`` grid of texels (every ``fy // ky``-th row
    and column) inside each thumbnail pixel's ``fy x fx`` footprint (rows, cols sorted)."""

    rows: np.ndarray
    cols: np.ndarray
    size: tuple[int, int]  # width, height
    ky: int
    kx: int
    col_index: slice | np.ndarray  # ``cols`` as a slice when evenly spaced

    @classmethod
    def of(cls, h: int, w: int, size: tuple[int, int] = THUMB_SIZE) -> _Thumb:
        tw, th = size
        fy, fx = max(1, h // th), max(1, w // tw)
        # 4 x 4 texels per thumbnail pixel (not all fy x fx): a preview, 16x cheaper on a 2K map;
        # anything a texel or more across (a sun) still shows.
        sy, sx = max(1, fy // 4), max(1, fx // 4)
        ky, kx = fy // sy, fx // sx
        rows = (np.arange(th)[:, None] * fy + np.arange(ky) * sy).ravel()
        cols = (np.arange(tw)[:, None] * fx + np.arange(kx) * sx).ravel()
        cols = np.minimum(cols, w - 1)
        return cls(np.minimum(rows, h - 1), cols, size, ky, kx, _as_slice(cols))

    def take(self, block: np.ndarray, r0: int, out: np.ndarray) -> None:
        """Copy the sampled texels of ``block`` (float32 rows ``r0 ..``) into ``out`` (its rows of
        the (len(rows), len(cols), 3) sample)."""
        i0, i1 = (int(i) for i in np.searchsorted(self.rows, (r0, r0 + block.shape[0])))
        if i1 <= i0:
            return
        # Texels as 12-byte items: numpy copies them one by one instead of 3 floats at a time (3x faster)
        src, dst = _texels(block), _texels(out[i0:i1])
        rows, cols = _as_slice(self.rows[i0:i1] - r0), self.col_index
        if isinstance(rows, slice) and isinstance(cols, slice):  # evenly spaced: a strided copy
            dst[...] = src[rows, cols]
        else:
            dst[...] = src[np.asarray(self.rows[i0:i1] - r0)[:, None], self.cols]

    def tone_map(self, sample: np.ndarray) -> np.ndarray:
        """(th, tw, 3) uint8 sRGB from the (len(rows), len(cols), 3) float32 sample: averaged per
        thumbnail pixel, exposed so the mean luminance maps to 0.18, Reinhard ``x / (1 + x)``,
        then the sRGB curve."""
        tw, th = self.size
        rows = sample.reshape(th, self.ky, tw * self.kx, 3).sum(axis=1)  # contiguous sums: fast
        small = rows.reshape(th, tw, self.kx, 3).sum(axis=2).astype(np.float64) / (self.ky * self.kx)
        mean = float((small @ LUMA.astype(np.float64)).mean())
        x = small * (0.18 / mean if mean > 0 else 1.0)
        x = x / (1.0 + x)
        srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
        return np.clip(np.rint(srgb * 255), 0, 255).astype(np.uint8)


def measure_map(pixels: np.ndarray, path: Path | None = None) -> tuple[EnvStats, np.ndarray]:
    """Check and measure (H, W, 3) float16 or float32 linear RGB: ``(stats, thumbnail (64, 128,
    3) uint8 sRGB)``, as :func:`measure_blocks` of its blocks of :func:`block_rows` rows."""
    h, w = pixels.shape[:2]
    step = block_rows(w)
    return measure_blocks((pixels[r0 : r0 + step] for r0 in range(0, h, step)), h, w, path)


def measure_file(path: Path, named: Path | None = None) -> tuple[MapHeader, EnvStats, np.ndarray]:
    """Decode, check and measure a map file: ``(header, stats, thumbnail)``; errors name
    ``named`` (e.g. the source of a stored copy) when given.

    Each block of rows is measured as soon as it is decoded, while in cache: the same CPU for
    decoding as one whole-image read, and the map is never whole in memory."""
    with MapReader(path, named) as reader:
        h = reader.header
        stats, thumbnail = measure_blocks(reader.blocks(block_rows(h.width)), h.height, h.width, reader.named)
    return h, stats, thumbnail


def block_rows(width: int) -> int:
    """Rows per block for a map ``width`` texels wide (:data:`BLOCK_TEXELS`)."""
    return max(1, BLOCK_TEXELS // width)


def measure_blocks(
    blocks: Iterable[np.ndarray], h: int, w: int, path: Path | None = None
) -> tuple[EnvStats, np.ndarray]:
    """Check and measure an H x W map given top to bottom as blocks of rows ((n, W, 3) float16
    or float32 linear RGB, any n; :meth:`.latlong.MapReader.blocks` decodes them): ``(stats,
    thumbnail (64, 128, 3) uint8 sRGB)``.

    Raises :class:`BadImage` for NaN, Inf or negative texels (counted and located, as
    :func:`~.latlong.check_texels` words it). The result is bit for bit the same for any block
    sizes and for a float16 map and its float32 widening (see the module docstring)."""
    grid, thumb = _Grid.of(h, w), _Thumb.of(h, w)
    lum = np.empty((h, w), np.float32)
    partial = np.empty((h, grid.col_starts.size), np.float32)  # sum of Y per row and grid column
    sample = np.empty((thumb.rows.size, thumb.cols.size, 3), np.float32)
    buf = np.empty((0, w, 3), np.float32)
    bad = BadTexels()
    hi, r0 = -math.inf, 0
    with np.errstate(over="ignore", invalid="ignore"):  # a bad map is reported below, texel by texel
        for pixels in blocks:
            r1 = r0 + pixels.shape[0]
            if buf.shape[0] < pixels.shape[0]:
                buf = np.empty((pixels.shape[0], w, 3), np.float32)
            block, lb = buf[: r1 - r0], lum[r0:r1]
            clean = widen(pixels, block)
            np.matmul(block, LUMA, out=lb)
            hi = max(hi, float(lb.max()))
            np.add.reduceat(lb, grid.col_starts, axis=1, out=partial[r0:r1])
            # A NaN or Inf in any channel makes its texel's luminance, and so the sums, non-finite.
            if not clean and not (float(block.min()) >= 0 and bool(np.isfinite(partial[r0:r1]).all())):
                bad.add(block, r0)
            thumb.take(block, r0, sample)
            r0 = r1
    if r0 != h:
        raise BadImage(f"map gave {r0} rows, its header {h}", path=path)
    bad.raise_any(path)
    row_sum = partial.sum(axis=1, dtype=np.float64)
    if not bool(np.isfinite(row_sum).all()):
        raise BadImage("texel values so large that their sums overflow float32; radiance must be finite", path=path)
    return _stats(lum, row_sum, partial, grid, hi), thumb.tone_map(sample)


def compute_stats(rgb: np.ndarray) -> EnvStats:
    """:class:`~.latlong.EnvStats` of (H, W, 3) float16/float32 linear RGB (:func:`measure_map`)."""
    return measure_map(rgb)[0]


def tone_map(rgb: np.ndarray, size: tuple[int, int] = THUMB_SIZE) -> np.ndarray:
    """The (size[1], size[0], 3) uint8 sRGB thumbnail :func:`measure_map` gives, of a whole
    (H, W, 3) float16/float32 map (checked or not)."""
    thumb = _Thumb.of(rgb.shape[0], rgb.shape[1], size)
    return thumb.tone_map(rgb[thumb.rows[:, None], thumb.cols].astype(np.float32))


def widen(src: np.ndarray, out: np.ndarray) -> bool:
    """Copy float16 or float32 ``src`` into float32 ``out`` exactly; True if ``src`` is float16
    and known finite and non-negative (no further check needed).

    numpy's float16 cast is scalar (about 1 ns a value); for non-negative finite halves the
    float32 bits are the half's bits shifted left 13 and scaled by 2^112 (exact, subnormals
    included), two vectorised passes after a max over the bits. A block holding any sign bit,
    Inf or NaN takes numpy's cast, so the checks see exactly those values."""
    if src.dtype != np.float16:
        np.copyto(out, src)
        return False
    bits = src.view(np.uint16)
    if int(bits.max()) >= _HALF_SPECIAL:
        np.copyto(out, src)
        return False
    ubits = out.view(np.uint32)
    np.copyto(ubits, bits)
    np.left_shift(ubits, 13, out=ubits)
    np.multiply(out, _HALF_TO_FLOAT, out=out)
    return True


def _texels(rgb: np.ndarray) -> np.ndarray:
    """A contiguous (n, W, 3) float32 array viewed as (n, W) items of 12 bytes (one per texel)."""
    return rgb.view(np.dtype((np.void, 12))).reshape(rgb.shape[:2])


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """``index`` (sorted, non-empty) as the slice it equals when evenly spaced, else itself."""
    if index.size == 1:
        return slice(int(index[0]), int(index[0]) + 1)
    step = int(index[1] - index[0])
    if step > 0 and bool((np.diff(index) == step).all()):
        return slice(int(index[0]), int(index[-1]) + 1, step)
    return index


def _stats(lum: np.ndarray, row_sum: np.ndarray, partial: np.ndarray, grid: _Grid, max_luminance: float) -> EnvStats:
    """:class:`EnvStats` from the luminance (H, W), its float64 row sums and the (H, grid
    columns) float32 sums of Y per row and grid column."""
    h, w = lum.shape
    _, band, cos_band = row_geometry(h)
    dlon = 2 * np.pi / w
    energy_total = float((row_sum * band).sum()) * dlon
    illuminance = float((row_sum * cos_band).sum()) * dlon
    half = h // 2
    upper = float((row_sum[:half] * band[:half]).sum()) * dlon
    if h % 2:  # the middle row straddles the horizon: half of it is above
        upper += 0.5 * float(row_sum[half] * band[half]) * dlon
    cells = np.add.reduceat(partial * band[:, None], grid.row_starts, axis=0)  # Y dΩ / dlon per grid cell
    direction, share = _dominant(lum, band, dlon, energy_total, cells, grid)
    return EnvStats(
        mean_luminance=energy_total / (4 * np.pi),
        illuminance_up=illuminance,
        dominant_direction=direction,
        dominant_share=share,
        max_luminance=max_luminance,
        upper_share=upper / energy_total if energy_total > 0 else 0.0,
    )


def _dominant(
    lum: np.ndarray, band: np.ndarray, dlon: float, total: float, cells: np.ndarray, grid: _Grid
) -> tuple[tuple[float, float, float], float]:
    """Energy-weighted direction and energy share of the brightest :data:`~.latlong.CONE_DEG` cone.

    The cone's axis starts at the energy centroid of the brightest grid cell (energy = Y dΩ, so
    a hot polar texel does not win by its tiny solid angle), then moves to the energy centroid
    inside the cone, twice. Only the texels the cone can reach are visited."""
    h, w = lum.shape
    if total <= 0:
        return (0.0, 1.0, 0.0), 0.0
    i, j = (int(k) for k in np.unravel_index(int(np.argmax(cells)), cells.shape))
    v0, v1, u0, u1 = grid.cell(i, j)
    axis = _energy_moment(lum, band, v0, v1, np.arange(u0, u1), None)[0]
    share = 0.0
    for _ in range(2):  # the second pass re-centres the cone on its own energy centroid
        axis = axis / (np.linalg.norm(axis) or 1.0)
        v0, v1, cols = _cone_window(axis, h, w)
        centroid, e_in = _energy_moment(lum, band, v0, v1, cols, axis)
        share = e_in * dlon / total
        if not np.any(centroid):
            break
        axis = centroid
    axis = axis / (np.linalg.norm(axis) or 1.0)
    return (float(axis[0]), float(axis[1]), float(axis[2])), share


def _cone_window(axis: np.ndarray, h: int, w: int) -> tuple[int, int, np.ndarray]:
    """Rows ``[v0, v1)`` and the columns (sorted) holding every texel centre within the cone
    about unit ``axis`` (plus a texel's diagonal, so no edge texel is missed)."""
    lat = math.asin(float(np.clip(axis[1], -1, 1)))
    lon = math.atan2(float(axis[0]), float(axis[2]))
    reach = math.radians(CONE_DEG) + 2 * math.pi / h
    v0 = max(0, int(math.floor((0.5 - (lat + reach) / math.pi) * h)))
    v1 = min(h, int(math.ceil((0.5 - (lat - reach) / math.pi) * h)) + 1)
    c = math.cos(lat)
    if not (c > math.sin(reach) and v0 > 0 and v1 < h):  # a pole inside: every longitude
        return v0, v1, np.arange(w)
    half = math.asin(math.sin(reach) / c) + 2 * math.pi / w
    u_mid = (0.5 - lon / (2 * math.pi)) * w - 0.5
    dlon = 2 * math.pi / w
    cols = np.arange(int(math.floor(u_mid - half / dlon)), int(math.ceil(u_mid + half / dlon)) + 1) % w
    return v0, v1, np.unique(cols)


def _energy_moment(
    lum: np.ndarray, band: np.ndarray, v0: int, v1: int, cols: np.ndarray, axis: np.ndarray | None
) -> tuple[np.ndarray, float]:
    """``(sum of d Y band, sum of Y band)`` over rows ``[v0, v1)`` x ``cols`` (inside the cone
    about ``axis`` if given): (3,) float64 and a float, per unit of longitude.

    Directions are separable, ``d = (cos lat sin lon, sin lat, cos lat cos lon)``: per-row and
    per-column trigonometry, and sums as numpy reductions (fixed order, no BLAS)."""
    h, w = lum.shape
    lat = np.pi * (0.5 - (np.arange(v0, v1) + 0.5) / h)
    lon = 2 * np.pi * (0.5 - (cols + 0.5) / w)
    cos_lat, sin_lat, sin_lon, cos_lon = np.cos(lat), np.sin(lat), np.sin(lon), np.cos(lon)
    e = lum[v0:v1][:, cols].astype(np.float64)
    e *= band[v0:v1, None]
    if axis is not None:
        cos_angle = np.multiply.outer(cos_lat, axis[0] * sin_lon + axis[2] * cos_lon)
        cos_angle += (axis[1] * sin_lat)[:, None]
        e *= cos_angle >= COS_CONE
    per_row = e.sum(axis=1)
    moment = np.array(
        [
            float((cos_lat * (e * sin_lon).sum(axis=1)).sum()),
            float((sin_lat * per_row).sum()),
            float((cos_lat * (e * cos_lon).sum(axis=1)).sum()),
        ]
    )
    return moment, float(per_row.sum())
