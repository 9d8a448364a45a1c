"""ARKit blendshape CSV files as exported by Epic's Live Link Face app.

Columns: ``Timecode`` (``HH:MM:SS:FF.mmm``), ``BlendShapeCount``, the 52 ARKit blendshapes
(:data:`ARKIT_BLENDSHAPES`, 0..1), then ``HeadYaw HeadPitch HeadRoll LeftEyeYaw
LeftEyePitch LeftEyeRoll RightEyeYaw RightEyePitch RightEyeRoll`` (radians).

Eye convention (documented in the README): each eye's rotation is ``R_y(yaw) @ R_x(pitch)``
in SMPL-X's eye-joint frame (y up, z forward), stored as axis-angle; roll is ignored (eyes do
not roll measurably) and head rotation is not applied (the body pose owns the head).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from ..errors import BadShape, EmptySequence, MissingKey, NonFiniteValues, UnreadableFile, UnsupportedFormat
from .records import ExpressionLibrary
from .rotations import euler_yx_to_axis_angle

ARKIT_BLENDSHAPES = (
    "EyeBlinkLeft", "EyeLookDownLeft", "EyeLookInLeft", "EyeLookOutLeft", "EyeLookUpLeft", "EyeSquintLeft",
    "EyeWideLeft", "EyeBlinkRight", "EyeLookDownRight", "EyeLookInRight", "EyeLookOutRight", "EyeLookUpRight",
    "EyeSquintRight", "EyeWideRight", "JawForward", "JawRight", "JawLeft", "JawOpen", "MouthClose",
    "MouthFunnel", "MouthPucker", "MouthRight", "MouthLeft", "MouthSmileLeft", "MouthSmileRight",
    "MouthFrownLeft", "MouthFrownRight", "MouthDimpleLeft", "MouthDimpleRight", "MouthStretchLeft",
    "MouthStretchRight", "MouthRollLower", "MouthRollUpper", "MouthShrugLower", "MouthShrugUpper",
    "MouthPressLeft", "MouthPressRight", "MouthLowerDownLeft", "MouthLowerDownRight", "MouthUpperUpLeft",
    "MouthUpperUpRight", "BrowDownLeft", "BrowDownRight", "BrowInnerUp", "BrowOuterUpLeft", "BrowOuterUpRight",
    "CheekPuff", "CheekSquintLeft", "CheekSquintRight", "NoseSneerLeft", "NoseSneerRight", "TongueOut",
)  # fmt: skip
EYE_COLUMNS = ("LeftEyeYaw", "LeftEyePitch", "RightEyeYaw", "RightEyePitch")


def read_arkit_csv(path: Path, data: bytes):
    """Parse a Live Link Face CSV into an :class:`~assetkit.poses.records.ExpressionLibrary`."""
    p = str(path)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise UnreadableFile("CSV is not UTF-8 text", path=p) from None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise EmptySequence("CSV is empty", path=p)
    header = [h.strip() for h in rows[0]]
    if "Timecode" not in header or "BlendShapeCount" not in header:
        raise UnsupportedFormat("CSV is not a Live Link Face export (no Timecode/BlendShapeCount columns)", path=p)
    missing = [n for n in ARKIT_BLENDSHAPES if n not in header]
    if missing:
        raise MissingKey(f"CSV lacks {len(missing)} ARKit blendshape column(s), first {missing[0]!r}", path=p)
    body = [r for r in rows[1:] if any(c.strip() for c in r)]
    if not body:
        raise EmptySequence("CSV has a header but no frames", path=p)
    width = len(header)
    for i, r in enumerate(body):
        if len(r) != width:
            raise BadShape(f"row {i + 2} has {len(r)} fields, header has {width}", path=p)
    col = {name: j for j, name in enumerate(header)}
    try:
        weights = np.array([[float(r[col[n]]) for n in ARKIT_BLENDSHAPES] for r in body])
    except ValueError as exc:
        raise BadShape(f"non-numeric blendshape value ({exc})", path=p) from None
    if not np.isfinite(weights).all():
        raise NonFiniteValues("blendshape values hold NaN or Inf", path=p)
    eye_pose = None
    if all(c in col for c in EYE_COLUMNS):
        try:
            e = np.array([[float(r[col[c]]) for c in EYE_COLUMNS] for r in body])
        except ValueError as exc:
            raise BadShape(f"non-numeric eye rotation ({exc})", path=p) from None
        if not np.isfinite(e).all():
            raise NonFiniteValues("eye rotations hold NaN or Inf", path=p)
        eye_pose = np.concatenate(
            [euler_yx_to_axis_angle(e[:, 0], e[:, 1]), euler_yx_to_axis_angle(e[:, 2], e[:, 3])], axis=1
        )
    return ExpressionLibrary(weights, list(ARKIT_BLENDSHAPES), eye_pose, None, kind="arkit-csv")
