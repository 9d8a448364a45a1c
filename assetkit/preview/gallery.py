"""Pose-class galleries: a strip of representative frames of each GMM pose class.

Representative frames of class ``k`` are spread evenly over its frames in global frame order
(so over different sequences), drawn facing the viewer (root orientation dropped) with the
skeleton of :func:`~assetkit.preview.fk.skeleton_for`. Each strip's title says whether the class
is a T-pose component (``classes.tpose_classes``) and what share of its frames are T-pose
(``tpose_prob >= 0.5``); cells of T-pose frames are tinted, as T-pose rows are on a sheet.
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
    strips: list[ClassStrip] = []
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
            p = float(classes.tpose_prob[f])
            cells.append(Cell(j, [name, f"frame {local} · p(T) {p:.2f}"], p >= 0.5))  # the frame's own call
        share = float(np.mean(classes.tpose_prob[members] >= 0.5))
        title = f"class {k}: {members.size:,} frames, {share:.0%} T-pose"
        title += " · a T-pose component" if k in tposes else ""
        image = render_cells(cells, skel.parents, per_class, title, legend=not strips)
        strips.append(ClassStrip(k, int(members.size), k in tposes, pick, image))
    return strips
