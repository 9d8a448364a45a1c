"""What the pose readers return: one validated record per source file.

A leaf of the poses package (imports nothing from assetkit), so the readers
(:mod:`assetkit.poses.readers`, :mod:`assetkit.poses.arkit`) and their users (ingest, identity
fits) share the types without importing each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Motion:
    """A validated mocap sequence in the 54-joint layout, at its source frame rate.

    ``pose`` (F,162) float64 axis-angle radians (layout.py order); ``jaw`` (F,3);
    ``trans`` (F,3) metres; ``betas`` (B,); ``gender`` None when the file has none.
    """

    kind: str
    surface_model: str  # "smplh" | "smplx"
    fps: float | None
    pose: np.ndarray
    jaw: np.ndarray
    trans: np.ndarray
    betas: np.ndarray
    gender: str | None
    fps_source: str = "file"  # "file" | "flag"

    @property
    def frames(self) -> int:
        return int(self.pose.shape[0])


@dataclass
class SubjectShape:
    """A subject shape file (``shape.npz`` / ``*_stagei.npz``): gender and betas."""

    kind: str
    gender: str | None
    betas: np.ndarray


@dataclass
class HandLibrary:
    """A MANO hand pose library: ``poses`` (N,45) axis-angle radians, 15 joints in MANO order."""

    side: str  # "L" | "R"
    poses: np.ndarray
    kind: str = "mano-hands"


@dataclass
class ExpressionLibrary:
    """Expression frames: ``weights`` (F,K) blendshape activations, optional ``eye_pose`` (F,6,
    left then right eye axis-angle, radians) and ``jaw`` (F,3)."""

    weights: np.ndarray
    names: list[str]
    eye_pose: np.ndarray | None = None
    jaw: np.ndarray | None = None
    kind: str = "expressions"
    extra: dict = field(default_factory=dict)


Record = Motion | SubjectShape | HandLibrary | ExpressionLibrary
