"""One pose row as a UsdSkel animation: a SkelRoot, its Skeleton and a SkelAnimation.

Layer conventions as assetkit's catalogs (:mod:`assetkit.usd`): ``metersPerUnit = 1``,
``upAxis = "Y"`` (SMPL's frame: y up, x to the body's left, z forward), the SkelRoot
``/Human`` is the ``defaultPrim``, assetkit metadata in ``customLayerData["assetkit"]``.

- ``/Human/Skeleton``: the 52 SMPL-H joints (22 body incl. the pelvis, 15 per hand in MANO
  order), optionally the two eyes, named as :data:`assetkit.poses.layout.JOINT_NAMES` and
  nested by :data:`assetkit.interchange.skeleton.PARENTS` (``pelvis/spine1/spine2/...``).
  ``restTransforms`` (joint-local) and ``bindTransforms`` (world) are the **approximate** T-pose
  of :mod:`assetkit.interchange.skeleton`, identity rotations: a renderer should substitute
  its own model's joint locations.
- ``/Human/Animation``: one time sample at time code 0 (``timeCodesPerSecond`` = the table's
  frame rate). ``rotations`` are the row's joint rotations as unit quaternions (exact:
  ``Gf.Quatf(w, (x, y, z))`` of each axis-angle, relative to the parent joint, as SMPL applies
  them). ``translations`` are the rest offsets, except the pelvis's: rest pelvis + ``trans``
  (SMPL adds ``trans`` to the posed body, so the pelvis lands at ``J_0 + trans``).
  ``scales`` are 1. The row's expression weights, when present, are the animation's
  ``blendShapes`` / ``blendShapeWeights``.
- Raw values for tools that rebuild the body themselves, as ``assetkit:`` attributes of the
  animation prim: ``rootTranslation`` (trans, metres), ``jawPose`` and ``eyePose`` (axis-angle
  radians, when the table has them), ``gender``, ``betas``, ``sourceTable``, ``row``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import AssetkitError, BadArgument
from ..poses.rotations import axis_angle_to_quaternion
from ..schema import CATALOG_SCHEMA_VERSION
from ..usd import NAMESPACE
from ..version import __version__
from . import skeleton as S
from .read_row import PoseRow

ROOT_PRIM = "Human"
SKELETON_PRIM = "Skeleton"
ANIMATION_PRIM = "Animation"
DOMAIN = "pose-export"
TIME = 0.0
USD_SUFFIXES = (".usda", ".usdc", ".usd")


def row_joint_rotations(row: PoseRow, eyes: bool = False) -> np.ndarray:
    """(J, 4) quaternions (w, x, y, z) of the row's joints in skeleton order (J = 52, or 54 with eyes)."""
    pose = row.full_pose() if eyes else row.smplh_pose()
    return axis_angle_to_quaternion(pose.astype(np.float64))


def row_joint_translations(row: PoseRow, eyes: bool = False) -> np.ndarray:
    """(J, 3) joint-local translations, metres: rest offsets, the pelvis's plus ``trans``."""
    t = S.rest_local_offsets(eyes).copy()
    t[0] += row.trans.astype(np.float64)
    return t


def write_usdskel(row: PoseRow, out: str | Path, *, eyes: bool = False) -> Path:
    """Write ``row`` as a UsdSkel animation layer at ``out`` (``.usda``/``.usdc``/``.usd``), atomically.

    ``eyes``: add the two eye joints (52, 53) to the skeleton and animate them with the row's
    eye pose; by default the skeleton is SMPL-H's 52 joints and the eye pose is kept only as
    the ``assetkit:eyePose`` attribute. Returns the path.
    """
    out = Path(out)
    if out.suffix.lower() not in USD_SUFFIXES:
        raise BadArgument(f"a USD file name ends in {', '.join(USD_SUFFIXES)}", path=out)
    stage = _build_stage(row, eyes)
    with atomic_path(out) as tmp:
        if not stage.GetRootLayer().Export(str(tmp)):
            raise AssetkitError("USD could not export the layer", path=out)
    return out


def _build_stage(row: PoseRow, eyes: bool):
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

    stage = Usd.Stage.CreateInMemory(f"{DOMAIN}.usda")
    layer = stage.GetRootLayer()
    layer.customLayerData = {
        NAMESPACE: {"schemaVersion": CATALOG_SCHEMA_VERSION, "version": __version__, "domain": DOMAIN}
    }
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    stage.SetTimeCodesPerSecond(row.frame_rate)
    stage.SetFramesPerSecond(row.frame_rate)
    stage.SetStartTimeCode(TIME)
    stage.SetEndTimeCode(TIME)

    root = UsdSkel.Root.Define(stage, f"/{ROOT_PRIM}")
    stage.SetDefaultPrim(root.GetPrim())
    Usd.ModelAPI(root.GetPrim()).SetKind("component")
    skel = UsdSkel.Skeleton.Define(stage, root.GetPath().AppendChild(SKELETON_PRIM))
    anim = UsdSkel.Animation.Define(stage, root.GetPath().AppendChild(ANIMATION_PRIM))

    joints = Vt.TokenArray(S.joint_paths(eyes))
    n = len(joints)
    offsets = S.rest_local_offsets(eyes)
    world = S.REST_POSITIONS[:n]

    def translate(v) -> Gf.Matrix4d:
        return Gf.Matrix4d(1.0).SetTranslate(Gf.Vec3d(*map(float, v)))

    skel.CreateJointsAttr(joints)
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([translate(v) for v in offsets]))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([translate(v) for v in world]))
    binding = UsdSkel.BindingAPI.Apply(skel.GetPrim())
    binding.CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    UsdSkel.BindingAPI.Apply(root.GetPrim()).CreateSkeletonRel().SetTargets([skel.GetPath()])

    quats = row_joint_rotations(row, eyes)
    trans = row_joint_translations(row, eyes)
    anim.CreateJointsAttr(joints)
    anim.CreateRotationsAttr().Set(
        Vt.QuatfArray([Gf.Quatf(float(q[0]), Gf.Vec3f(float(q[1]), float(q[2]), float(q[3]))) for q in quats]), TIME
    )
    anim.CreateTranslationsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, t)) for t in trans]), TIME)
    anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1.0, 1.0, 1.0)] * n))
    if row.expression is not None:
        names = row.expression_names or tuple(f"expression_{k}" for k in range(row.expression.size))
        anim.CreateBlendShapesAttr(Vt.TokenArray(list(names)))
        anim.CreateBlendShapeWeightsAttr().Set(Vt.FloatArray([float(v) for v in row.expression]), TIME)

    prim = anim.GetPrim()

    def custom(name: str, vtype, value) -> None:
        prim.CreateAttribute(f"{NAMESPACE}:{name}", vtype, custom=True, variability=Sdf.VariabilityUniform).Set(value)

    types = Sdf.ValueTypeNames
    custom("rootTranslation", types.Float3, Gf.Vec3f(*map(float, row.trans)))
    if row.jaw_pose is not None:
        custom("jawPose", types.Float3, Gf.Vec3f(*map(float, row.jaw_pose)))
    if row.eye_pose is not None:
        custom("eyePose", types.Float3Array, Vt.Vec3fArray([Gf.Vec3f(*map(float, e)) for e in row.eye_pose]))
    custom("gender", types.Token, row.gender)
    if row.betas is not None:
        custom("betas", types.FloatArray, Vt.FloatArray([float(b) for b in row.betas]))
    custom("sourceTable", types.String, row.source.name)
    custom("row", types.Int64, int(row.row))
    return stage
