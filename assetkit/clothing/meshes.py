"""Checks of a mesh accessory (headwear, facewear, glasses) with pymeshlab.

The folder holds one ``mesh.obj``, ``mesh.ply`` or ``mesh.usd[a|c]`` in metres, Y up, in the
frame of its parent joint (then moved by the sidecar's ``attach``), plus its textures.
pymeshlab reads OBJ and PLY; a USD mesh is read with pxr and handed to pymeshlab as arrays,
so every format gets the same topology checks.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..budgets import check_claim
from ..errors import BadMesh, UnreadableFile
from ..safe_io import require_regular
from .findings import Finding, finding

MESH_NAMES = ("mesh.obj", "mesh.ply", "mesh.usd", "mesh.usda", "mesh.usdc")
SIZE_RANGE_M = (0.02, 0.6)  # largest bounding-box side of a head accessory, metres
MAX_FACES = 200_000
ZERO_AREA_M2 = 1e-12


@dataclass
class MeshData:
    """A loaded triangle mesh: ``points`` (V,3) float64 metres, ``faces`` (F,3) int32,
    ``normals`` (V,3) float32 unit vertex normals, ``had_normals``: the file carried them;
    ``uv``: texture coordinates per face corner (F,3,2) float32 (u right, v up), or None."""

    points: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    had_normals: bool
    topology: dict = field(default_factory=dict)
    uv: np.ndarray | None = None

    @property
    def extent(self) -> np.ndarray:
        """Bounding box, (2,3): min and max corner."""
        return np.stack([self.points.min(axis=0), self.points.max(axis=0)])


def find_mesh(folder: str | Path) -> list[Path]:
    """The mesh files in an accessory folder (exactly one is expected)."""
    folder = Path(folder)
    return [folder / n for n in MESH_NAMES if (folder / n).is_file()]


def _file_has_normals(path: Path) -> bool:
    suffix = path.suffix.lower()
    if suffix == ".obj":
        with open(path, "rb") as fh:
            return any(line.startswith(b"vn ") for line in fh)
    if suffix == ".ply":
        with open(path, "rb") as fh:
            head = fh.read(4096).split(b"end_header")[0]
        return b" nx" in head
    return False


def _read_usd_mesh(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Points (V,3), triangulated faces (F,3), vertex normals or None and corner UVs
    (F,3,2) or None (primvar ``st``) from the first ``UsdGeom.Mesh`` of a USD file (fan
    triangulation of polygons)."""
    from pxr import Usd, UsdGeom

    try:
        stage = Usd.Stage.Open(str(path))
    except Exception as exc:
        raise BadMesh(f"mesh does not open as USD ({str(exc).strip().splitlines()[-1]})", path=path) from None
    mesh = next((UsdGeom.Mesh(p) for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)), None)
    if mesh is None:
        raise BadMesh("USD file holds no Mesh prim", path=path)
    try:  # odd files declare e.g. `float[] points` or `float[] faceVertexIndices`
        points = np.asarray(mesh.GetPointsAttr().Get() or [], dtype=np.float64)
        counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get() or [], dtype=np.int64)
        indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int64)
    except (TypeError, ValueError) as exc:
        raise BadMesh(f"mesh attributes have unexpected types ({exc})", path=path) from None
    for name, arr, ndim in (("points", points, 2), ("faceVertexCounts", counts, 1), ("faceVertexIndices", indices, 1)):
        if arr.size and (arr.ndim != ndim or (ndim == 2 and arr.shape[1] != 3)):
            raise BadMesh(f"mesh {name} has shape {arr.shape}; expected {'(V, 3)' if ndim == 2 else '(N,)'}", path=path)
    points = points.reshape(-1, 3)
    if not np.isfinite(points).all():
        raise BadMesh("mesh points hold NaN or Inf", path=path)
    if counts.sum() != indices.size or (counts < 3).any():
        raise BadMesh("faceVertexCounts and faceVertexIndices disagree", path=path)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    # Fan triangulation, vectorised: polygon k with c corners gives triangles (0, j, j+1), j=1..c-2.
    tri_per = counts - 2
    poly = np.repeat(np.arange(counts.size), tri_per)
    j = np.arange(tri_per.sum()) - np.repeat(np.cumsum(tri_per) - tri_per, tri_per) + 1
    corners = np.stack([starts[poly], starts[poly] + j, starts[poly] + j + 1], axis=1)  # into faceVertexIndices
    faces = indices[corners]
    if faces.size and (faces.max() >= len(points) or faces.min() < 0):
        raise BadMesh("face indices point past the vertex list", path=path)
    normals = mesh.GetNormalsAttr().Get()
    normals = None if normals is None else np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if normals is not None and len(normals) != len(points):
        normals = None  # face-varying normals: recomputed per vertex
    uv = None
    pv = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    if pv and pv.HasValue():
        vals = np.asarray(pv.ComputeFlattened(), dtype=np.float32).reshape(-1, 2)
        interp = pv.GetInterpolation()
        if interp == UsdGeom.Tokens.vertex and len(vals) == len(points):
            uv = vals[faces]
        elif interp == UsdGeom.Tokens.faceVarying and len(vals) == indices.size:
            uv = vals[corners]
    return points, faces.astype(np.int32), normals, uv


def _declared_counts(path: Path) -> tuple[int, int] | None:
    """(vertices, valid faces) an OBJ file declares, (vertices, -1) for PLY, None otherwise.

    pymeshlab silently drops vertices with NaN/Inf coordinates and faces whose indices point
    past the vertex list; the OBJ text is checked here so that such files are rejected with the
    reason instead. Degenerate faces (fewer than 3 distinct vertices) are not counted: pymeshlab
    drops those too, rightly. PLY headers give the vertex count only (their faces may be binary)."""
    suffix = path.suffix.lower()
    if suffix == ".obj":
        v = f = 0
        with open(path, "rb") as fh:
            for lineno, raw in enumerate(fh, start=1):
                words = raw.split(b"#", 1)[0].split()
                if not words:
                    continue
                if words[0] == b"v":
                    v += 1
                    try:
                        xyz = [float(w) for w in words[1:4]]
                    except ValueError:
                        raise BadMesh(
                            f"line {lineno}: vertex {v} has a coordinate that is not a number", path=path
                        ) from None
                    if len(xyz) < 3 or not all(np.isfinite(xyz)):
                        raise BadMesh(f"line {lineno}: vertex {v} has a NaN, Inf or missing coordinate", path=path)
                elif words[0] == b"f":
                    try:
                        idx = [int(w.split(b"/", 1)[0]) for w in words[1:]]
                    except ValueError:
                        raise BadMesh(f"line {lineno}: face has an index that is not an integer", path=path) from None
                    resolved = [i if i > 0 else v + 1 + i for i in idx]  # negative indices count back
                    bad = [i for i, r in zip(idx, resolved, strict=True) if not 1 <= r <= v]
                    if bad:
                        raise BadMesh(
                            f"line {lineno}: face references vertex {bad[0]}, but only {v} vertices "
                            "are defined before it",
                            path=path,
                        )
                    if len(set(resolved)) >= 3:
                        f += 1
        return v, f
    if suffix == ".ply":
        counts = {}
        with open(path, "rb") as fh:
            for raw in fh:
                words = raw.split()
                if words[:1] == [b"element"] and len(words) >= 3 and words[2].isdigit():
                    counts[words[1].decode("ascii", "replace")] = int(words[2])
                if words[:1] == [b"end_header"]:
                    break
        return counts.get("vertex", 0), -1
    return None


_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2}
_PLY_HEADER_MAX = 1 << 16


def _check_ply_claims(path: Path, size: int) -> None:
    """Refuse a PLY whose header claims more elements than the file's bytes can hold, before
    pymeshlab allocates for them (a 249-byte file claiming 2e8 vertices peaked at 15.8 GB).

    Each element row needs at least one byte per property in binary (two in ASCII: a digit
    and a separator); the claim is compared with the bytes after the header."""
    with open(path, "rb") as fh:
        head = fh.read(_PLY_HEADER_MAX)
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        return  # no header to trust: pymeshlab reports what is wrong without allocating
    binary = b"binary" in head[:end]
    body = size - (end + len(b"end_header") + 1)
    claimed = 0
    element, count, props = None, 0, 0

    def close() -> int:
        per_row = max(1, props) * (1 if binary else 2)
        return count * per_row if element is not None else 0

    for raw in head[:end].splitlines():
        words = raw.split()
        if words[:1] == [b"element"] and len(words) >= 3:
            claimed += close()
            try:
                element, count, props = words[1], int(words[2]), 0
            except ValueError:
                raise BadMesh(f"PLY element {words[1]!r} has a count that is not an integer", path=path) from None
            if count < 0:
                raise BadMesh(f"PLY element {words[1]!r} has a negative count", path=path)
        elif words[:1] == [b"property"] and element is not None:
            props += 1
    claimed += close()
    check_claim(claimed, max(0, body), "the PLY header's elements", str(path))


def load_mesh(path: str | Path) -> MeshData:
    """Load a mesh file into a :class:`MeshData`; raise :class:`BadMesh` if it does not load or
    is empty (no vertices or no faces)."""
    import pymeshlab

    path = Path(path)
    size = require_regular(path, "mesh file").st_size  # FIFOs and devices would block or never end
    if path.suffix.lower() == ".ply":
        _check_ply_claims(path, size)
    elif path.suffix.lower() in (".usd", ".usda", ".usdc"):
        from ..usd import check_source_layers

        check_source_layers(path, "mesh file")
    ms = pymeshlab.MeshSet()
    declared: tuple[int, int] | None = None
    had_normals = False
    uv = None
    try:
        if path.suffix.lower() in (".usd", ".usda", ".usdc"):
            pts, faces, normals, uv = _read_usd_mesh(path)
            if len(pts) == 0 or len(faces) == 0:
                raise BadMesh("mesh is empty (no vertices or no faces)", path=path)
            had_normals = normals is not None
            kwargs = {"v_normals_matrix": normals} if had_normals else {}
            ms.add_mesh(pymeshlab.Mesh(vertex_matrix=pts, face_matrix=faces, **kwargs))
        else:
            had_normals = _file_has_normals(path)
            # The OBJ text is checked *before* pymeshlab parses it: pymeshlab writes out of
            # bounds for a face that references a vertex past the list (heap corruption that
            # crashes the process later), so such a file must never reach it.
            declared = _declared_counts(path)
            ms.load_new_mesh(str(path))
    except pymeshlab.PyMeshLabException as exc:
        detail = [ln for ln in str(exc).strip().splitlines() if ln.strip()]
        raise BadMesh(f"mesh does not load ({detail[-1] if detail else 'unknown error'})", path=path) from None
    m = ms.current_mesh()
    if m.vertex_number() == 0 or m.face_number() == 0:
        raise BadMesh(f"mesh is empty ({m.vertex_number()} vertices, {m.face_number()} faces)", path=path)
    if declared is not None:
        dv, df = declared
        if m.vertex_number() < dv:
            raise BadMesh(
                f"the file declares {dv} vertices but only {m.vertex_number()} load: some have invalid "
                "(NaN/Inf or unparsable) coordinates",
                path=path,
            )
        if df >= 0 and m.face_number() < df:  # polygons are triangulated on load, so more faces is fine
            raise BadMesh(
                f"the file declares {df} valid faces but only {m.face_number()} load: faces were dropped", path=path
            )
    topology = dict(ms.get_topological_measures())
    if not had_normals:
        ms.compute_normal_per_vertex(weightmode="By Angle")
    faces = np.asarray(m.face_matrix(), dtype=np.int32)
    if uv is None and m.has_wedge_tex_coord():
        uv = np.asarray(m.wedge_tex_coord_matrix(), dtype=np.float32).reshape(-1, 3, 2)
    elif uv is None and m.has_vertex_tex_coord():
        uv = np.asarray(m.vertex_tex_coord_matrix(), dtype=np.float32)[faces]
    points = np.asarray(m.vertex_matrix(), dtype=np.float64)
    normals = np.asarray(m.vertex_normal_matrix(), dtype=np.float64)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(length > 0, normals / np.maximum(length, 1e-30), [0.0, 1.0, 0.0])
    return MeshData(points, faces, normals.astype(np.float32), had_normals, topology, uv)


def face_areas(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Triangle areas (F,), square metres, from points (V,3) and faces (F,3)."""
    a, b, c = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


def check_size(mesh: MeshData, asset_id: str = "", file: str = "") -> list[Finding]:
    """Largest bounding-box side in :data:`SIZE_RANGE_M`; 100x or 1000x that is a file in
    centimetres or millimetres."""
    size = float(np.ptp(mesh.points, axis=0).max())
    lo, hi = SIZE_RANGE_M
    if lo <= size <= hi:
        return []
    if lo * 100 <= size <= hi * 100:
        hint = "it looks like centimetres; export in metres (scale 0.01)"
    elif lo * 1000 <= size <= hi * 1000:
        hint = "it looks like millimetres; export in metres (scale 0.001)"
    else:
        hint = "no head accessory is that size"
    return [
        finding(
            "error",
            "mesh.size",
            f"bounding box is {size:.4g} units across; expected {lo:g}-{hi:g} m for a head accessory: {hint}",
            asset_id,
            file,
        )
    ]


def check_mesh(mesh: MeshData, asset_id: str = "", file: str = "") -> list[Finding]:
    """Structural checks of a loaded mesh (see the module docstring for severities)."""
    t = mesh.topology
    out: list[Finding] = []

    def add(sev, check, msg):
        out.append(finding(sev, check, msg, asset_id, file))

    v, f = len(mesh.points), len(mesh.faces)
    add("info", "mesh.counts", f"{v} vertices, {f} faces")
    if not np.isfinite(mesh.points).all():
        add("error", "mesh.finite", "vertex positions hold NaN or Inf")
        return out
    if f > MAX_FACES:
        add("warning", "mesh.counts", f"{f} faces is heavy for an accessory (more than {MAX_FACES})")
    if t.get("non_two_manifold_edges", 0):
        add("warning", "mesh.manifold", f"{t['non_two_manifold_edges']} non-manifold edges")
    if t.get("non_two_manifold_vertices", 0):
        add("warning", "mesh.manifold", f"{t['non_two_manifold_vertices']} non-manifold vertices")
    if t.get("unreferenced_vertices", 0):
        add("warning", "mesh.unreferenced", f"{t['unreferenced_vertices']} vertices are used by no face")
    if t.get("boundary_edges", 0):
        holes = t.get("number_holes", -1)
        add(
            "info",
            "mesh.boundary",
            f"{t['boundary_edges']} boundary edges"
            + (f", {holes} holes" if holes is not None and holes >= 0 else "")
            + " (an open shell)",
        )
    comps = t.get("connected_components_number", 1)
    if comps > 1:
        add("info", "mesh.components", f"{comps} connected components")
    zero = int((face_areas(mesh.points, mesh.faces) <= ZERO_AREA_M2).sum())
    if zero:
        add("warning", "mesh.zero_area", f"{zero} zero-area faces")
    if not mesh.had_normals:
        add("warning", "mesh.normals", "the file has no normals; vertex normals were computed from the faces")
    out += check_size(mesh, asset_id, file)
    return out


def check_uv(mesh: MeshData, textures: dict[str, str], asset_id: str = "", file: str = "") -> list[Finding]:
    """Material textures (role -> file) need texture coordinates to be bound."""
    if textures and mesh.uv is None:
        return [
            finding(
                "warning",
                "mesh.uv",
                f"{', '.join(sorted(textures.values()))} cannot be bound: the mesh "
                "has no texture coordinates (stored, not used by the payload's material)",
                asset_id,
                file,
            )
        ]
    if mesh.uv is not None and not np.isfinite(mesh.uv).all():
        return [finding("error", "mesh.uv", "texture coordinates hold NaN or Inf", asset_id, file)]
    return []


def check_accessory_folder(folder: str | Path, asset_id: str = "") -> tuple[MeshData | None, list[Finding]]:
    """Find, load and check the mesh of an accessory folder; findings for every problem."""
    folder = Path(folder)
    meshes = find_mesh(folder)
    if not meshes:
        return None, [
            finding("error", "mesh.present", f"no mesh file (expected one of {', '.join(MESH_NAMES)})", asset_id)
        ]
    if len(meshes) > 1:
        return None, [
            finding(
                "error",
                "mesh.present",
                f"{len(meshes)} mesh files ({', '.join(p.name for p in meshes)}); keep one",
                asset_id,
            )
        ]
    try:
        mesh = load_mesh(meshes[0])
    except (BadMesh, UnreadableFile) as exc:
        return None, [finding("error", "mesh.load", exc.message, asset_id, meshes[0].name)]
    return mesh, check_mesh(mesh, asset_id, meshes[0].name)
