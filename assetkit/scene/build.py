"""One recipe row as a complete USD scene (binary ``.usdc``), plus the textures it needs.

::

    /Scene                       Xform, kind assembly, defaultPrim
      /Human                     SkelRoot, kind component
        /Skeleton                the body model's joints (SMPL-H names when the tree is SMPL-H's)
        /Animation               the row's joint rotations, root translation, expression weights
        /Body                    skinned Mesh: shaped rest vertices (+ garment displacement), UVs,
                                 4 influences per vertex; GeomSubsets Skin (body material) and Head
                                 (face material) when the model's UV layout marks the head
        /Looks/SkinBody, /SkinFace   UsdPreviewSurface: composited body albedo / the face texture
      /Accessories/<slot>        Xform at the posed head joint × the sidecar's attach matrix,
                                 referencing the accessory's payload in the library
      /Hair/<Kind>               Xform at the posed head joint referencing the hair catalog's asset,
                                 its curves bound to a material of the part's melanin colour
      /Ground                    a 40 m square at the posed body's lowest point; assetkit:shadowCatcher
      /Environment               DomeLight: the environments catalog's entry (or a built-in map, or a
                                 constant white), rotateY = offset + row rotation, total exposure
      /Camera                    Camera: focal length, apertures (mm), the recipe columns' transform
      /RenderSettings            UsdRender.Settings: resolution, camera

Every ``/Scene`` child that is an object in the image has ``assetkit:segmentationId`` (Body 1,
accessories 2.., Ground 0 is background); the layer's ``customLayerData.assetkit`` records the
row, the library content hash and which settings were defaulted.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..atomic import atomic_path
from ..errors import AssetkitError, LibraryError
from ..library import Library
from ..schema import CATALOG_SCHEMA_VERSION
from ..usd import NAMESPACE
from . import skin as S
from .body import BodyModel, vertex_normals
from .environment import resolve_environment
from .rows import SceneSettings, apertures, camera_placement

DOMAIN = "scene"
HEAD_JOINT = 15  # SMPL-H's head
BODY_ID = 1
GROUND_SIZE = 40.0  # metres: far past the frame at any sane camera distance


@dataclass(frozen=True)
class SceneOptions:
    """Overrides for tests and look development: ``environment`` (``builtin:<name>``) replaces the
    row's, ``ground_plane`` forces the ground on/off, ``diffuse`` makes the skin purely diffuse
    (roughness 1, IOR 1: no specular lobe), ``size`` (width, height) replaces the image size."""

    environment: str | None = None
    env_rotation_deg: float | None = None
    ground_plane: bool | None = None
    diffuse: bool = False
    size: tuple[int, int] | None = None


@dataclass
class SceneResult:
    row: int
    sample_id: int
    path: str
    image_size: tuple[int, int]
    environment: str
    garments: tuple[str, ...]
    accessories: tuple[str, ...]
    hair: tuple[str, ...]
    defaulted: tuple[str, ...]
    segmentation: dict[int, str] = field(default_factory=dict)  # id -> prim path
    validation_errors: list[str] = field(default_factory=list)
    validation_warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def joint_names(model: BodyModel) -> list[str]:
    """UsdSkel joint paths: SMPL-H's names when the model's tree is SMPL-H's, else ``joint_NNN``."""
    from ..interchange import skeleton as K

    if model.joints == K.NUM_SMPLH_JOINTS and tuple(model.parents) == K.PARENTS[: K.NUM_SMPLH_JOINTS]:
        return K.joint_paths(False)
    paths: list[str] = []
    for j in range(model.joints):
        p = int(model.parents[j])
        paths.append(f"joint_{j:03d}" if p < 0 else f"{paths[p]}/joint_{j:03d}")
    return paths


def build_scene(
    library: Library,
    model: BodyModel,
    record: dict,
    columns: set[str],
    settings: SceneSettings,
    out: Path,
    *,
    row: int,
    head_faces: np.ndarray | None = None,
    expression_names: tuple[str, ...] = (),
    options: SceneOptions | None = None,
    content_hash: str = "",
    clothing=None,
    env_catalog=None,
    hair_catalog=None,
) -> SceneResult:
    """Write the scene of one recipe row to ``out`` (``.usdc``) and its textures to ``out.with_suffix('')``/.

    ``record``: the row (column -> value) of a table with ``columns``; ``clothing``: the library's
    clothing catalog when the caller has read it already (one read for many rows)."""
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdRender, UsdShade, UsdSkel, Vt

    from ..clothing.catalog import entry_path
    from ..clothing.catalog import read_catalog as read_clothing

    options = options or SceneOptions()
    tex_dir = out.with_suffix("")
    tex_dir.mkdir(parents=True, exist_ok=True)
    env_dir = out.parent / "environments"
    env_dir.mkdir(parents=True, exist_ok=True)
    sample_id = int(record["sample_id"])
    width, height = options.size or (settings.image_width, settings.image_height)

    # --- body: shape, pose, surface ------------------------------------------------------------
    betas = np.asarray(record["body_betas"], dtype=np.float64)
    rest = model.shaped(betas)
    joints = model.rest_joints(rest)
    pose = _row_pose(record, model.joints)
    trans = np.asarray(record["pose_trans"], dtype=np.float64)
    clothing = clothing if clothing is not None else read_clothing(library)
    garments: list[S.Garment] = []
    accessories: list = []
    from ..clothing.outfits import SLOTS

    for col in (f"outfit_{slot}" for slot in SLOTS if f"outfit_{slot}" in columns):  # not the path columns
        asset = record[col]
        if not asset:
            continue
        entry = clothing.entries.get(asset)
        if entry is None:
            raise LibraryError(f"row {row} names {asset!r}, which the clothing catalog does not hold", asset_id=asset)
        if entry.kind == "garment":
            if any(g.asset_id == asset for g in garments):
                continue  # one asset in two slots (a pair of bracelets): its maps cover both
            garments.append(
                S.Garment(
                    asset,
                    {r: entry_path(library, p) for r, p in entry.maps.items()},
                    entry.sidecar.layer,
                    entry.sidecar.displacement_scale,
                    entry.sidecar.displacement_midlevel,
                )
            )
        else:
            accessories.append((col[len("outfit_") :], entry))
    body_tex = _library_file(library, record.get("skin_body_albedo"), "skin_body_albedo", row)
    body_mask = record.get("skin_body_mask") or None
    skin_rgb, _ = S.adjusted_skin(
        body_tex,
        _library_file(library, body_mask, "skin_body_mask", row) if body_mask else None,
        np.asarray(record["skin_adjust_scale"]),
        np.asarray(record["skin_adjust_offset"]),
    )
    # A body set's own displacement map has no catalogued scale, so the skin is flat (docs/rendering.md).
    surface = S.composite(skin_rgb, None, garments)
    albedo_file = tex_dir / "body_albedo.png"
    S.write_png(albedo_file, surface.albedo)
    face_tex = _library_file(library, record.get("skin_face_albedo"), "skin_face_albedo", row)

    if model.uv is not None and model.uv_faces is not None:
        corner_uv = model.uv[model.uv_faces.reshape(-1)]
        vert_uv = np.zeros((rest.shape[0], 2))
        np.add.at(vert_uv, model.faces.reshape(-1), corner_uv)
        counts = np.bincount(model.faces.reshape(-1), minlength=rest.shape[0])[:, None]
        vert_uv /= np.maximum(counts, 1)
        offset = S.sample_uv(surface.displacement, vert_uv)
        if head_faces is not None:  # the head samples the face texture's space, not the body atlas
            head_verts = np.unique(model.faces[head_faces])
            offset[head_verts] = 0.0
        rest = rest + vertex_normals(rest, model.faces) * offset[:, None]
    world = model.world_transforms(joints, pose, trans)
    posed = model.pose_vertices(rest, joints, world)
    bbox = np.stack([posed.min(axis=0), posed.max(axis=0)])

    # Authored on a temp file beside the scene, so relative asset paths resolve while composing;
    # it replaces the scene atomically when saved.
    with atomic_path(out, suffix=".usdc") as tmp:
        stage = Usd.Stage.CreateNew(str(tmp))
        # --- stage ----------------------------------------------------------------------------------
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        stage.SetStartTimeCode(0)
        stage.SetEndTimeCode(0)
        scene = UsdGeom.Xform.Define(stage, "/Scene")
        stage.SetDefaultPrim(scene.GetPrim())
        Usd.ModelAPI(scene.GetPrim()).SetKind("assembly")

        def custom(prim, name, vtype, value):
            prim.CreateAttribute(f"{NAMESPACE}:{name}", vtype, custom=True, variability=Sdf.VariabilityUniform).Set(
                value
            )

        human = UsdSkel.Root.Define(stage, "/Scene/Human")
        Usd.ModelAPI(human.GetPrim()).SetKind("component")
        skel = UsdSkel.Skeleton.Define(stage, "/Scene/Human/Skeleton")
        anim = UsdSkel.Animation.Define(stage, "/Scene/Human/Animation")
        names = Vt.TokenArray(joint_names(model))
        local = model.local_offsets(joints)

        def translate(v) -> Gf.Matrix4d:
            return Gf.Matrix4d(1.0).SetTranslate(Gf.Vec3d(*map(float, v)))

        skel.CreateJointsAttr(names)
        skel.CreateRestTransformsAttr(Vt.Matrix4dArray([translate(v) for v in local]))
        skel.CreateBindTransformsAttr(Vt.Matrix4dArray([translate(v) for v in joints]))
        UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
        UsdSkel.BindingAPI.Apply(human.GetPrim()).CreateSkeletonRel().SetTargets([skel.GetPath()])
        from ..poses.rotations import axis_angle_to_quaternion

        quats = axis_angle_to_quaternion(pose)
        anim_t = local.copy()
        anim_t[0] += trans
        anim.CreateJointsAttr(names)
        # Time samples (at 0), not defaults: Blender's importer reads a SkelAnimation's samples only.
        anim.CreateRotationsAttr().Set(
            Vt.QuatfArray([Gf.Quatf(float(q[0]), Gf.Vec3f(*map(float, q[1:]))) for q in quats]), 0.0
        )
        anim.CreateTranslationsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, t)) for t in anim_t]), 0.0)
        anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1.0, 1.0, 1.0)] * model.joints))

        mesh = UsdGeom.Mesh.Define(stage, "/Scene/Human/Body")
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(rest.astype(np.float32)))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(model.faces), 3, np.int32)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(model.faces.reshape(-1).astype(np.int32)))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(vertex_normals(rest, model.faces).astype(np.float32)))
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([rest.min(0), rest.max(0)]).astype(np.float32)))
        if model.uv is not None and model.uv_faces is not None:
            st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
                "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
            )
            uv, uv_index = np.unique(model.uv.astype(np.float32), axis=0, return_inverse=True)
            st.Set(Vt.Vec2fArray.FromNumpy(uv))
            st.SetIndices(Vt.IntArray.FromNumpy(uv_index.reshape(-1)[model.uv_faces.reshape(-1)].astype(np.int32)))
        binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
        idx, wts = model.influences()
        binding.CreateJointIndicesPrimvar(False, idx.shape[1]).Set(Vt.IntArray.FromNumpy(idx.reshape(-1)))
        binding.CreateJointWeightsPrimvar(False, wts.shape[1]).Set(Vt.FloatArray.FromNumpy(wts.reshape(-1)))
        binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
        binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
        custom(mesh.GetPrim(), "segmentationId", Sdf.ValueTypeNames.Int, BODY_ID)
        _blend_shapes(stage, model, mesh, binding, anim, record, expression_names)

        looks = "/Scene/Human/Looks"
        UsdGeom.Scope.Define(stage, looks)
        rough, ior = (1.0, 1.0) if options.diffuse else (0.55, 1.4)
        body_mat = _textured_material(stage, f"{looks}/SkinBody", _rel(albedo_file, out), rough, ior)
        face_mat = _textured_material(stage, f"{looks}/SkinFace", _rel(face_tex, out), rough, ior)
        if head_faces is not None and head_faces.any():
            UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim())
            for name, sel, mat in (("Skin", ~head_faces, body_mat), ("Head", head_faces, face_mat)):
                subset = UsdGeom.Subset.CreateGeomSubset(
                    mesh, name, UsdGeom.Tokens.face, Vt.IntArray.FromNumpy(np.flatnonzero(sel).astype(np.int32)),
                    UsdShade.Tokens.materialBind, UsdGeom.Tokens.partition,
                )  # fmt: skip
                UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(mat)
        else:
            UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(body_mat)

        # --- accessories on the posed head ------------------------------------------------------------
        segmentation = {BODY_ID: str(mesh.GetPath())}
        acc_ids = []
        if accessories:
            group = UsdGeom.Scope.Define(stage, "/Scene/Accessories")
            Usd.ModelAPI(group.GetPrim()).SetKind("group")
        head_world = world[min(HEAD_JOINT, model.joints - 1)]
        for k, (slot, entry) in enumerate(accessories):
            xf = UsdGeom.Xform.Define(stage, f"/Scene/Accessories/{_prim_name(slot)}")
            attach = np.asarray(entry.sidecar.attach, dtype=np.float64)  # row-vector convention
            m = attach @ head_world.T
            xf.AddTransformOp().Set(Gf.Matrix4d(*m.reshape(-1).tolist()))
            payload = entry_path(library, entry.payload)
            xf.GetPrim().GetReferences().AddReference(_rel(payload, out))
            custom(xf.GetPrim(), "segmentationId", Sdf.ValueTypeNames.Int, 2 + k)
            custom(xf.GetPrim(), "assetId", Sdf.ValueTypeNames.String, entry.asset_id)
            segmentation[2 + k] = str(xf.GetPath())
            acc_ids.append(entry.asset_id)

        # --- hair on the posed head (curves in the head joint's frame) ------------------------------------
        hair_ids = _author_hair(
            stage, library, record, columns, out, head_world, hair_catalog, first_id=2 + len(acc_ids), row=row,
            segmentation=segmentation,
        )  # fmt: skip

        # --- ground, environment, camera, render settings -----------------------------------------------
        ground_on = settings.ground_plane if options.ground_plane is None else options.ground_plane
        if ground_on:
            g = UsdGeom.Mesh.Define(stage, "/Scene/Ground")
            y, half = float(bbox[0, 1]), GROUND_SIZE / 2
            cx, cz = float(bbox[:, 0].mean()), float(bbox[:, 2].mean())
            pts = np.array([[-half, y, half], [half, y, half], [half, y, -half], [-half, y, -half]]) + [cx, 0, cz]
            g.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)))
            g.CreateFaceVertexCountsAttr(Vt.IntArray([4]))
            g.CreateFaceVertexIndicesAttr(Vt.IntArray([0, 1, 2, 3]))
            g.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
            g.CreateNormalsAttr(Vt.Vec3fArray([Gf.Vec3f(0, 1, 0)] * 4))
            g.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
            g.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([pts.min(0), pts.max(0)]).astype(np.float32)))
            custom(g.GetPrim(), "shadowCatcher", Sdf.ValueTypeNames.Bool, True)
            custom(g.GetPrim(), "segmentationId", Sdf.ValueTypeNames.Int, 0)
            UsdGeom.Scope.Define(stage, "/Scene/Looks")
            ground_mat = _constant_material(stage, "/Scene/Looks/Ground", (0.5, 0.5, 0.5))
            UsdShade.MaterialBindingAPI.Apply(g.GetPrim()).Bind(ground_mat)

        env_name = options.environment or settings.env_id
        rotation = settings.env_rotation_deg if options.env_rotation_deg is None else options.env_rotation_deg
        dome = UsdLux.DomeLight.Define(stage, "/Scene/Environment")
        if env_name and not env_name.startswith("builtin:"):
            # The library's environment: its catalog DomeLight (map, calibrated offset and exposure),
            # turned by offset + the row's rotation and set to the row's total exposure (issue 13).
            entry = _environment_entry(library, env_name, row, env_catalog)
            dome.GetPrim().GetReferences().AddReference(_rel(library.catalog("environments"), out), entry.prim_path)
            dome.GetPrim().GetAttribute("xformOp:rotateY").Set(float(entry.sidecar.rotation_offset_deg + rotation))
            dome.GetExposureAttr().Set(float(settings.env_exposure_ev))
        else:
            env_name, env_file = resolve_environment(library, env_name, out.parent / "environments")
            dome.AddRotateYOp().Set(float(rotation))
            dome.CreateExposureAttr(float(settings.env_exposure_ev))
            dome.CreateIntensityAttr(1.0)
            if env_file is not None:
                dome.CreateTextureFileAttr(Sdf.AssetPath(_rel(env_file, out)))
                dome.CreateTextureFormatAttr(UsdLux.Tokens.latlong)
            else:
                dome.CreateColorAttr(Gf.Vec3f(1.0, 1.0, 1.0))
        custom(dome.GetPrim(), "environment", Sdf.ValueTypeNames.String, env_name)

        sized = settings if options.size is None else _with_size(settings, width, height)
        eye, target = camera_placement(sized, bbox)
        cam = UsdGeom.Camera.Define(stage, "/Scene/Camera")
        h_ap, v_ap = apertures(sized)
        cam.CreateFocalLengthAttr(float(settings.camera_focal_mm))
        cam.CreateHorizontalApertureAttr(float(h_ap))
        cam.CreateVerticalApertureAttr(float(v_ap))
        cam.CreateClippingRangeAttr(Gf.Vec2f(0.01, 1000.0))
        cam.CreateProjectionAttr(UsdGeom.Tokens.perspective)
        # The recipe columns' own form: translate, rotateY(yaw), rotateX(-pitch), rotateZ(roll).
        cam.AddTranslateOp().Set(Gf.Vec3d(*map(float, eye)))
        cam.AddRotateYOp().Set(float(settings.camera_yaw_deg))
        cam.AddRotateXOp().Set(float(-settings.camera_pitch_deg))
        cam.AddRotateZOp().Set(float(settings.camera_roll_deg))
        custom(cam.GetPrim(), "lookAt", Sdf.ValueTypeNames.Double3, Gf.Vec3d(*map(float, target)))
        rs = UsdRender.Settings.Define(stage, "/Scene/RenderSettings")
        rs.CreateResolutionAttr(Gf.Vec2i(int(width), int(height)))
        rs.CreateCameraRel().SetTargets([cam.GetPath()])
        stage.SetMetadata("renderSettingsPrimPath", str(rs.GetPath()))

        layer = stage.GetRootLayer()
        layer.customLayerData = {
            NAMESPACE: {
                "schemaVersion": CATALOG_SCHEMA_VERSION,
                "version": __version__,
                "domain": DOMAIN,
                "row": int(row),
                "sampleId": sample_id,
                "libraryContentHash": content_hash,
                "bodyModel": model.sha256,
                "defaulted": Vt.StringArray(list(settings.defaulted)),
                "environment": env_name,
                "garments": Vt.StringArray(list(surface.garments)),
                "accessories": Vt.StringArray(acc_ids),
                "hair": Vt.StringArray(hair_ids),
            }
        }
        if not layer.Save():
            raise AssetkitError("USD could not save the scene", path=out)
    return SceneResult(
        row=int(row),
        sample_id=sample_id,
        path=str(out),
        image_size=(int(width), int(height)),
        environment=env_name,
        garments=surface.garments,
        accessories=tuple(acc_ids),
        hair=tuple(hair_ids),
        defaulted=settings.defaulted,
        segmentation=segmentation,
    )


def hair_albedo(melanin: float, redness: float) -> tuple[float, float, float]:
    """Linear RGB albedo approximating a hair fibre of ``melanin``/``redness`` (0..1, Blender's Principled
    Hair BSDF parameters): its absorption ``σ = eu·(0.506, 0.841, 1.653) + pheo·(0.343, 0.733, 1.924)``
    with ``eu + pheo = -ln(1 - melanin)`` split by redness (d'Eon et al. 2011, as Cycles does), and
    ``exp(-σ)`` the colour after one pass through the fibre. For UsdPreviewSurface, which has no hair
    model; the renderer swaps in the real hair shader (docs/rendering.md)."""
    amount = -np.log(max(1.0 - float(melanin), 1e-4))
    eu, pheo = amount * (1.0 - float(redness)), amount * float(redness)
    sigma = eu * np.array([0.506, 0.841, 1.653]) + pheo * np.array([0.343, 0.733, 1.924])
    r, g, b = np.exp(-sigma)
    return float(r), float(g), float(b)


def _author_hair(stage, library, record, columns, out, head_world, catalog, *, first_id, row, segmentation):
    """``/Scene/Hair/<Kind>`` for each ``hair_<kind>`` of the row: the catalog asset placed at the posed
    head, coloured by the row's part colour (``hair_part_melanin``/``redness``, else ``hair_melanin``/
    ``redness``, else the asset's own). Returns the asset ids."""
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade

    from ..hair.paths import KINDS

    wanted = [(k, kind, record.get(f"hair_{kind}")) for k, kind in enumerate(KINDS) if f"hair_{kind}" in columns]
    wanted = [w for w in wanted if w[2]]
    if not wanted:
        return []
    if catalog is None:
        from ..hair.catalog import read_catalog

        catalog = read_catalog(library)
    group = UsdGeom.Scope.Define(stage, "/Scene/Hair")
    Usd.ModelAPI(group.GetPrim()).SetKind("group")
    UsdGeom.Scope.Define(stage, "/Scene/Hair/Looks")
    ids = []
    for k, kind, asset in wanted:
        entry = catalog.entries.get(asset)
        if entry is None:
            raise LibraryError(f"row {row} names hair {asset!r}, which the hair catalog does not hold", asset_id=asset)
        part = record.get("hair_part_melanin"), record.get("hair_part_redness")
        if part[0] is not None and part[1] is not None:
            melanin, redness = float(part[0][k]), float(part[1][k])
        elif record.get("hair_melanin") is not None:
            melanin, redness = float(record["hair_melanin"]), float(record.get("hair_redness") or 0.0)
        else:
            melanin, redness = float(entry.sidecar.melanin), float(entry.sidecar.redness)
        name = kind.capitalize()
        xf = UsdGeom.Xform.Define(stage, f"/Scene/Hair/{name}")
        xf.AddTransformOp().Set(Gf.Matrix4d(*head_world.T.reshape(-1).tolist()))
        xf.GetPrim().GetReferences().AddReference(_rel(library.catalog("hair"), out), entry.prim_path)
        mat = _constant_material(stage, f"/Scene/Hair/Looks/{name}", hair_albedo(melanin, redness), roughness=0.4)
        # Bound on the curves themselves (overs on the payload's prims): Blender's importer takes a
        # curve's material from its own binding, not one inherited from a parent Xform.
        for prim in Usd.PrimRange(xf.GetPrim()):
            if prim.IsA(UsdGeom.BasisCurves):
                UsdShade.MaterialBindingAPI.Apply(prim).Bind(mat)
        prim = xf.GetPrim()
        for attr, vtype, value in (
            ("melanin", Sdf.ValueTypeNames.Float, melanin),
            ("redness", Sdf.ValueTypeNames.Float, redness),
            ("segmentationId", Sdf.ValueTypeNames.Int, first_id + len(ids)),
        ):
            prim.CreateAttribute(f"assetkit:{attr}", vtype, custom=True, variability=Sdf.VariabilityUniform).Set(value)
        segmentation[first_id + len(ids)] = str(xf.GetPath())
        ids.append(asset)
    return ids


def _environment_entry(library: Library, env_id: str, row: int, catalog=None):
    """The environments catalog entry of ``env_id``; a clear error when the library has none by that id."""
    if catalog is None:
        from ..environments.catalog import read_catalog

        catalog = read_catalog(library)
    entry = catalog.entries.get(env_id)
    if entry is None:
        raise LibraryError(f"row {row} names environment {env_id!r}, which the environments catalog does not hold")
    return entry


def _with_size(s: SceneSettings, width: int, height: int) -> SceneSettings:
    from dataclasses import replace

    return replace(s, image_width=width, image_height=height)


def _row_pose(record: dict, joints: int) -> np.ndarray:
    """(J,3) axis-angle of the model's joints from the row: root, body, hands (SMPL-H order)."""
    parts = [record[c] for c in ("pose_root_orient", "pose_body_pose", "pose_left_hand_pose", "pose_right_hand_pose")]
    pose = np.concatenate([np.asarray(p, dtype=np.float64).reshape(-1) for p in parts]).reshape(-1, 3)
    out = np.zeros((joints, 3))
    k = min(joints, pose.shape[0])
    out[:k] = pose[:k]
    return out


def _blend_shapes(stage, model: BodyModel, mesh, binding, anim, record: dict, expression_names) -> None:
    """Expression blend shapes of the model (``exprdirs``), weighted by the row's expression."""
    from pxr import Vt

    if model.exprdirs is None or record.get("pose_expression") is None:
        return
    from pxr import UsdSkel

    weights = np.asarray(record["pose_expression"], dtype=np.float32)
    count = min(model.exprdirs.shape[2], weights.size)
    if count == 0:
        return
    tokens = [_prim_name(n) for n in (list(expression_names) + [f"expression_{k}" for k in range(count)])[:count]]
    targets = []
    for k, tok in enumerate(tokens):
        shape = UsdSkel.BlendShape.Define(stage, mesh.GetPath().AppendChild(tok))
        shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(model.exprdirs[:, :, k].astype(np.float32)))
        targets.append(shape.GetPath())
    binding.CreateBlendShapesAttr(Vt.TokenArray(tokens))
    binding.CreateBlendShapeTargetsRel().SetTargets(targets)
    anim.CreateBlendShapesAttr(Vt.TokenArray(tokens))
    anim.CreateBlendShapeWeightsAttr().Set(Vt.FloatArray.FromNumpy(weights[:count]), 0.0)


def _library_file(library: Library, rel, column: str, row: int) -> Path:
    if not rel:
        raise LibraryError(f"row {row}: column {column!r} is empty; the scene needs that file")
    path = library.root / str(rel)
    if not path.is_file():
        raise LibraryError(f"row {row}: {column} names a file the library does not hold", path=path)
    return path


def _rel(path: Path, scene: Path) -> str:
    """``path`` relative to the scene file's folder, POSIX (scenes and library move together)."""
    rel = Path(os.path.relpath(Path(path).resolve(), scene.parent.resolve())).as_posix()
    return rel if rel.startswith("../") else "./" + rel  # anchored, never a search path


def _prim_name(text: str) -> str:
    from ..usd import make_prim_name

    return make_prim_name(text)


def _textured_material(stage, path: str, albedo: str, roughness: float, ior: float):
    from pxr import Gf, Sdf, UsdShade

    mat = UsdShade.Material.Define(stage, path)
    surface = UsdShade.Shader.Define(stage, f"{path}/Surface")
    surface.CreateIdAttr("UsdPreviewSurface")
    surface.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(float(roughness))
    surface.CreateInput("ior", Sdf.ValueTypeNames.Float).Set(float(ior))
    surface.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
    if ior <= 1.0:  # purely diffuse: the specular workflow with a black specular colour has no lobe
        surface.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
        surface.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0.0, 0.0, 0.0))
    mat.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    reader = UsdShade.Shader.Define(stage, f"{path}/TexCoord")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
    st = reader.CreateOutput("result", Sdf.ValueTypeNames.Float2)
    tex = UsdShade.Shader.Define(stage, f"{path}/Albedo")
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(albedo))
    tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
    tex.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("repeat")
    tex.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("clamp")
    tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(st)
    rgb = tex.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
    surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(rgb)
    return mat


def _constant_material(stage, path: str, colour: tuple[float, float, float], roughness: float = 1.0):
    from pxr import Gf, Sdf, UsdShade

    mat = UsdShade.Material.Define(stage, path)
    surface = UsdShade.Shader.Define(stage, f"{path}/Surface")
    surface.CreateIdAttr("UsdPreviewSurface")
    surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*colour))
    surface.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(float(roughness))
    mat.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    return mat
