"""Animated stick figures of one stored sequence: ``assetkit preview sequence SEQUENCE_ID --out clip.gif``.

Frames come from the frame store (the stored, resampled sequence), subsampled to ``fps`` and
capped at ``max_frames``. Root orientation and translation are applied (the figure moves as
captured), relative to the first frame's ground position and heading (the body faces the
viewer at the start); the camera is fixed, fitting the whole clip's extent, unless the clip
travels more than :data:`FOLLOW_TRAVEL_M`, when it follows the pelvis across the view.
Front and side views side by side, the time in the caption.
"""

from __future__ import annotations

import difflib
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from ..atomic import atomic_write_bytes
from ..errors import BadArgument
from ..library import Library
from ..poses.rotations import axis_angle_to_matrix
from . import draw as D
from .fk import Skeleton, forward_kinematics, skeleton_for
from .sheet import fit_text

MAX_FRAMES = 600
VIEW_PX = 220  # output pixels of each view's longer side
CAPTION_PX = 20
FOLLOW_TRAVEL_M = 1.5


@dataclass
class ClipResult:
    path: Path
    sequence_id: str
    frames: int  # frames in the GIF
    stored_frames: int
    fps: float
    skeleton: str
    skeleton_note: str = ""
    size: tuple[int, int] = (0, 0)

    def to_dict(self) -> dict:
        return {
            "path": str(self.path),
            "sequence_id": self.sequence_id,
            "frames": self.frames,
            "stored_frames": self.stored_frames,
            "fps": self.fps,
            "skeleton": self.skeleton,
            "skeleton_note": self.skeleton_note,
            "size": list(self.size),
        }


def sequence_frames(library: Library, sequence_id: str) -> tuple[np.ndarray, np.ndarray, float]:
    """(pose (F, 54, 3) axis-angle, trans (F, 3) metres, stored fps) of a catalogued sequence.

    Raises :class:`BadArgument` naming close ids when ``sequence_id`` is not in the catalog.
    """
    from ..poses.frames import FrameIndex

    index = FrameIndex.open(library)
    ids = [e.sequence_id for e in index.sequences]
    if sequence_id not in ids:
        close = difflib.get_close_matches(sequence_id, ids, n=3, cutoff=0.4)
        hint = (
            f"; did you mean {', '.join(close)}?" if close else f" ({len(ids)} sequences; `assetkit info` lists them)"
        )
        raise BadArgument(f"no sequence {sequence_id!r} in the pose catalog{hint}", path=library.root)
    s = ids.index(sequence_id)
    frames = np.arange(index.offsets[s], index.offsets[s + 1])
    pose = index.gather("pose", frames).reshape(-1, 54, 3)
    trans = index.gather("trans", frames)
    return pose, trans, float(index.sequences[s].stored_fps)


def heading_rotation(root: np.ndarray) -> np.ndarray:
    """(3, 3) rotation about +y that turns the heading of root orientation ``root`` (3,)
    axis-angle (where the body's +z points, projected on the ground) back to +z."""
    forward = axis_angle_to_matrix(np.asarray(root, dtype=np.float64)) @ np.array([0.0, 0.0, 1.0])
    yaw = float(np.arctan2(forward[0], forward[2])) if np.hypot(forward[0], forward[2]) > 1e-6 else 0.0
    c, s = np.cos(-yaw), np.sin(-yaw)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _view_frame(points: np.ndarray, size: float, margin: float) -> D.Frame:
    """A fixed frame fitting all ``points`` (..., 2) metres into a square of ``size`` pixels."""
    lo = points.reshape(-1, 2).min(axis=0) - margin
    hi = points.reshape(-1, 2).max(axis=0) + margin
    scale = float(size / max(hi[0] - lo[0], hi[1] - lo[1], 1e-6))
    centre = (lo + hi) / 2
    return D.Frame((size / 2 - centre[0] * scale, size / 2 + centre[1] * scale), scale)


def sequence_clip(
    library: Library,
    sequence_id: str,
    out: str | Path,
    *,
    fps: float = 15.0,
    max_frames: int = 300,
    model: str | Path | None = None,
    skeleton: Skeleton | None = None,
) -> ClipResult:
    """Write an animated GIF of ``sequence_id`` at ``out``: ``fps`` frames per second (at most the
    stored rate), at most ``max_frames`` frames (evenly spread over the whole sequence)."""
    if not (np.isfinite(fps) and fps > 0):
        raise BadArgument(f"--fps must be a positive number, got {fps}")
    if not 1 <= max_frames <= MAX_FRAMES:
        raise BadArgument(f"--max-frames must be in 1..{MAX_FRAMES}, got {max_frames}")
    skel = skeleton if skeleton is not None else skeleton_for(library, model)
    pose, trans, stored_fps = sequence_frames(library, sequence_id)
    step = max(1.0, stored_fps / fps)
    pick = np.arange(0, pose.shape[0], step).round().astype(int)
    pick = pick[pick < pose.shape[0]]
    if pick.size > max_frames:
        pick = np.linspace(0, pose.shape[0] - 1, max_frames).round().astype(int)
    shown_fps = stored_fps * pick.size / max(pose.shape[0], 1)
    rel = trans[pick].astype(np.float64) - trans[0] * np.array([1.0, 0.0, 1.0])  # keep height, start at x = z = 0
    joints = forward_kinematics(pose[pick], skel, trans=rel)
    joints = joints @ heading_rotation(pose[0, 0]).T  # face the viewer at the first frame
    ss = D.SUPERSAMPLE
    views = {v: D.project(joints, v) for v in D.VIEWS}
    # A clip that travels far is shown with the camera following the pelvis across the view
    # (a fixed camera would shrink the figure to a few pixels); height is never followed.
    travel = float(np.ptp(joints[:, 0, [0, 2]], axis=0).max())
    follow = travel > FOLLOW_TRAVEL_M
    if follow:
        for v in D.VIEWS:
            views[v] = views[v] - np.stack([views[v][:, 0, 0], np.zeros(len(pick))], axis=-1)[:, None, :]
    frames_px = {v: _view_frame(views[v], VIEW_PX * ss, 0.15) for v in D.VIEWS}
    width, height = VIEW_PX * len(D.VIEWS), VIEW_PX + CAPTION_PX
    font = D.font(11 * ss)
    images = []
    floor = float(joints[..., 1].min()) - 0.02
    for k, f in enumerate(pick):
        image = Image.new("RGB", (width * ss, height * ss), D.BACKGROUND)
        draw = ImageDraw.Draw(image)
        for i, view in enumerate(D.VIEWS):
            frame = frames_px[view]
            shifted = D.Frame((frame.origin[0] + i * VIEW_PX * ss, frame.origin[1]), frame.scale)
            D.draw_figure(draw, views[view][k], skel.parents, shifted, width=2.4 * ss, floor_y=floor)
            draw.text((i * VIEW_PX * ss + 4 * ss, 3 * ss), view, fill=(150, 150, 150), font=font)
        caption = f"{sequence_id}  t = {f / stored_fps:5.2f} s  frame {f}" + ("  (camera follows)" if follow else "")
        draw.text((4 * ss, (VIEW_PX + 3) * ss), fit_text(draw, caption, (width - 8) * ss, font), fill=D.TEXT, font=font)
        images.append(D.finish(image).quantize(colors=64, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE))
    buf = io.BytesIO()
    duration = int(round(1000.0 / shown_fps))
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0)
    path = Path(out)
    atomic_write_bytes(path, buf.getvalue())
    return ClipResult(
        path, sequence_id, len(images), int(pose.shape[0]), round(shown_fps, 3), skel.source, skel.note, (width, height)
    )
