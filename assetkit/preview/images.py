"""Small pictures of assets for the QA report and the catalog browser, as 8-bit RGB arrays.

- :func:`map_thumbnail`: an albedo (sRGB shown as is, linear encoded to sRGB) or a data map
  (displacement, roughness: stretched min..max to grey, so a 1 mm relief is visible);
- :func:`coverage_over_layout`: a garment's coverage cells (orange) over the body's UV layout
  (the skin region mask, grey), both in image orientation (row 0 = v = 1);
- :func:`mesh_drawing`: an accessory mesh, flat-shaded triangles front and side;
- :func:`png_bytes`: PNG bytes with no timestamp, so the same pixels give the same file.

Every function returns None for a file it cannot read: the file is a QA finding already, and
a page lacks only its picture.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

COVERAGE_COLOUR = np.array([235, 120, 30], dtype=np.float64)
LAYOUT_BACKGROUND = 245
LAYOUT_SKIN = 190


def png_bytes(rgb8: np.ndarray) -> bytes:
    """PNG of an (H, W, 3) uint8 array."""
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb8, dtype=np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def _resized(path: Path, size: int) -> np.ndarray | None:
    """(h, w, C) float32 pixels of an image file resized so its longer side is ``size``."""
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        return None
    spec = buf.spec()
    scale = size / max(spec.width, spec.height, 1)
    w, h = max(1, round(spec.width * scale)), max(1, round(spec.height * scale))
    # A box filter averages each output pixel's footprint: alias-free for thumbnails and ~15x
    # faster than the default wide Lanczos (0.12 s for a 256 px map).
    small = oiio.ImageBufAlgo.resize(buf, filtername="box", roi=oiio.ROI(0, w, 0, h, 0, 1, 0, spec.nchannels))
    px = small.get_pixels(oiio.FLOAT)
    if px is None or px.size == 0:
        return None
    return np.nan_to_num(np.asarray(px, np.float32).reshape(h, w, -1), nan=0.0, posinf=0.0, neginf=0.0)


def encode_srgb(linear: np.ndarray) -> np.ndarray:
    """Linear values in [0, 1] to sRGB-encoded ones (IEC 61966-2-1)."""
    x = np.clip(linear, 0.0, None)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def map_thumbnail(path: str | Path, kind: str = "colour", colour_space: str = "sRGB", size: int = 96):
    """(h, w, 3) uint8 thumbnail of a map, longer side ``size``, or None if unreadable.

    ``kind="colour"``: the first three channels, encoded to sRGB when ``colour_space`` is
    ``linear``; ``kind="scalar"``: the first channel stretched from its min to its max.
    """
    try:
        px = _resized(Path(path), size)
    except Exception:  # OIIO raises RuntimeError variants for damaged files
        return None
    if px is None:
        return None
    if kind == "scalar":
        v = px[..., 0].astype(np.float64)
        lo, hi = float(v.min()), float(v.max())
        v = (v - lo) / (hi - lo) if hi > lo else np.full_like(v, 0.5)
        rgb = np.repeat(v[..., None], 3, axis=2)
    else:
        rgb = px[..., :3] if px.shape[2] >= 3 else np.repeat(px[..., :1], 3, axis=2)
        if colour_space == "linear":
            rgb = encode_srgb(rgb)
    return np.clip(np.rint(rgb * 255.0), 0, 255).astype(np.uint8)


def layout_mask(path: str | Path | None, size: int = 128) -> np.ndarray | None:
    """The body's UV layout as a bool (size, size) mask from a skin region mask file, or None."""
    if path is None:
        return None
    try:
        px = _resized(Path(path), size)
    except Exception:
        return None
    if px is None:
        return None
    mask = px[..., 0] > 0.5
    if mask.shape != (size, size):  # a non-square mask: stretch to the UV square
        img = Image.fromarray(mask.astype(np.uint8) * 255).resize((size, size), Image.Resampling.NEAREST)
        mask = np.asarray(img) > 127
    return mask


def coverage_over_layout(coverage: np.ndarray, layout: np.ndarray | None, size: int = 128) -> np.ndarray:
    """(size, size, 3) uint8: the coverage fractions (S, S) uint8 in orange over ``layout``
    (bool (size, size), the body's UV islands in grey; plain background when None)."""
    base = np.full((size, size), float(LAYOUT_BACKGROUND))
    if layout is not None:
        if layout.shape != (size, size):
            img = Image.fromarray(layout.astype(np.uint8) * 255).resize((size, size), Image.Resampling.NEAREST)
            layout = np.asarray(img) > 127
        base[layout] = LAYOUT_SKIN
    rgb = np.repeat(base[..., None], 3, axis=2)
    reps = max(1, size // coverage.shape[0])
    alpha = np.kron(coverage.astype(np.float64) / 255.0, np.ones((reps, reps)))[:size, :size, None]
    if alpha.shape[:2] != (size, size):  # coverage grids that do not divide the size
        img = Image.fromarray(coverage).resize((size, size), Image.Resampling.NEAREST)
        alpha = (np.asarray(img, dtype=np.float64) / 255.0)[..., None]
    out = rgb * (1 - 0.85 * alpha) + COVERAGE_COLOUR * 0.85 * alpha
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def _rotation(yaw_deg: float, pitch_deg: float) -> np.ndarray:
    """Turn about +y by ``yaw``, then tilt about +x by ``pitch`` (the top toward the viewer)."""
    a, b = np.radians(yaw_deg), np.radians(pitch_deg)
    ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    return rx @ ry


MESH_VIEWS = {"front": _rotation(0.0, 0.0), "three-quarter": _rotation(-40.0, 25.0)}


def mesh_drawing(points: np.ndarray, faces: np.ndarray, size: int = 96) -> np.ndarray:
    """(size, 2 * size, 3) uint8: a mesh (points (V, 3) metres, y up, +z forward; faces (F, 3))
    drawn front (from +z) and three-quarter (from front-left and above), orthographic, one
    scale for both; triangles flat-shaded by their normal (two-sided), far ones first."""
    pts = np.asarray(points, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    image = Image.new("RGB", (2 * size, size), (255, 255, 255))
    draw = ImageDraw.Draw(image)
    span = max(float(np.ptp(pts, axis=0).max()), 1e-9)
    scale = 0.8 * size / span
    centre = (pts.min(axis=0) + pts.max(axis=0)) / 2
    for k, rot in enumerate(MESH_VIEWS.values()):
        tri = ((pts - centre) @ rot.T)[faces]  # (F, 3, 3), viewer on +z
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
        shade = 0.3 + 0.7 * np.abs(normal[:, 2])
        x = k * size + size / 2 + tri[..., 0] * scale
        y = size / 2 - tri[..., 1] * scale
        for f in np.argsort(tri[..., 2].mean(axis=1), kind="stable"):
            g = int(55 + 175 * shade[f])
            draw.polygon([(x[f, i], y[f, i]) for i in range(3)], fill=(g, g, min(255, g + 25)))
    return np.asarray(image)


def hair_colour(melanin: float, redness: float) -> tuple[int, int, int]:
    """An approximate display colour (8-bit sRGB) for principled-hair melanin and redness in [0, 1]:
    blond at no melanin to near-black at full, pulled toward red-brown by ``redness``."""
    m = float(np.clip(melanin, 0.0, 1.0))
    r = float(np.clip(redness, 0.0, 1.0))
    blond, black, red = np.array([226, 196, 140.0]), np.array([28, 22, 18.0]), np.array([150, 62, 30.0])
    base = blond + (black - blond) * m**0.6
    out = base + (red - base) * r * (1 - m) ** 0.5
    return tuple(int(v) for v in np.clip(np.rint(out), 0, 255))  # type: ignore[return-value]


def curves_drawing(strands: list[np.ndarray], colour: tuple[int, int, int], size: int = 96) -> np.ndarray:
    """(size, 2 * size, 3) uint8: hair strands (each (n, 3) metres, head frame, y up, +z forward)
    drawn as polylines front (from +z) and side (from -x, facing right), one scale for both."""
    image = Image.new("RGB", (2 * size, size), (255, 255, 255))
    if not strands:
        return np.asarray(image)
    draw = ImageDraw.Draw(image)
    allp = np.concatenate(strands)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    scale = 0.85 * size / max(float(np.ptp(allp, axis=0).max()), 1e-9)
    centre = (lo + hi) / 2
    for k, (u, sign) in enumerate(((0, 1.0), (2, 1.0))):
        for s in strands:
            x = k * size + size / 2 + sign * (s[:, u] - centre[u]) * scale
            y = size / 2 - (s[:, 1] - centre[1]) * scale
            draw.line(list(zip(x.tolist(), y.tolist(), strict=True)), fill=colour, width=1)
    return np.asarray(image)
