"""A mesh accessory as a USD payload layer (binary crate ``.usdc``: NVIDIA's validator rejects
large arrays in ASCII ``.usda``): ``/Accessory`` (Xform, kind component, the
default prim) holding ``/Accessory/<Name>`` (``UsdGeom.Mesh``: points, faceVertexCounts,
faceVertexIndices, vertex normals, extent, and face-varying ``primvars:st`` when the mesh has
UVs), metres, Y up, in the parent joint's frame. With UVs and textures, ``/Accessory/<Name>_Material``
(UsdPreviewSurface) is bound to the mesh; texture paths are relative to the payload file.

``<Name>`` is the asset's :func:`assetkit.usd.asset_prim_name` (``Headwear_baseball_cap``):
Blender merges an Xform with its one mesh and names the object after the mesh, so the mesh and
material carry the asset's name rather than ``Geom`` and ``Material``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import usd
from ..atomic import atomic_path
from ..errors import LibraryError
from .materials import author_preview_material
from .meshes import MeshData

PAYLOAD_ROOT = "Accessory"


def write_payload(mesh: MeshData, path: str | Path, textures: dict[str, str] | None = None, name: str = "Geom") -> None:
    """Write ``mesh`` to the ``.usdc`` file ``path`` atomically; ``textures``: material role
    (albedo, normal, roughness, metallic, opacity) -> path relative to ``path``'s folder;
    ``name``: the mesh prim's name (the material is ``<name>_Material``)."""
    from pxr import Sdf, Usd, UsdGeom, UsdShade, Vt

    layer, _ = usd.new_layer("clothing-payload", PAYLOAD_ROOT, root_type="Xform", root_kind="component")
    stage = Usd.Stage.Open(layer)
    geom = UsdGeom.Mesh.Define(stage, f"/{PAYLOAD_ROOT}/{name}")
    points = mesh.points.astype(np.float32)
    geom.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
    geom.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(mesh.faces), 3, dtype=np.int32)))
    geom.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(mesh.faces.reshape(-1).astype(np.int32)))
    geom.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(mesh.normals.astype(np.float32)))
    geom.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    # Authored normals are only used on an unsubdivided mesh.
    geom.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    geom.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([points.min(axis=0), points.max(axis=0)])))
    if mesh.uv is not None:
        st = UsdGeom.PrimvarsAPI(geom).CreatePrimvar(
            "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
        )
        # Indexed (unique values + per-corner indices): corners share UVs, and validators ask for it.
        values, index = np.unique(mesh.uv.reshape(-1, 2).astype(np.float32), axis=0, return_inverse=True)
        st.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(values)))
        st.SetIndices(Vt.IntArray.FromNumpy(index.reshape(-1).astype(np.int32)))
        if textures:
            mat = author_preview_material(stage, f"/{PAYLOAD_ROOT}/{name}_Material", textures)
            UsdShade.MaterialBindingAPI.Apply(geom.GetPrim()).Bind(mat)
    path = Path(path)
    with atomic_path(path, suffix=".usdc") as tmp:
        if not layer.Export(str(tmp)):
            raise LibraryError("USD could not export the payload layer", path=path)
