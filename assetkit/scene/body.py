"""The library's body model as a skinned character: shape at the row's betas, joints, skinning, UVs.

Reads an SMPL-H model ``.npz`` (never a pickle): ``v_template`` (V,3) and ``shapedirs``
(V,3,K) through :func:`assetkit.identity.smplh_model.read_shape_model` (validated there), and
for posing ``J_regressor`` (J,V), ``weights`` (V,J), ``kintree_table`` (2,J), ``f`` (F,3). The
UV layout is optional: ``vt`` (T,2) and ``ft`` (F,3) as SMPL-X's npz release stores them (u
right, v up). ``exprdirs`` (V,3,E), when present, are expression blend shapes.

Posing follows SMPL's linear blend skinning exactly, which is what UsdSkel computes from the
scene: joint ``j`` of the shaped rest body sits at ``J_j = J_regressor @ v_shaped``; its
joint-local rest transform translates by ``J_j - J_parent`` (the root by ``J_0``); the posed
world transform is ``G_j = G_parent · [R_j | J_j - J_parent]`` with the root translated by
``trans`` as well; a vertex moves by ``Σ_j w_j G_j B_j⁻¹`` with the bind transform ``B_j`` =
translate(J_j). Pose-corrective blend shapes (``posedirs``) are not applied (UsdSkel has no
pose-driven shapes; see docs/rendering.md).
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import BadShape, MissingKey, UnreadableFile
from ..identity.smplh_model import read_shape_model
from ..poses.rotations import axis_angle_to_matrix

POSE_MEMBERS = ("J_regressor", "weights", "kintree_table", "f")
MAX_INFLUENCES = 4  # joint influences kept per vertex (renormalised), as game and DCC skinning keeps


@dataclass(frozen=True)
class BodyModel:
    """A skinnable body model. Arrays float64 metres unless noted.

    ``template`` (V,3); ``shapedirs`` (V,3,K); ``regressor`` (J,V); ``weights`` (V,J);
    ``parents`` (J,) int, -1 for the root; ``faces`` (F,3) int32; ``uv`` (T,2) and
    ``uv_faces`` (F,3) int32 or None; ``exprdirs`` (V,3,E) or None; ``sha256`` of the file.
    """

    path: str
    sha256: str
    template: np.ndarray
    shapedirs: np.ndarray
    regressor: np.ndarray
    weights: np.ndarray
    parents: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    uv_faces: np.ndarray | None
    exprdirs: np.ndarray | None

    @property
    def joints(self) -> int:
        return int(self.parents.size)

    def shaped(self, betas: np.ndarray) -> np.ndarray:
        """(V,3) rest vertices at ``betas`` (K',) — missing trailing betas are 0, extra ones ignored."""
        b = np.zeros(self.shapedirs.shape[2])
        k = min(b.size, len(betas))
        b[:k] = np.asarray(betas, dtype=np.float64)[:k]
        return self.template + self.shapedirs @ b

    def rest_joints(self, vertices: np.ndarray) -> np.ndarray:
        """(J,3) joint positions of a shaped rest body ``vertices`` (V,3)."""
        return self.regressor @ vertices

    def local_offsets(self, joints: np.ndarray) -> np.ndarray:
        """(J,3) each joint's rest translation relative to its parent (the root's: its position)."""
        parent = np.maximum(self.parents, 0)
        return np.where((self.parents < 0)[:, None], joints, joints - joints[parent])

    def world_transforms(self, joints: np.ndarray, pose: np.ndarray, trans: np.ndarray) -> np.ndarray:
        """(J,4,4) posed world transforms (column vectors) from ``pose`` (J,3) axis-angle radians."""
        rot = axis_angle_to_matrix(np.asarray(pose, dtype=np.float64))
        local = np.tile(np.eye(4), (self.joints, 1, 1))
        local[:, :3, :3] = rot
        local[:, :3, 3] = self.local_offsets(joints)
        local[0, :3, 3] += np.asarray(trans, dtype=np.float64)
        world = np.empty_like(local)
        for j in range(self.joints):  # parents precede children (checked on load)
            p = self.parents[j]
            world[j] = local[j] if p < 0 else world[p] @ local[j]
        return world

    def pose_vertices(self, vertices: np.ndarray, joints: np.ndarray, world: np.ndarray) -> np.ndarray:
        """(V,3) linearly blend-skinned vertices with the model's full weights."""
        skin = world.copy()
        skin[:, :3, 3] -= np.einsum("jab,jb->ja", world[:, :3, :3], joints)  # G_j · B_j⁻¹
        blended = np.einsum("vj,jab->vab", self.weights, skin)
        return np.einsum("vab,vb->va", blended[:, :3, :3], vertices) + blended[:, :3, 3]

    def influences(self) -> tuple[np.ndarray, np.ndarray]:
        """(V, MAX_INFLUENCES) joint indices int32 and weights float32 (rows sum to 1), heaviest first."""
        k = min(MAX_INFLUENCES, self.joints)
        order = np.argsort(-self.weights, axis=1, kind="stable")[:, :k]
        w = np.take_along_axis(self.weights, order, axis=1)
        w = w / np.maximum(w.sum(axis=1, keepdims=True), 1e-12)
        return order.astype(np.int32), w.astype(np.float32)


def load_body_model(path: str | Path) -> BodyModel:
    """Read ``path`` (an SMPL-H/SMPL-X-layout ``.npz``) as a :class:`BodyModel`; errors name the file."""
    shape = read_shape_model(path)
    p = shape.path
    try:
        with np.load(io.BytesIO(Path(path).read_bytes()), allow_pickle=False) as npz:
            members = set(npz.files)
            missing = [k for k in POSE_MEMBERS if k not in members]
            if missing:
                raise MissingKey(
                    f"body model lacks {', '.join(missing)}: a scene needs the model's joints, skinning and faces",
                    path=p,
                )
            arrays = {k: npz[k] for k in (*POSE_MEMBERS, "vt", "ft", "exprdirs") if k in members}
    except ValueError as exc:  # an object (pickled) member, e.g. a scipy-sparse J_regressor
        raise UnreadableFile(f"a member is not a plain numeric array ({exc}); store it dense", path=p) from None
    except zipfile.BadZipFile as exc:
        raise UnreadableFile(f"corrupt npz ({exc})", path=p) from None
    v = shape.vertices
    reg = np.asarray(arrays["J_regressor"], dtype=np.float64)
    weights = np.asarray(arrays["weights"], dtype=np.float64)
    kintree = np.asarray(arrays["kintree_table"]).astype(np.int64)
    faces = np.asarray(arrays["f"]).astype(np.int64)
    j = reg.shape[0] if reg.ndim == 2 else -1
    if reg.ndim != 2 or reg.shape[1] != v:
        raise BadShape(f"J_regressor has shape {reg.shape}, expected (J, {v})", path=p)
    if weights.shape != (v, j):
        raise BadShape(f"weights has shape {weights.shape}, expected ({v}, {j})", path=p)
    if kintree.shape != (2, j):
        raise BadShape(f"kintree_table has shape {kintree.shape}, expected (2, {j})", path=p)
    parents = kintree[0].copy()
    parents[(parents < 0) | (parents >= j)] = -1  # SMPL stores the root's parent as uint32 max
    if parents[0] != -1 or np.any(parents[1:] >= np.arange(1, j)) or np.any(parents[1:] < 0):
        raise BadShape("kintree_table must list joint 0 as the root and every parent before its child", path=p)
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.min() < 0 or faces.max() >= v:
        raise BadShape(f"f must be (F, 3) vertex indices below {v}", path=p)
    uv = uv_faces = None
    if "vt" in arrays or "ft" in arrays:
        uv = np.asarray(arrays.get("vt"), dtype=np.float64)
        uv_faces = np.asarray(arrays.get("ft")).astype(np.int64)
        if uv.ndim != 2 or uv.shape[1] != 2 or uv_faces.shape != faces.shape or uv_faces.max() >= len(uv):
            raise BadShape(f"vt must be (T, 2) and ft {faces.shape} indices into it", path=p)
    expr = arrays.get("exprdirs")
    if expr is not None and (expr.ndim != 3 or expr.shape[:2] != (v, 3)):
        raise BadShape(f"exprdirs has shape {expr.shape}, expected ({v}, 3, E)", path=p)
    return BodyModel(
        path=p,
        sha256=shape.sha256,
        template=shape.v_template,
        shapedirs=shape.shapedirs,
        regressor=reg,
        weights=weights,
        parents=parents,
        faces=faces.astype(np.int32),
        uv=uv,
        uv_faces=None if uv_faces is None else uv_faces.astype(np.int32),
        exprdirs=None if expr is None else np.asarray(expr, dtype=np.float64),
    )


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V,3) unit area-weighted vertex normals (zero where no face touches)."""
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    out = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(out, faces[:, k], n)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)
