"""Pose-class galleries: a strip of representative frames of each GMM pose class.

Representative frames of class ``k`` are spread evenly over its frames in global frame order
(so over different sequences), drawn facing the viewer (root orientation dropped) with the
skeleton of :func:`~assetkit.preview.fk.skeleton_for`. Strips of the T-pose component(s) are
tinted, as T-pose rows are on a contact sheet.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image

from ..library import Library
from .fk import Skeleton, forward_kinematics, skeleton_for
from .sheet import Cell, render_cells

PER_CLASS = 6


def tpose_components(classes) -> set[int]:
    """The pose classes that are T-pose components (none, one or several: ``tpose_classes``)."""
    return {int(k) for k in classes.tpose_classes}


@dataclass
class ClassStrip:
    """One class's strip: ``frames`` (n,) global frame indices shown, ``image`` RGB."""

    klass: int
    count: int
    tpose: bool
    frames: np.ndarray
    image: Image.Image


def class_galleries(
    library: Library, classes=None, per_class: int = PER_CLASS, skeleton: Skeleton | None = None
) -> list[ClassStrip]:
    """A :class:`ClassStrip` per pose class with frames, in class order. ``classes`` defaults to
    the stored fit (:func:`~assetkit.poses.classify.load_classes`); [] when there is none."""
    from ..poses.classify import load_classes
    from ..poses.frames import FrameIndex

    classes = classes if classes is not None else load_classes(library)
    if classes is None:
        return []
    index = FrameIndex.open(library)
    skel = skeleton if skeleton is not None else skeleton_for(library)
    tposes = tpose_components(classes)
    names = [e.sequence_id for e in index.sequences]
    strips = []
    components = int(classes.meta.get("components", int(classes.klass.max(initial=-1)) + 1))
    for k in range(components):
        members = np.flatnonzero(classes.klass == k)
        if not members.size:
            continue
        pick = members[np.linspace(0, members.size - 1, min(per_class, members.size)).round().astype(int)]
        pick = np.unique(pick)
        pose = index.gather("pose", pick).reshape(-1, 54, 3)
        joints = forward_kinematics(pose, skel, root=False)
        seq = index.sequence_of(pick)
        cells = []
        for f, s, j in zip(pick, seq, joints, strict=True):
            local = int(f - index.offsets[s])
            name = names[s].rsplit("/", 1)[-1]
            cells.append(Cell(j, [name, f"frame {local} · p(T) {float(classes.tpose_prob[f]):.2f}"], k in tposes))
        title = f"class {k}: {members.size:,} frames"
        rest = getattr(classes, "rest_distance", None)
        if rest is not None and k < len(rest):
            title += f" · mean pose {float(rest[k]):.2f} rad from the rest pose (worst joint)"
        title += " · T-pose component" if k in tposes else ""
        strips.append(
            ClassStrip(k, int(members.size), k in tposes, pick, render_cells(cells, skel.parents, per_class, title))
        )
    return strips
