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
          /Face_<name>, /Body_<name>        the texture Materials (face/f01_0 -> Face_f01_0)
        /Outfit (kind group)
          /<Slot>_<name>                    per worn slot: a garment's Material (top/longsleeve in
                                            slot top -> Top_longsleeve), an accessory's Xform with
                                            its mesh payload (glasses -> Glasses_round_glasses)
        /Environment                        references the row's DomeLight of catalogs/environments.usda;
                                            xformOp:rotateY = the map's rotation_offset_deg + env_rotation_deg,
                                            inputs:exposure = env_exposure_ev
        /Camera                             UsdGeom.Camera: focalLength, horizontal/verticalAperture (mm),
                                            translate + rotateY(yaw) rotateX(-pitch) rotateZ(roll) (see
                                            assetkit.recipes.camera), assetkit:lookAt
        /Ground                             (ground_plane rows) a 20 x 20 m quad Mesh at the lowest foot
                                            joint minus 5 cm, assetkit:shadowCatcher = true
        /Hair (kind group)
          /<Kind>_<name>                    the hair assets of catalogs/hair.usda (Scalp_short_crop;
                                            parentJoint head), assetkit:melanin/redness of the part

Prim names are derived from the asset ids so that importers that name objects and materials by
prim (Blender) show which asset each is. Axis-angle values are radians (joint order of
assetkit.poses.layout).

References go through ``assets.usda`` beside the shards (:func:`write_assets_layer`): a layer
that only sublayers the library's ``catalogs/library.usda``, so rows reference
``@./assets.usda@</Library/Textures/Face/f01_0>`` and the shard's bytes do not depend on where
the library is. Moving recipes away from their library means rewriting that one small layer
(``assetkit bundle`` does it, see docs/bundles.md). Written as a binary ``.usdc`` (NVIDIA's
checker flags large ASCII arrays), atomically.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .. import usd
from ..atomic import atomic_path
from ..errors import LibraryError
from ..library import Library

ASSETS_LAYER = "assets.usda"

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


class AssetPrims:
    """What recipe rows reference in the catalogs: per id column, ``(group, {asset id: (prim
    name, catalog prim path)})``; ``group`` is the row's child Scope (``Skin``, ``Outfit``) the
    referencing prim sits under, named from the asset id (:func:`assetkit.usd.asset_prim_name`
    of its region or slot and the asset's own name)."""

    def __init__(self, library: Library):
        from ..clothing.catalog import read_catalog as read_clothing
        from ..clothing.categories import GARMENT
        from ..clothing.outfits import SLOTS
        from ..textures.catalog import read_catalog as read_textures

        self.columns: dict[str, tuple[str, dict[str, tuple[str, str]]]] = {}
        tex = read_textures(library).entries.values()
        for region in ("face", "body"):
            ids = {e.texture_id: (usd.asset_prim_name(region, e.name), e.prim_path) for e in tex}
            self.columns[f"skin_{region}_texture"] = ("Skin", ids)
        clo = read_clothing(library).entries.values()
        for slot in SLOTS:
            ids = {
                # a garment is a material on the body: reference its Material, so the prim that
                # importers turn into a material carries the asset's name (not "Material")
                e.asset_id: (
                    usd.asset_prim_name(slot, e.sidecar.name),
                    f"{e.prim_path}/Material" if e.sidecar.kind == GARMENT else e.prim_path,
                )
                for e in clo
            }
            self.columns[f"outfit_{slot}"] = ("Outfit", ids)
        self.env: dict[str, str] = {}
        self.env_offsets: dict[str, float] = {}
        if library.catalog("hair").is_file():
            from ..hair.catalog import read_catalog as read_hair
            from ..hair.paths import KINDS

            hair = read_hair(library).entries.values()
            for kind in KINDS:
                ids = {e.asset_id: (usd.asset_prim_name(kind, e.sidecar.name), e.prim_path) for e in hair}
                self.columns[f"hair_{kind}"] = ("Hair", ids)
        if library.catalog("environments").is_file():
            from ..environments.catalog import read_catalog as read_env

            envs = read_env(library).entries.values()
            self.env = {e.env_id: e.prim_path for e in envs}
            self.env_offsets = {e.env_id: e.sidecar.rotation_offset_deg for e in envs}

    def referenced(self, table) -> set[str]:
        """Catalog prim paths the rows of ``table`` (a ``pyarrow.Table``) reference."""
        import pyarrow.compute as pc

        out = set()
        for column, (_, ids) in self.columns.items():
            if column not in table.column_names:  # recipes without scene columns (--no-scene)
                continue
            for asset in pc.unique(table.column(column)).to_pylist():
                if asset:
                    out.add(self._lookup(ids, asset)[1])
        if "env_id" in table.column_names:
            env = {k: ("Environment", v) for k, v in self.env.items()}
            out |= {self._lookup(env, e)[1] for e in pc.unique(table.column("env_id")).to_pylist() if e}
        return out

    @staticmethod
    def _lookup(ids: dict, asset: str) -> tuple[str, str]:
        found = ids.get(asset)
        if found is None:
            raise LibraryError(
                f"recipe names {asset!r}, which the catalog does not hold; was the library changed after sampling?",
                asset_id=asset,
            )
        return found


def write_assets_layer(library: Library, out_dir: Path) -> Path:
    """Write ``out_dir/assets.usda``: the library's root layer as a sublayer (path relative to
    ``out_dir``), the one place recipe shards' references name the library."""
    layer, _ = usd.new_layer("recipe-assets", usd.LIBRARY_PRIM)
    layer.subLayerPaths = [Path(os.path.relpath(library.root_layer, out_dir)).as_posix()]
    path = Path(out_dir) / ASSETS_LAYER
    usd.save_layer(layer, path)
    return path


GROUND_HALF_SIZE_M = 10.0
GROUND_BELOW_FOOT_M = 0.05  # the foot joints sit above the sole


def write_usd_shard(library: Library, table_path: Path, out: Path, prims: AssetPrims | None = None) -> Path:
    """Write the USD layer of one recipe shard (a Parquet file) to ``out``; its references name
    ``assets.usda`` in ``out``'s folder (see :func:`write_assets_layer`)."""
    import pyarrow.parquet as pq
    from pxr import Gf, Sdf, Vt

    prims = prims or AssetPrims(library)
    table = pq.read_table(table_path)
    layer, root = usd.new_layer("recipes", "Recipes")
    n = table.num_rows
    scalars = [
        (f"{usd.NAMESPACE}:{attr}", usd.value_type(t), table.column(name).to_pylist())
        for name, (attr, t) in _SCALARS.items()
    ]
    vectors = []
    for name, (attr, t) in _POSE_VECTORS.items():
        v = np.asarray(table.column(name).combine_chunks().flatten(), dtype=np.float32).reshape(n, -1)
        values = [Gf.Vec3f(*r) for r in v.tolist()] if t == "float3" else [Vt.FloatArray.FromNumpy(r) for r in v]
        vectors.append((f"{usd.NAMESPACE}:{attr}", usd.value_type(t), values))
    refs = [
        (group, ids, table.column(col).to_pylist())
        for col, (group, ids) in prims.columns.items()
        if col in table.column_names
    ]
    scene = _SceneWriter(prims, table) if "env_id" in table.column_names else None
    ids_col = table.column("sample_id").to_pylist()
    uniform, group_kind = Sdf.VariabilityUniform, "group"
    for i in range(n):
        row = Sdf.PrimSpec(root, f"row_{ids_col[i]:09d}", Sdf.SpecifierDef, "Xform")
        row.SetInfo("kind", group_kind)
        for name, vtype, values in (*scalars, *vectors):
            if values[i] is not None:  # absent (null): no attribute
                Sdf.AttributeSpec(row, name, vtype, uniform, True).default = values[i]
        groups: dict[str, Any] = {}
        for group, ids, values in refs:
            asset = values[i]
            if not asset:
                continue
            parent = groups.get(group)
            if parent is None:
                parent = groups[group] = Sdf.PrimSpec(row, group, Sdf.SpecifierDef, "Scope")
                parent.SetInfo("kind", group_kind)
            name, prim_path = prims._lookup(ids, asset)
            spec = Sdf.PrimSpec(parent, name, Sdf.SpecifierDef)
            spec.referenceList.Prepend(Sdf.Reference(f"./{ASSETS_LAYER}", prim_path))
        if scene is not None:
            scene.write(row, i, groups.get("Hair"))
    with atomic_path(out, suffix=".usdc") as tmp:
        if not layer.Export(str(tmp)):
            raise LibraryError("USD could not export the recipe layer", path=out)
    return out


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

    def __init__(self, prims: AssetPrims, table):
        from .camera import apertures

        self.prims = prims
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

    def write(self, row, i: int, hair) -> None:
        """Author row ``i``'s scene under ``row``; ``hair``: the row's Hair group (its parts
        already reference their assets), or None when the row has no hair."""
        from pxr import Gf, Sdf, Vt

        from ..hair.paths import KINDS
        from .camera import camera_position
        from .scene import CameraConfig

        c = self.cols
        env_id = c["env_id"][i]
        if env_id:
            _, prim_path = self.prims._lookup({k: ("Environment", v) for k, v in self.prims.env.items()}, env_id)
            spec = Sdf.PrimSpec(row, "Environment", Sdf.SpecifierDef)
            spec.referenceList.Prepend(Sdf.Reference(f"./{ASSETS_LAYER}", prim_path))
            # the catalog's DomeLight carries xformOp:rotateY = the map's rotation offset; the row's
            # opinion replaces it, so it adds the offset (recorded in the shard for the same reason)
            offset = self.prims.env_offsets.get(env_id, 0.0)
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
        for k, kind in enumerate(KINDS):
            asset = c[f"hair_{kind}"][i]
            if asset and hair is not None:
                name, _ = self.prims._lookup(self.prims.columns[f"hair_{kind}"][1], asset)
                part = hair.nameChildren[name]
                usd.set_attr(part, "melanin", "float", float(c["hair_part_melanin"][i][k]))
                usd.set_attr(part, "redness", "float", float(c["hair_part_redness"][i][k]))
