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
    cols = {name: table.column(name).to_pylist() for name in (*_SCALARS, *(f"outfit_{s}" for s in SLOTS))}
    vecs = {
        name: np.asarray(table.column(name).combine_chunks().flatten()).reshape(table.num_rows, -1)
        for name in _POSE_VECTORS
    }
    for i in range(table.num_rows):  # USD authoring is per prim; this is output, not a sampling hot path
        row = usd.define_prim(root, f"row_{cols['sample_id'][i]:09d}", "Xform", kind="group")
        for name, (attr, t) in _SCALARS.items():
            if cols[name][i] is not None:  # absent (null): no attribute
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
