"""Forward kinematics on the SMPL-H skeleton: axis-angle poses to world joint positions.

A skeleton is a rest pose (joint positions in T-pose, metres, SMPL's frame: y up, x to the
body's left, z forward) and a parent per joint (:data:`assetkit.interchange.skeleton.PARENTS`).
Posing follows SMPL: each joint's rotation is relative to its parent and turns the bones below
it about the joint's rest position, so the world transform of joint ``j`` is

    G_j = G_parent(j) · [R_j | t_j − t_parent(j)],    G_root = [R_0 | t_0 + trans]

and its posed position is the translation part of ``G_j`` (SMPL's ``J_transformed``).

Rest joints come from the library's body model when there is one (an SMPL-H ``model.npz``
with a ``J_regressor`` over the 52 SMPL-H joints and the SMPL-H kinematic tree: joints are
``J_regressor @ (v_template + shapedirs @ betas)``), else from the approximate adult skeleton
of :mod:`assetkit.interchange.skeleton`. The eyes (52, 53), which SMPL-H has not, keep their
approximate offsets from the head.
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import BadShape, UnreadableFile
from ..interchange import skeleton as S
from ..library import Library
from ..poses import layout as L
from ..poses.rotations import axis_angle_to_matrix

APPROXIMATE = "approximate"  # Skeleton.source when no usable body model was found


@dataclass(frozen=True)
class Skeleton:
    """Rest joints ``rest`` (54, 3) metres, ``parents`` (54,) (-1 for the root), and where the
    rest joints came from (``source``: a model file's path, or ``"approximate"``)."""

    rest: np.ndarray
    parents: np.ndarray
    source: str
    note: str = ""  # why a model was not used, when one was looked at


def approximate_skeleton(note: str = "") -> Skeleton:
    """The rounded adult T-pose skeleton of :mod:`assetkit.interchange.skeleton`."""
    return Skeleton(S.REST_POSITIONS.astype(np.float64), np.array(S.PARENTS), APPROXIMATE, note)


def _kintree_parents(npz, members: set[str]) -> np.ndarray | None:
    if "kintree_table" not in members:
        return None
    table = np.asarray(npz["kintree_table"])
    if table.ndim != 2 or table.shape[0] != 2:
        return None
    parents = table[0].astype(np.int64)
    parents[parents >= table.shape[1]] = -1  # the root's parent is stored as uint32 max
    return parents


def model_skeleton(path: str | Path, betas: np.ndarray | None = None) -> Skeleton:
    """Rest joints from an SMPL-H ``model.npz`` (``v_template``, ``shapedirs``, ``J_regressor``,
    ``kintree_table``), shaped by ``betas`` (B,) when given (extra betas beyond the model's are
    ignored). Raises :class:`BadShape` when the model's joints or kinematic tree are not SMPL-H's.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
        npz = np.load(io.BytesIO(data), allow_pickle=False)
        members = set(npz.files)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise UnreadableFile(f"body model does not read as an npz ({exc})", path=path) from None
    for key in ("v_template", "J_regressor"):
        if key not in members:
            raise BadShape(f"body model has no {key!r}: cannot place its joints", path=path)
    try:
        template = np.asarray(npz["v_template"], dtype=np.float64)
        regressor = np.asarray(npz["J_regressor"], dtype=np.float64)
    except ValueError as exc:  # object arrays (a pickled sparse regressor) are refused
        raise UnreadableFile(f"body model member is not a plain array ({exc})", path=path) from None
    if regressor.ndim != 2 or regressor.shape != (S.NUM_SMPLH_JOINTS, template.shape[0]):
        raise BadShape(
            f"J_regressor has shape {regressor.shape}, expected ({S.NUM_SMPLH_JOINTS}, {template.shape[0]})",
            path=path,
        )
    parents = _kintree_parents(npz, members)
    if parents is None or tuple(parents[: S.NUM_SMPLH_JOINTS]) != S.PARENTS[: S.NUM_SMPLH_JOINTS]:
        raise BadShape("kinematic tree (kintree_table) is not SMPL-H's", path=path)
    if betas is not None and "shapedirs" in members:
        dirs = np.asarray(npz["shapedirs"], dtype=np.float64)
        k = min(dirs.shape[-1], len(betas))
        template = template + dirs[..., :k] @ np.asarray(betas[:k], dtype=np.float64)
    joints = regressor @ template
    if not np.isfinite(joints).all():
        raise BadShape("the body model's joints are not finite", path=path)
    rest = np.empty((L.NUM_JOINTS, 3))
    rest[: S.NUM_SMPLH_JOINTS] = joints
    rest[S.NUM_SMPLH_JOINTS :] = joints[S.HEAD] + (S.REST_POSITIONS[S.NUM_SMPLH_JOINTS :] - S.REST_POSITIONS[S.HEAD])
    return Skeleton(rest, np.array(S.PARENTS), str(path))


def library_body_model(library: Library) -> Path | None:
    """The library's neutral SMPL-H model file, if it keeps one (``sources/identity/``)."""
    from ..identity.fits import EMBEDDED, MODEL_FILES

    path = library.root / EMBEDDED / MODEL_FILES["neutral"]
    return path if path.is_file() else None


def skeleton_for(library: Library | None = None, model: str | Path | None = None) -> Skeleton:
    """The skeleton previews use: ``model`` if given (errors propagate: the user asked for it),
    else the library's body model when it has an SMPL-H one, else the approximate skeleton
    (its ``note`` says why the library's model was not used)."""
    if model is not None:
        return model_skeleton(model)
    found = library_body_model(library) if library is not None else None
    if found is None:
        return approximate_skeleton()
    try:
        return model_skeleton(found)
    except (BadShape, UnreadableFile) as exc:
        return approximate_skeleton(note=f"{found.name}: {exc.message}")


def forward_kinematics(
    pose: np.ndarray, skeleton: Skeleton, trans: np.ndarray | None = None, root: bool = True
) -> np.ndarray:
    """World joint positions (..., 54, 3), metres, for poses (..., 54, 3) axis-angle radians in
    :mod:`assetkit.poses.layout` order (a (..., 52, 3) SMPL-H pose gets rest eyes).

    ``trans`` (..., 3) metres is added to the root, as SMPL's ``transl``. ``root=False`` drops
    the root orientation (the pelvis faces +z, y up): the body's own pose, whatever the heading.
    Vectorised over the leading axes; one batched matrix product per joint.
    """
    pose = np.asarray(pose, dtype=np.float64)
    if pose.ndim < 2 or pose.shape[-1] != 3 or pose.shape[-2] not in (S.NUM_SMPLH_JOINTS, L.NUM_JOINTS):
        raise BadShape(f"pose has shape {pose.shape}, expected (..., 52 or 54, 3) axis-angle")
    if pose.shape[-2] == S.NUM_SMPLH_JOINTS:
        pose = np.concatenate([pose, np.zeros(pose.shape[:-2] + (2, 3))], axis=-2)
    rot = axis_angle_to_matrix(pose)  # (..., 54, 3, 3)
    if not root:
        rot[..., 0, :, :] = np.eye(3)
    rest = skeleton.rest
    parents = skeleton.parents
    batch = pose.shape[:-2]
    world_rot = np.empty(batch + (L.NUM_JOINTS, 3, 3))
    world_pos = np.empty(batch + (L.NUM_JOINTS, 3))
    world_rot[..., 0, :, :] = rot[..., 0, :, :]
    world_pos[..., 0, :] = rest[0]
    if trans is not None:
        world_pos[..., 0, :] += np.asarray(trans, dtype=np.float64)
    for j in range(1, L.NUM_JOINTS):  # parents come before children in the layout
        p = parents[j]
        bone = rest[j] - rest[p]
        world_pos[..., j, :] = world_pos[..., p, :] + world_rot[..., p, :, :] @ bone
        world_rot[..., j, :, :] = world_rot[..., p, :, :] @ rot[..., j, :, :]
    return world_pos
