"""One USD layer per recipe shard, for renderers that open USD directly.

::

    /Recipes                                Scope, kind assembly (defaultPrim)
      /row_<sample_id>                      Xform, kind group: one image
        assetkit:sampleId, identityId, frameInIdentity, gender, seed, sequenceId, ...
        assetkit:pose:rootOrient (float3), pose:bodyPose (float[63]), pose:leftHandPose,
        pose:rightHandPose (float[45]), pose:eyePose (float[6]), pose:jawPose (float3),
        pose:trans (float3, metres), expression (float[K]), expressionId,
        identity:bodyBetas, identity:faceIdentity, skin:adjustScale/Offset (float3), skin:deltaC
        /Skin (kind group)
          /Face, /Body                      reference the texture Materials of catalogs/textures.usda
        /Outfit (kind group)
          /<slot>                           references the garment or accessory of catalogs/clothing.usda
        /Environment                        references the row's DomeLight of catalogs/environments.usda;
                                            xformOp:rotateY = the map's rotation_offset_deg + env_rotation_deg,
                                            inputs:exposure = env_exposure_ev
        /Camera                             UsdGeom.Camera: focalLength, horizontal/verticalAperture (mm),
                                            translate + rotateY(yaw) rotateX(-pitch) rotateZ(roll) (see
                                            assetkit.recipes.camera), assetkit:lookAt
        /Ground                             (ground_plane rows) a 20 x 20 m quad Mesh at the lowest foot
                                            joint minus 5 cm, assetkit:shadowCatcher = true
        /Hair (kind group)
          /Scalp, /Eyebrows, /Eyelashes, /Beard   reference the hair assets of catalogs/hair.usda
                                            (parentJoint head), assetkit:melanin/redness of the part

Axis-angle values are radians (joint order of assetkit.poses.layout). References point at the
library's catalogs by a path relative to the shard file, so keep the two where they are (or
move them together). Written as a binary ``.usdc`` (NVIDIA's checker flags large ASCII arrays),
atomically.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .. import usd
from ..atomic import atomic_path
from ..errors import LibraryError
from ..library import Library

_POSE_VECTORS = {  # table column -> (attribute, USD type)
    "pose_root_orient": ("pose:rootOrient", "float3"),
    "pose_body_pose": ("pose:bodyPose", "float[]"),
    "pose_left_hand_pose": ("pose:leftHandPose", "float[]"),
    "pose_right_hand_pose": ("pose:rightHandPose", "float[]"),
    "pose_eye_pose": ("pose:eyePose", "float[]"),
    "pose_jaw_pose": ("pose:jawPose", "float3"),
    "pose_trans": ("pose:trans", "float3"),
    "pose_expression": ("expression", "float[]"),
    "body_betas": ("identity:bodyBetas", "float[]"),
    "face_identity": ("identity:faceIdentity", "float[]"),
    "skin_adjust_scale": ("skin:adjustScale", "float3"),
    "skin_adjust_offset": ("skin:adjustOffset", "float3"),
}
_SCALARS = {  # table column -> (attribute, USD type)
    "sample_id": ("sampleId", "int64"),
    "identity_id": ("identityId", "int64"),
    "frame_in_identity": ("frameInIdentity", "int"),
    "gender": ("gender", "token"),
    "seed": ("seed", "int64"),
    "pose_sequence_id": ("pose:sequenceId", "string"),
    "pose_frame": ("pose:frame", "int64"),
    "pose_source_frame": ("pose:sourceFrame", "int64"),
    "pose_mirrored": ("pose:mirrored", "bool"),
    "pose_left_hand_source": ("pose:leftHandSource", "string"),
    "pose_right_hand_source": ("pose:rightHandSource", "string"),
    "pose_expression_id": ("expressionId", "string"),
    "skin_face_texture": ("skin:faceTexture", "string"),
    "skin_body_texture": ("skin:bodyTexture", "string"),
    "skin_delta_c": ("skin:deltaC", "double"),
    "skin_within_bound": ("skin:withinBound", "bool"),
    "skin_adjust_space": ("skin:adjustSpace", "token"),
}


GROUND_HALF_SIZE_M = 10.0
GROUND_BELOW_FOOT_M = 0.05  # the foot joints sit above the sole


def write_usd_shard(library: Library, table_path: Path, out: Path) -> Path:
    """Write the USD layer of one recipe shard (a Parquet file) to ``out``."""
    import pyarrow.parquet as pq
    from pxr import Gf, Sdf

    from ..clothing.catalog import read_catalog as read_clothing
    from ..clothing.outfits import SLOTS
    from ..textures.catalog import read_catalog as read_textures

    tex = {e.texture_id: e.prim_path for e in read_textures(library).entries.values()}
    clo = {e.asset_id: e.prim_path for e in read_clothing(library).entries.values()}
    rel_tex = Path(os.path.relpath(library.catalog("textures"), out.parent)).as_posix()
    rel_clo = Path(os.path.relpath(library.catalog("clothing"), out.parent)).as_posix()
    table = pq.read_table(table_path)
    layer, root = usd.new_layer("recipes", "Recipes")
    scene = _SceneWriter(library, table, out) if "env_id" in table.column_names else None
    cols = {name: table.column(name).to_pylist() for name in (*_SCALARS, *(f"outfit_{s}" for s in SLOTS))}
    vecs = {
        name: np.asarray(table.column(name).combine_chunks().flatten()).reshape(table.num_rows, -1)
        for name in _POSE_VECTORS
    }
    for i in range(table.num_rows):  # USD authoring is per prim; this is output, not a sampling hot path
        row = usd.define_prim(root, f"row_{cols['sample_id'][i]:09d}", "Xform", kind="group")
        for name, (attr, t) in _SCALARS.items():
            usd.set_attr(row, attr, t, cols[name][i])
        for name, (attr, t) in _POSE_VECTORS.items():
            v = vecs[name][i]
            usd.set_attr(row, attr, t, Gf.Vec3f(*map(float, v)) if t == "float3" else v)
        skin = usd.define_prim(row, "Skin", "Scope", kind="group")
        for part, col in (("Face", "skin_face_texture"), ("Body", "skin_body_texture")):
            _reference(skin, part, rel_tex, tex, cols[col][i], Sdf)
        outfit = usd.define_prim(row, "Outfit", "Scope", kind="group")
        for slot in SLOTS:
            asset = cols[f"outfit_{slot}"][i]
            if asset:
                _reference(outfit, usd.make_prim_name(slot), rel_clo, clo, asset, Sdf)
        if scene is not None:
            scene.write(row, i)
    with atomic_path(out, suffix=".usdc") as tmp:
        if not layer.Export(str(tmp)):
            raise LibraryError("USD could not export the recipe layer", path=out)
    return out


def _reference(parent, name: str, asset_path: str, prims: dict, asset_id: str, Sdf) -> None:
    prim = prims.get(asset_id)
    if not prim:
        raise LibraryError(
            f"recipe names {asset_id!r}, which the catalog does not hold; was the library changed after sampling?",
            asset_id=asset_id,
        )
    spec = Sdf.PrimSpec(parent, name, Sdf.SpecifierDef)
    spec.referenceList.Prepend(Sdf.Reference(asset_path, prim))


def _attr(spec, name: str, type_name: str, value, uniform: bool = False):
    """A schema (non-custom) attribute spec, varying unless ``uniform``."""
    from pxr import Sdf

    attr = Sdf.AttributeSpec(
        spec,
        name,
        getattr(Sdf.ValueTypeNames, type_name),
        Sdf.VariabilityUniform if uniform else Sdf.VariabilityVarying,
    )
    attr.default = value
    return attr


class _SceneWriter:
    """Authors a row's environment, camera, ground plane and hair (tables with scene columns)."""

    def __init__(self, library: Library, table, out: Path):
        from ..environments.catalog import read_catalog as read_env
        from ..hair.catalog import read_catalog as read_hair
        from .camera import apertures

        self.env = {e.env_id: e for e in read_env(library).entries.values()}
        self.hair = {e.asset_id: e.prim_path for e in read_hair(library).entries.values()}
        self.rel_env = Path(os.path.relpath(library.catalog("environments"), out.parent)).as_posix()
        self.rel_hair = Path(os.path.relpath(library.catalog("hair"), out.parent)).as_posix()
        names = [n for n in table.column_names if n.startswith(("env_", "camera_", "image_", "hair_", "ground_"))]
        self.cols = {n: table.column(n).to_pylist() for n in names}
        self.look = np.asarray(table.column("camera_look_at").combine_chunks().flatten()).reshape(-1, 3)
        self.ground_y = self._ground_heights(table)
        self._apertures = apertures

    @staticmethod
    def _ground_heights(table) -> np.ndarray:
        from .camera import joint_positions

        n = table.num_rows
        root = np.asarray(table.column("pose_root_orient").combine_chunks().flatten()).reshape(n, 3)
        body = np.asarray(table.column("pose_body_pose").combine_chunks().flatten()).reshape(n, -1)
        trans = np.asarray(table.column("pose_trans").combine_chunks().flatten()).reshape(n, 3)
        feet = [joint_positions(root, body, trans, j)[:, 1] for j in (7, 8, 10, 11)]  # ankles and feet
        return np.min(feet, axis=0) - GROUND_BELOW_FOOT_M

    def write(self, row, i: int) -> None:
        from pxr import Gf, Sdf, Vt

        from ..hair.paths import KINDS
        from .camera import camera_position
        from .scene import CameraConfig

        c = self.cols
        env_id = c["env_id"][i]
        if env_id:
            entry = self.env.get(env_id)
            _reference(row, "Environment", self.rel_env, {k: e.prim_path for k, e in self.env.items()}, env_id, Sdf)
            spec = row.nameChildren["Environment"]
            offset = entry.sidecar.rotation_offset_deg if entry is not None else 0.0
            _attr(spec, "xformOp:rotateY", "Float", float(offset + c["env_rotation_deg"][i]))
            _attr(spec, "inputs:exposure", "Float", float(c["env_exposure_ev"][i]))
        cfg = CameraConfig(
            image_width=int(c["image_width"][i]),
            image_height=int(c["image_height"][i]),
            sensor_mm=float(c["camera_sensor_mm"][i]),
        )
        h_ap, v_ap = self._apertures(cfg)

        pos = camera_position(
            self.look[i : i + 1],
            np.array([c["camera_distance_m"][i]]),
            np.array([c["camera_yaw_deg"][i]]),
            np.array([c["camera_pitch_deg"][i]]),
        )[0]
        cam = Sdf.PrimSpec(row, "Camera", Sdf.SpecifierDef, "Camera")
        _attr(cam, "focalLength", "Float", float(c["camera_focal_mm"][i]))
        _attr(cam, "horizontalAperture", "Float", float(h_ap))
        _attr(cam, "verticalAperture", "Float", float(v_ap))
        _attr(cam, "clippingRange", "Float2", Gf.Vec2f(0.01, 1000.0))
        _attr(cam, "xformOp:translate", "Double3", Gf.Vec3d(*map(float, pos)))
        _attr(cam, "xformOp:rotateY", "Float", float(c["camera_yaw_deg"][i]))
        _attr(cam, "xformOp:rotateX", "Float", float(-c["camera_pitch_deg"][i]))
        _attr(cam, "xformOp:rotateZ", "Float", float(c["camera_roll_deg"][i]))
        _attr(
            cam,
            "xformOpOrder",
            "TokenArray",
            Vt.TokenArray(["xformOp:translate", "xformOp:rotateY", "xformOp:rotateX", "xformOp:rotateZ"]),
            uniform=True,
        )
        usd.set_attr(cam, "lookAt", "double3", Gf.Vec3d(*map(float, self.look[i])))
        if c["ground_plane"][i]:
            g = Sdf.PrimSpec(row, "Ground", Sdf.SpecifierDef, "Mesh")
            y, s = float(self.ground_y[i]), GROUND_HALF_SIZE_M
            x0, z0 = float(self.look[i][0]), float(self.look[i][2])
            pts = [(x0 - s, y, z0 - s), (x0 - s, y, z0 + s), (x0 + s, y, z0 + s), (x0 + s, y, z0 - s)]
            _attr(g, "points", "Point3fArray", Vt.Vec3fArray([Gf.Vec3f(*p) for p in pts]))
            _attr(g, "faceVertexCounts", "IntArray", Vt.IntArray([4]))
            _attr(g, "faceVertexIndices", "IntArray", Vt.IntArray([0, 1, 2, 3]))
            _attr(g, "extent", "Float3Array", Vt.Vec3fArray([Gf.Vec3f(x0 - s, y, z0 - s), Gf.Vec3f(x0 + s, y, z0 + s)]))
            _attr(g, "normals", "Normal3fArray", Vt.Vec3fArray([Gf.Vec3f(0, 1, 0)] * 4))
            _attr(g, "subdivisionScheme", "Token", "none", uniform=True)
            usd.set_attr(g, "shadowCatcher", "bool", True)
        hair = usd.define_prim(row, "Hair", "Scope", kind="group")
        for k, kind in enumerate(KINDS):
            asset = c[f"hair_{kind}"][i]
            if asset:
                _reference(hair, kind.capitalize(), self.rel_hair, self.hair, asset, Sdf)
                part = hair.nameChildren[kind.capitalize()]
                usd.set_attr(part, "melanin", "float", float(c["hair_part_melanin"][i][k]))
                usd.set_attr(part, "redness", "float", float(c["hair_part_redness"][i][k]))
