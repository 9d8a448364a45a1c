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

    def referenced(self, table) -> set[str]:
        """Catalog prim paths the rows of ``table`` (a ``pyarrow.Table``) reference."""
        import pyarrow.compute as pc

        out = set()
        for column, (_, ids) in self.columns.items():
            for asset in pc.unique(table.column(column)).to_pylist():
                if asset:
                    out.add(self._lookup(ids, asset)[1])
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
    refs = [(group, ids, table.column(col).to_pylist()) for col, (group, ids) in prims.columns.items()]
    ids_col = table.column("sample_id").to_pylist()
    uniform, group_kind = Sdf.VariabilityUniform, "group"
    for i in range(n):
        row = Sdf.PrimSpec(root, f"row_{ids_col[i]:09d}", Sdf.SpecifierDef, "Xform")
        row.SetInfo("kind", group_kind)
        for name, vtype, values in (*scalars, *vectors):
            Sdf.AttributeSpec(row, name, vtype, uniform, True).default = values[i]
        groups = {}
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
    with atomic_path(out, suffix=".usdc") as tmp:
        if not layer.Export(str(tmp)):
            raise LibraryError("USD could not export the recipe layer", path=out)
    return out
