"""Stick figures of posed skeletons, drawn with Pillow (fast, and the same input gives the same bytes).

Two orthographic views per pose, at one fixed scale so figures compare across a sheet:

- **front**: seen from in front of the body (from +z), so the body's left (+x) is on the
  image's right; image up is +y;
- **side**: seen from the body's right (from -x), the body facing the image's right (+z).

Bones take the side of their lower joint: the body's **left in blue, right in red**, the
spine and head in grey. A mirrored pose therefore shows its colours swapped. Lines are drawn
at :data:`SUPERSAMPLE` times the size and reduced, which smooths them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..poses import layout as L

SUPERSAMPLE = 2
LEFT, RIGHT, CENTRE = (31, 97, 181), (200, 48, 48), (70, 70, 70)
BACKGROUND = (255, 255, 255)
TPOSE_BACKGROUND = (255, 236, 214)  # cells of T-pose frames (orange tint)
FLOOR = (205, 205, 205)
TEXT = (30, 30, 30)
VIEWS = ("front", "side")


def _side_colours() -> list[tuple[int, int, int]]:
    out = []
    for name in L.JOINT_NAMES:
        out.append(LEFT if name.startswith("left_") else RIGHT if name.startswith("right_") else CENTRE)
    return out


BONE_COLOURS = _side_colours()  # colour of the bone ending at each joint
HAND_JOINTS = set(range(22, 52))
EYE_JOINTS = {52, 53}


def project(joints: np.ndarray, view: str) -> np.ndarray:
    """(..., J, 3) world positions (metres) -> (..., J, 2) image-plane (right, up) metres for ``view``."""
    if view == "front":
        return joints[..., [0, 1]]
    if view == "side":
        return joints[..., [2, 1]]
    raise ValueError(f"unknown view {view!r}; expected one of {', '.join(VIEWS)}")


@dataclass(frozen=True)
class Frame:
    """Where a figure goes: ``origin`` (x, y) pixels of the pelvis's rest spot (the model origin
    projected), ``scale`` pixels per metre; image y grows downwards."""

    origin: tuple[float, float]
    scale: float


def draw_figure(
    draw: ImageDraw.ImageDraw, points: np.ndarray, parents: np.ndarray, frame: Frame, width: float, floor_y=None
) -> None:
    """One stick figure: ``points`` (J, 2) image-plane metres from :func:`project`."""
    ox, oy = frame.origin
    px = ox + points[:, 0] * frame.scale
    py = oy - points[:, 1] * frame.scale
    if floor_y is not None:
        fy = oy - floor_y * frame.scale
        draw.line([(ox - 0.45 * frame.scale, fy), (ox + 0.45 * frame.scale, fy)], fill=FLOOR, width=max(1, int(width)))
    # Body bones first, hands thinner, then the head as a circle around the head joint's top.
    for j in range(1, len(parents)):
        if j in EYE_JOINTS:
            continue
        p = parents[j]
        w = max(1, int(round(width * (0.45 if j in HAND_JOINTS else 1.0))))
        draw.line([(px[p], py[p]), (px[j], py[j])], fill=BONE_COLOURS[j], width=w)
    r = 0.09 * frame.scale
    hx, hy = px[15], py[15]
    draw.ellipse([hx - r, hy - r, hx + r, hy + r], outline=CENTRE, width=max(1, int(width * 0.8)))
    for j in EYE_JOINTS & set(range(len(parents))):
        e = 0.012 * frame.scale
        draw.ellipse([px[j] - e, py[j] - e, px[j] + e, py[j] + e], fill=BONE_COLOURS[j])


def font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """Pillow's embedded font at ``size`` pixels (no font file is read from the system)."""
    return ImageFont.load_default(size=size)


def finish(image: Image.Image) -> Image.Image:
    """Reduce a supersampled canvas to its output size."""
    return image.reduce(SUPERSAMPLE) if SUPERSAMPLE > 1 else image
