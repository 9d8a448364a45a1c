"""Tiny clothing assets in the real ``<category>/<name>/`` layout, written inside each test's
tmp_path: 64x64 maps with OpenImageIO, meshes as hand-written OBJ/PLY text or with pxr."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .image_fixtures import write_image  # noqa: F401  (re-exported for the tests)

RES = 64
IDENTITY = [[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]]


def region(rows: slice = slice(0, 32), cols: slice = slice(0, 32), res: int = RES) -> np.ndarray:
    """Bool (res,res) mask of a rectangle of texels (image orientation)."""
    m = np.zeros((res, res), dtype=bool)
    m[rows, cols] = True
    return m


def good_maps(mask: np.ndarray | None = None, res: int = RES) -> dict[str, np.ndarray]:
    """Valid maps: sRGB 8-bit albedo, 16-bit displacement (midlevel 0.5, +0.3 inside ``mask``),
    a flat 8-bit OpenGL normal map (0.5, 0.5, 1), 8-bit roughness 0.7 and metallic 0."""
    mask = region(res=res) if mask is None else mask
    disp = np.where(mask, 0.8, 0.5)
    return {
        "albedo": np.full((res, res, 3), (200, 150, 120), dtype=np.uint8),
        "displacement": np.rint(disp * 65535).astype(np.uint16),
        "normal": np.broadcast_to(np.array([128, 128, 255], dtype=np.uint8), (res, res, 3)).copy(),
        "roughness": np.full((res, res), 178, dtype=np.uint8),
        "metallic": np.zeros((res, res), dtype=np.uint8),
    }


EXT = {"displacement": ".png"}


def garment_sidecar(category: str = "top", name: str = "shirt", **overrides) -> dict:
    d = {
        "category": category,
        "name": name,
        "licence": "CC0-1.0",
        "tags": ["test"],
        "gender_fit": "unisex",
        "displacement_scale": 0.01,
        "displacement_midlevel": 0.5,
        "normal_convention": "opengl",
        "layer": 1,
    }
    if category in ("gloves", "watch", "bracelet", "ring"):
        d["side"] = "both"
    d.update(overrides)
    return {k: v for k, v in d.items() if v is not None}


def make_garment(
    root: Path,
    category: str = "top",
    name: str = "shirt",
    maps: dict | None = None,
    sidecar: dict | str | None = None,
    exts: dict | None = None,
    drop: tuple = (),
) -> Path:
    """Write ``root/<category>/<name>/`` with ``maps`` (role -> array, or bytes written raw)
    over :func:`good_maps`, minus the roles in ``drop``. Returns the asset folder."""
    folder = Path(root) / category / name
    folder.mkdir(parents=True, exist_ok=True)
    all_maps = {**good_maps(), **(maps or {})}
    exts = {**EXT, **(exts or {})}
    for role, px in all_maps.items():
        if role in drop:
            continue
        path = folder / f"{role}{exts.get(role, '.png')}"
        if isinstance(px, bytes):
            path.write_bytes(px)
        else:
            write_image(path, px)
    side = sidecar if sidecar is not None else garment_sidecar(category, name)
    (folder / "asset.json").write_text(side if isinstance(side, str) else json.dumps(side))
    return folder


def box(size=(0.2, 0.1, 0.2), center=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """A closed box: points (8,3) metres and 12 outward-wound triangles (12,3)."""
    s = np.asarray(size) / 2
    c = np.asarray(center)
    pts = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float) * s + c
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = [t for a, b, cc, d in quads for t in ((a, b, cc), (a, cc, d))]
    return pts, np.array(tris)


def obj_text(points: np.ndarray, faces: np.ndarray, normals: bool = True, uv: bool = True) -> str:
    """OBJ text; normals point away from the centroid, UVs are the planar projection on x, y."""
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in points]
    if uv:
        lo, span = points[:, :2].min(axis=0), np.ptp(points[:, :2], axis=0) + 1e-12
        lines += [f"vt {u:.6f} {v:.6f}" for u, v in (points[:, :2] - lo) / span]
    if normals:
        n = points - points.mean(axis=0)
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in n]
    t = "{0}" if uv else ""
    nn = "{0}" if normals else ""
    corner = "{0}" if not (uv or normals) else "{0}/" + t + ("/" + nn if normals else "")
    lines += ["f " + " ".join(corner.format(i + 1) for i in f) for f in faces]
    return "\n".join(lines) + "\n"


def accessory_sidecar(category: str = "headwear", name: str = "cap", **overrides) -> dict:
    d = {"category": category, "name": name, "licence": "CC0-1.0", "tags": ["test"]}
    d.update(overrides)
    return {k: v for k, v in d.items() if v is not None}


def make_accessory(
    root: Path,
    category: str = "headwear",
    name: str = "cap",
    mesh: str | bytes | None = None,
    mesh_name: str = "mesh.obj",
    sidecar: dict | None = None,
    textures: dict | None = None,
) -> Path:
    """Write ``root/<category>/<name>/`` with a mesh file (default: a 0.2 m box with normals)."""
    folder = Path(root) / category / name
    folder.mkdir(parents=True, exist_ok=True)
    if mesh is None:
        mesh = obj_text(*box())
    target = folder / mesh_name
    target.write_bytes(mesh) if isinstance(mesh, bytes) else target.write_text(mesh)
    for fname, px in (textures or {"albedo.png": np.full((8, 8, 3), 90, dtype=np.uint8)}).items():
        if isinstance(px, bytes):
            (folder / fname).write_bytes(px)
        else:
            write_image(folder / fname, px)
    (folder / "asset.json").write_text(json.dumps(sidecar or accessory_sidecar(category, name)))
    return folder


def write_usd_mesh(
    path: Path, points: np.ndarray, counts: list[int], indices: list[int], normals: np.ndarray | None = None
) -> Path:
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(path))
    mesh = UsdGeom.Mesh.Define(stage, "/M")
    mesh.CreatePointsAttr([tuple(map(float, p)) for p in points])
    mesh.CreateFaceVertexCountsAttr(list(counts))
    mesh.CreateFaceVertexIndicesAttr(list(indices))
    if normals is not None:
        mesh.CreateNormalsAttr([tuple(map(float, p)) for p in normals])
    stage.GetRootLayer().Save()
    return path


def good_root(root: Path) -> Path:
    """A clothing root with 4 valid assets: top/shirt (upper-left block), bottom/jeans (lower
    half), gloves/pair (DirectX normals) and headwear/cap (a 0.2 m box, attach +0.17 m in y)."""
    make_garment(root, "top", "shirt")
    jeans = np.rint(np.where(region(slice(32, 64), slice(0, 64)), 0.8, 0.5) * 65535).astype(np.uint16)
    make_garment(root, "bottom", "jeans", maps={"displacement": jeans}, sidecar=garment_sidecar("bottom", "jeans"))
    make_garment(root, "gloves", "pair", sidecar=garment_sidecar("gloves", "pair", normal_convention="directx"))
    attach = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0.0, 0.17, 0.01, 1]]
    make_accessory(root, "headwear", "cap", sidecar=accessory_sidecar("headwear", "cap", attach=attach))
    return root
