"""Synthetic clothing for the embedded default library, in the real ``<category>/<name>/``
layout with ``asset.json`` sidecars.

Garments are displacement maps (256x256) in a stand-in for the body's UV atlas
(:data:`UV_REGIONS`, rectangles in UV space, u right, v up): each garment covers a set of
regions with an opacity mask, a displacement of a few millimetres with a woven ripple, a
normal map derived from that displacement, sRGB albedo, roughness and metallic. Displacement
is 16-bit PNG or half-float EXR. Accessories are pymeshlab meshes in metres in the head
joint's frame (Y up, +Z the face's forward direction): a cap (OBJ), glasses (PLY) and a mask
(USD). One tunic is deliberately in conflict with trousers on the same layer, so the
sampler's conflict rule has something to do.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

RES = 256
LICENCE = "CC0-1.0 (synthetic, assetkit embedded default library)"
# (u0, v0, u1, v1) in UV space; the left/right names are the body's.
UV_REGIONS = {
    "torso": (0.02, 0.55, 0.40, 0.98),
    "pelvis": (0.02, 0.40, 0.40, 0.53),
    "upper_arm_l": (0.42, 0.76, 0.56, 0.98),
    "upper_arm_r": (0.42, 0.52, 0.56, 0.74),
    "forearm_l": (0.58, 0.76, 0.70, 0.98),
    "forearm_r": (0.58, 0.52, 0.70, 0.74),
    "wrist_l": (0.72, 0.76, 0.77, 0.98),
    "wrist_r": (0.72, 0.52, 0.77, 0.74),
    "hand_l": (0.79, 0.76, 0.88, 0.98),
    "hand_r": (0.79, 0.52, 0.88, 0.74),
    "finger_l": (0.90, 0.76, 0.98, 0.98),
    "finger_r": (0.90, 0.52, 0.98, 0.74),
    "thigh_l": (0.02, 0.20, 0.20, 0.38),
    "thigh_r": (0.22, 0.20, 0.40, 0.38),
    "shin_l": (0.42, 0.20, 0.60, 0.38),
    "shin_r": (0.62, 0.20, 0.80, 0.38),
    "foot_l": (0.42, 0.02, 0.60, 0.18),
    "foot_r": (0.62, 0.02, 0.80, 0.18),
}
_LEGS = ["pelvis", "thigh_l", "thigh_r", "shin_l", "shin_r"]
_FEET = ["foot_l", "foot_r"]

# name -> (category, regions, sidecar extras, albedo sRGB, roughness, metallic, displacement format)
GARMENTS: dict[str, tuple[str, list[str], dict[str, Any], tuple[float, float, float], float, float, str]] = {
    "top/tshirt": ("top", ["torso", "upper_arm_l", "upper_arm_r"], {"layer": 1}, (0.85, 0.85, 0.82), 0.8, 0.0, "png16"),
    "top/longsleeve": (
        "top",
        ["torso", "upper_arm_l", "upper_arm_r", "forearm_l", "forearm_r"],
        {"layer": 1},
        (0.20, 0.28, 0.45),
        0.75,
        0.0,
        "exr",
    ),
    "top/blouse": (
        "top",
        ["torso", "upper_arm_l", "upper_arm_r"],
        {"layer": 1, "gender_fit": "female", "normal_convention": "directx"},
        (0.90, 0.70, 0.75),
        0.6,
        0.0,
        "png16",
    ),
    "top/tunic": ("top", ["torso", "pelvis"], {"layer": 1}, (0.55, 0.40, 0.25), 0.85, 0.0, "png16"),
    "top/dress": (
        "top",
        ["torso", "pelvis", "thigh_l", "thigh_r"],
        {"layer": 1, "one_piece": True, "gender_fit": "female"},
        (0.60, 0.10, 0.15),
        0.7,
        0.0,
        "exr",
    ),
    "top/overall": (
        "top",
        ["torso", *_LEGS, *_FEET],
        {"layer": 1, "one_piece": True, "gender_fit": "male"},
        (0.25, 0.30, 0.35),
        0.9,
        0.0,
        "png16",
    ),
    "bottom/jeans_sneakers": ("bottom", [*_LEGS, *_FEET], {"layer": 1}, (0.15, 0.22, 0.40), 0.85, 0.0, "png16"),
    "bottom/shorts_sandals": (
        "bottom",
        ["pelvis", "thigh_l", "thigh_r", *_FEET],
        {"layer": 1},
        (0.75, 0.65, 0.45),
        0.8,
        0.0,
        "exr",
    ),
    "bottom/skirt_boots": (
        "bottom",
        ["pelvis", "thigh_l", "thigh_r", *_FEET],
        {"layer": 2, "gender_fit": "female"},
        (0.10, 0.10, 0.12),
        0.6,
        0.0,
        "png16",
    ),
    "bottom/chinos_loafers": (
        "bottom",
        [*_LEGS, *_FEET],
        {"layer": 1, "gender_fit": "male"},
        (0.70, 0.60, 0.45),
        0.8,
        0.0,
        "png16",
    ),
    "gloves/wool_pair": (
        "gloves",
        ["hand_l", "hand_r", "finger_l", "finger_r"],
        {"layer": 2, "side": "both"},
        (0.30, 0.30, 0.32),
        0.95,
        0.0,
        "png16",
    ),
    "gloves/work_left": (
        "gloves",
        ["hand_l", "finger_l"],
        {"layer": 2, "side": "left"},
        (0.55, 0.45, 0.30),
        0.9,
        0.0,
        "png16",
    ),
    "watch/steel_left": ("watch", ["wrist_l"], {"layer": 3, "side": "left"}, (0.75, 0.75, 0.78), 0.3, 1.0, "exr"),
    "watch/sport_right": ("watch", ["wrist_r"], {"layer": 3, "side": "right"}, (0.10, 0.10, 0.10), 0.5, 0.0, "png16"),
    "bracelet/beads_pair": (
        "bracelet",
        ["wrist_l", "wrist_r"],
        {"layer": 4, "side": "both"},
        (0.50, 0.30, 0.20),
        0.5,
        0.0,
        "png16",
    ),
    "bracelet/cuff_right": (
        "bracelet",
        ["wrist_r"],
        {"layer": 4, "side": "right"},
        (0.85, 0.70, 0.30),
        0.25,
        1.0,
        "png16",
    ),
    "ring/gold_band_left": ("ring", ["finger_l"], {"layer": 3, "side": "left"}, (0.90, 0.75, 0.35), 0.2, 1.0, "png16"),
    "ring/silver_pair": (
        "ring",
        ["finger_l", "finger_r"],
        {"layer": 3, "side": "both"},
        (0.80, 0.80, 0.82),
        0.2,
        1.0,
        "exr",
    ),
}


def _region_mask(names: list[str]) -> np.ndarray:
    """Bool (RES,RES), image orientation (row 0 = v 1)."""
    u = (np.arange(RES) + 0.5) / RES
    v = 1.0 - (np.arange(RES) + 0.5) / RES
    mask = np.zeros((RES, RES), dtype=bool)
    for n in names:
        u0, v0, u1, v1 = UV_REGIONS[n]
        mask |= ((v >= v0) & (v <= v1))[:, None] & ((u >= u0) & (u <= u1))[None, :]
    return mask


def _write(path: Path, pixels: np.ndarray, fmt: str) -> None:
    import OpenImageIO as oiio

    pixels = pixels if pixels.ndim == 3 else pixels[..., None]
    h, w, c = pixels.shape
    types = {"uint8": oiio.UINT8, "uint16": oiio.UINT16, "half": oiio.HALF}
    spec = oiio.ImageSpec(w, h, c, types[fmt])
    spec.attribute("oiio:UnassociatedAlpha", 1)  # straight alpha, as assetkit reads maps
    if path.suffix == ".exr":
        spec.attribute("DateTime", "2024:06:13 00:00:00")  # fixed, so sources are byte-stable
    out = oiio.ImageOutput.create(str(path))
    if out is None or not out.open(str(path), spec):
        raise RuntimeError(f"cannot write {path}: {oiio.geterror()}")
    if fmt == "uint8":
        data = np.clip(np.rint(pixels * 255.0), 0, 255).astype(np.uint8)
    elif fmt == "uint16":
        data = np.clip(np.rint(pixels * 65535.0), 0, 65535).astype(np.uint16)
    else:
        data = pixels.astype(np.float16)
    out.write_image(data)
    out.close()


def garment_maps(
    regions: list[str],
    albedo_rgb,
    roughness: float,
    metallic: float,
    convention: str,
    rng: np.random.Generator,
    midlevel: float = 0.5,
    scale: float = 0.01,
) -> dict[str, np.ndarray]:
    """Maps of one garment, float (RES,RES[,3]) in [0,1]: albedo sRGB-encoded, the rest raw.
    Displacement ``d`` means ``(d - midlevel) * scale`` metres off the skin."""
    mask = _region_mask(regions)
    yy, xx = np.mgrid[0:RES, 0:RES].astype(np.float64)
    period = rng.uniform(5.0, 9.0)
    weave = 0.5 + 0.5 * np.sin(2 * np.pi * xx / period) * np.sin(2 * np.pi * yy / period)
    thickness = rng.uniform(0.25, 0.35)  # 2.5-3.5 mm at scale 0.01 m
    disp = np.where(mask, midlevel + thickness + 0.06 * weave, midlevel)
    height = (disp - midlevel) * scale  # metres
    texel = 2.0 / RES  # metres per texel, roughly: the atlas spans about 2 m of body surface
    dh_dcol = np.gradient(height, axis=1) / texel
    dh_drow = np.gradient(height, axis=0) / texel
    # OpenGL tangent space: +X along u (columns), +Y along v (up = decreasing rows).
    n = np.stack([-dh_dcol, dh_drow, np.ones_like(height)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    if convention == "directx":
        n[..., 1] *= -1.0
    albedo = np.clip(np.asarray(albedo_rgb)[None, None, :] * (0.9 + 0.1 * weave[..., None]), 0.0, 1.0)
    albedo = np.where(mask[..., None], albedo, 0.5)
    rough = np.where(mask, np.clip(roughness + 0.05 * (weave - 0.5), 0.0, 1.0), 1.0)
    metal = np.where(mask, metallic, 0.0)
    return {
        "albedo": albedo,
        "displacement": disp,
        "normal": 0.5 * (n + 1.0),
        "roughness": rough,
        "metallic": metal,
        "opacity": mask.astype(np.float64),
    }


def _make_garments(root: Path, rng: np.random.Generator) -> None:
    for asset_id, (cat, regions, extras, rgb, rough, metal, disp_fmt) in GARMENTS.items():
        folder = root / asset_id
        folder.mkdir(parents=True, exist_ok=True)
        name = asset_id.split("/")[1]
        side = {"side": extras["side"]} if "side" in extras else {}
        sidecar = {
            "category": cat,
            "name": name,
            "licence": LICENCE,
            "tags": ["synthetic", cat],
            "gender_fit": extras.get("gender_fit", "unisex"),
            "displacement_scale": 0.01,
            "displacement_midlevel": 0.5,
            "normal_convention": extras.get("normal_convention", "opengl"),
            "layer": extras["layer"],
            **side,
        }
        if extras.get("one_piece"):
            sidecar["one_piece"] = True
        (folder / "asset.json").write_text(json.dumps(sidecar, indent=2, sort_keys=True) + "\n")
        maps = garment_maps(regions, rgb, rough, metal, sidecar["normal_convention"], rng)
        _write(folder / "albedo.png", maps["albedo"], "uint8")
        if disp_fmt == "exr":
            _write(folder / "displacement.exr", maps["displacement"], "half")
        else:
            _write(folder / "displacement.png", maps["displacement"], "uint16")
        _write(folder / "normal.png", maps["normal"], "uint8")
        _write(folder / "roughness.png", maps["roughness"], "uint8")
        _write(folder / "metallic.png", maps["metallic"], "uint8")
        _write(folder / "opacity.png", maps["opacity"], "uint8")


def _transform(ms, t=(0.0, 0.0, 0.0), r=(0.0, 0.0, 0.0), s=(1.0, 1.0, 1.0)) -> None:
    ms.compute_matrix_from_translation_rotation_scale(
        translationx=t[0],
        translationy=t[1],
        translationz=t[2],
        rotationx=r[0],
        rotationy=r[1],
        rotationz=r[2],
        scalex=s[0],
        scaley=s[1],
        scalez=s[2],
    )


def cap_mesh():
    """A baseball cap in the head frame (Y up, +Z forward), metres: a spherical crown (radius
    0.1 m, 140° across: 0.19 m wide, 0.066 m high) rising from y = 0 to its apex on +Y, and a
    flat visor at y = 0 reaching 0.16 m forward of the crown's axis."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.create_sphere_cap(angle=140, subdiv=3)  # base circle at z = 0, apex on +Z
    # pymeshlab turns by -angle about an axis (clockwise seen from +X): +90 about X takes +Z to +Y
    _transform(ms, r=(90.0, 0.0, 0.0), s=(0.1, 0.1, 0.1))
    crown_radius = 0.1 * math.sin(math.radians(70.0))
    ms.create_annulus(internalradius=crown_radius / 0.16, externalradius=1.0, sides=48)  # in the XY plane
    _transform(ms, r=(90.0, 0.0, 0.0), s=(0.16, 0.16, 0.16))  # flat at y = 0, about the crown's axis
    ms.compute_selection_by_condition_per_face(condselect="(z0 < 0.03) || (z1 < 0.03) || (z2 < 0.03)")
    ms.meshing_remove_selected_faces()  # keep the front: the visor
    ms.meshing_remove_unreferenced_vertices()
    _transform(ms, s=(0.75, 1.0, 1.0))  # narrower than long, as visors are
    ms.generate_by_merging_visible_meshes()
    return ms


def glasses_mesh():
    """Glasses: two round rims (tori, 25 mm radius) and a bridge, in the XY plane facing +Z."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    for x in (-0.032, 0.032):
        ms.create_torus(hradius=0.025, vradius=0.002, hsubdiv=32, vsubdiv=8)
        _transform(ms, t=(x, 0.0, 0.0))
    ms.create_cone(r0=0.0015, r1=0.0015, h=0.016, subdiv=12)  # along Y
    _transform(ms, r=(0.0, 0.0, 90.0))
    ms.generate_by_merging_visible_meshes()
    return ms


def mask_mesh():
    """A face mask: a spherical cap (radius 0.09 m) facing +Z, flattened to the face."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.create_sphere_cap(angle=60, subdiv=3)
    _transform(ms, s=(0.09, 0.07, 0.05))
    return ms


def _planar_uvs(ms) -> None:
    """Texture coordinates by planar projection on x, y (0.3 m square), per vertex and per
    wedge (face corner), so every writer can save them."""
    ms.compute_texcoord_by_function_per_vertex(u="x / 0.3 + 0.5", v="y / 0.3 + 0.5")
    ms.compute_texcoord_transfer_vertex_to_wedge()


def _write_usd_mesh(ms, path: Path) -> None:
    """Write pymeshlab's current mesh as a USD mesh file (points, counts, indices, normals, st)."""
    from pxr import Sdf, Usd, UsdGeom, Vt

    m = ms.current_mesh()
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    mesh = UsdGeom.Mesh.Define(stage, "/Mask")
    stage.SetDefaultPrim(mesh.GetPrim())
    pts = m.vertex_matrix().astype(np.float32)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(m.face_number(), 3, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(m.face_matrix().reshape(-1).astype(np.int32)))
    ms.compute_normal_per_vertex()
    nrm = m.vertex_normal_matrix()
    nrm = (nrm / np.linalg.norm(nrm, axis=1, keepdims=True)).astype(np.float32)
    mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(nrm))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
    st.Set(Vt.Vec2fArray.FromNumpy(m.vertex_tex_coord_matrix().astype(np.float32)))
    stage.GetRootLayer().Export(str(path))


ACCESSORIES = {
    "headwear/baseball_cap": ("mesh.obj", cap_mesh, [0.0, 0.17, 0.01], (0.15, 0.20, 0.55)),
    "glasses/round_glasses": ("mesh.ply", glasses_mesh, [0.0, 0.09, 0.11], (0.10, 0.08, 0.06)),
    "facewear/surgical_mask": ("mesh.usda", mask_mesh, [0.0, 0.03, 0.06], (0.55, 0.75, 0.85)),
}


def _make_accessories(root: Path) -> None:
    for asset_id, (mesh_name, build, translate, rgb) in ACCESSORIES.items():
        cat, name = asset_id.split("/")
        folder = root / asset_id
        folder.mkdir(parents=True, exist_ok=True)
        attach = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [*translate, 1.0]]
        sidecar = {
            "category": cat,
            "name": name,
            "licence": LICENCE,
            "tags": ["synthetic", cat],
            "gender_fit": "unisex",
            "attach": attach,
        }
        (folder / "asset.json").write_text(json.dumps(sidecar, indent=2, sort_keys=True) + "\n")
        ms = build()
        _planar_uvs(ms)
        if mesh_name.endswith(".usda"):
            _write_usd_mesh(ms, folder / mesh_name)
        elif mesh_name.endswith(".ply"):
            ms.save_current_mesh(
                str(folder / mesh_name), binary=False, save_vertex_normal=True, save_wedge_texcoord=True
            )
        else:
            ms.save_current_mesh(str(folder / mesh_name), save_vertex_normal=True, save_wedge_texcoord=True)
        _write(folder / "albedo.png", np.broadcast_to(np.asarray(rgb), (64, 64, 3)), "uint8")


def make_sources(folder: Path, seed: int) -> list[Path]:
    """Write the clothing root ``folder/clothing`` and return it."""
    rng = np.random.default_rng([seed, 5])
    root = folder / "clothing"
    _make_garments(root, rng)
    _make_accessories(root)
    return [root]
