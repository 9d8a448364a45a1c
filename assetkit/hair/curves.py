"""Hair strands as USD ``BasisCurves``: reading and checking a source file through pxr, and the
canonical payload written into the library.

A hair file holds one or more ``UsdGeom.BasisCurves`` prims in metres, Y up, in the head
joint's frame (the frame the mesh accessories use: origin at the head joint, +Z the face's
forward direction). Checks: the file and every layer it pulls in are regular files and parse;
``metersPerUnit`` (when authored) is 1 and ``upAxis`` Y; at least one BasisCurves prim; per
prim ``curveVertexCounts`` sum to the number of points, each curve has enough vertices for its
type; ``widths`` are present, positive and as many as their interpolation needs; no NaN or
Inf; the points (with their prims' transforms applied) lie inside :data:`HEAD_BOX` — a
centimetre asset spans tens of units and is rejected as such.

The payload (``payload.usdc``) has ``/Hair`` (Xform, kind component, the default prim) with one
``BasisCurves`` per source prim, transforms baked into the points, in the source's order.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import BadCurves, UnreadableFile

HEAD_BOX = (np.array([-0.35, -0.45, -0.35]), np.array([0.35, 0.45, 0.35]))  # metres around the head joint
CENTIMETRE_SPAN = 3.0  # an asset spanning more than this many units is in centimetres, not metres
MAX_WIDTH_M = 0.01  # thicker "strands" are centimetre widths or not hair
PAYLOAD_ROOT = "Hair"


@dataclass
class CurveSet:
    """One BasisCurves prim: ``points`` (P, 3) float32 metres in the head frame, ``counts`` (C,)
    vertices per curve, ``widths`` (W,) metres with ``widths_interpolation``."""

    name: str
    points: np.ndarray
    counts: np.ndarray
    widths: np.ndarray
    widths_interpolation: str
    curve_type: str
    basis: str
    wrap: str


@dataclass
class HairCurves:
    sets: list[CurveSet]

    @property
    def curves(self) -> int:
        return int(sum(s.counts.size for s in self.sets))

    @property
    def points(self) -> int:
        return int(sum(len(s.points) for s in self.sets))

    def extent(self) -> tuple[np.ndarray, np.ndarray]:
        allp = np.concatenate([s.points for s in self.sets])
        return allp.min(axis=0), allp.max(axis=0)

    def mean_length(self) -> float:
        """Mean polyline length of a strand through its control points, metres."""
        total = 0.0
        for s in self.sets:
            seg = np.linalg.norm(np.diff(s.points.astype(np.float64), axis=0), axis=1)
            last = np.cumsum(s.counts)[:-1] - 1  # segments joining one curve's end to the next's start
            seg[last] = 0.0
            total += float(seg.sum())
        return total / max(self.curves, 1)


def _min_vertices(curve_type: str, basis: str) -> int:
    return 2 if curve_type == "linear" else 4


def _varying_count(counts: np.ndarray, curve_type: str, basis: str, wrap: str) -> int:
    """Values a ``varying`` primvar needs (UsdGeom.BasisCurves: segments + 1 per open curve)."""
    if curve_type == "linear":
        return int(counts.sum()) if wrap != "periodic" else int(counts.sum())
    step = 3 if basis == "bezier" else 1
    if wrap == "periodic":
        return int((counts // step).sum())
    return int(((counts - 4) // step + 2).sum())


def read_curves(path: str | Path) -> HairCurves:
    """Read and check a hair file; :class:`BadCurves` (or :class:`UnreadableFile`) naming the
    first problem of each kind found."""
    from pxr import Usd, UsdGeom

    from ..usd import check_source_layers

    path = Path(path)
    check_source_layers(path, "hair file")
    try:
        stage = Usd.Stage.Open(str(path))
    except Exception as exc:
        lines = [ln for ln in str(exc).strip().splitlines() if ln.strip()]
        raise UnreadableFile(
            f"hair file does not open as USD ({lines[-1] if lines else 'unknown'})", path=path
        ) from None
    if stage.HasAuthoredMetadata("metersPerUnit") and abs(UsdGeom.GetStageMetersPerUnit(stage) - 1.0) > 1e-9:
        raise BadCurves(
            f"hair file has metersPerUnit {UsdGeom.GetStageMetersPerUnit(stage):g}; hair must be authored in metres "
            "(metersPerUnit = 1)",
            path=path,
        )
    if stage.HasAuthoredMetadata("upAxis") and UsdGeom.GetStageUpAxis(stage) != UsdGeom.Tokens.y:
        raise BadCurves(f"hair file has upAxis {UsdGeom.GetStageUpAxis(stage)}; assetkit assets are Y up", path=path)
    cache = UsdGeom.XformCache()
    sets: list[CurveSet] = []
    problems: list[str] = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.BasisCurves):
            continue
        try:
            sets.append(_read_prim(UsdGeom.BasisCurves(prim), cache))
        except BadCurves as exc:
            problems.append(f"{prim.GetPath()}: {exc.message}")
    if problems:
        raise BadCurves(
            "; ".join(problems[:4]) + (f"; and {len(problems) - 4} more" if len(problems) > 4 else ""), path=path
        )
    if not sets:
        raise BadCurves("hair file holds no BasisCurves prim", path=path)
    hair = HairCurves(sets)
    lo, hi = hair.extent()
    span = float((hi - lo).max())
    if span > CENTIMETRE_SPAN:
        raise BadCurves(
            f"curves span {span:.3g} units; hair is in metres (a head is ~0.25 m), so this looks like centimetres",
            path=path,
        )
    box_lo, box_hi = HEAD_BOX
    if (lo < box_lo).any() or (hi > box_hi).any():
        raise BadCurves(
            f"curves reach {np.round(lo, 3).tolist()}..{np.round(hi, 3).tolist()} m, outside the head region "
            f"{box_lo.tolist()}..{box_hi.tolist()} m around the head joint (is it in the head joint's frame?)",
            path=path,
        )
    return hair


def _read_prim(curves, cache) -> CurveSet:
    from pxr import UsdGeom

    try:
        points = np.asarray(curves.GetPointsAttr().Get() or [], dtype=np.float64)
        counts = np.asarray(curves.GetCurveVertexCountsAttr().Get() or [], dtype=np.int64)
        widths = np.asarray(curves.GetWidthsAttr().Get() or [], dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise BadCurves(f"curve attributes have unexpected types ({exc})") from None
    if points.size and (points.ndim != 2 or points.shape[1] != 3):
        raise BadCurves(f"points have shape {points.shape}; expected (P, 3)")
    points = points.reshape(-1, 3)
    ctype = str(curves.GetTypeAttr().Get() or "cubic")
    basis = str(curves.GetBasisAttr().Get() or "bezier")
    wrap = str(curves.GetWrapAttr().Get() or "nonperiodic")
    if counts.size == 0 or len(points) == 0:
        raise BadCurves("no curves (curveVertexCounts or points empty)")
    if int(counts.sum()) != len(points):
        raise BadCurves(f"curveVertexCounts sum to {int(counts.sum())} but there are {len(points)} points")
    need = _min_vertices(ctype, basis)
    if (counts < need).any():
        raise BadCurves(f"{int((counts < need).sum())} curve(s) have fewer than {need} vertices for a {ctype} curve")
    if not np.isfinite(points).all():
        raise BadCurves("points hold NaN or Inf")
    if widths.size == 0:
        raise BadCurves("widths are missing (strand thickness is needed to render)")
    if not np.isfinite(widths).all() or (widths <= 0).any():
        raise BadCurves("widths must be finite and > 0")
    interp = str(curves.GetWidthsInterpolation())
    expected = {
        UsdGeom.Tokens.constant: 1,
        UsdGeom.Tokens.uniform: counts.size,
        UsdGeom.Tokens.vertex: len(points),
        UsdGeom.Tokens.varying: _varying_count(counts, ctype, basis, wrap),
    }.get(interp)
    if expected is None or widths.size != expected:
        raise BadCurves(f"{widths.size} widths with {interp} interpolation; expected {expected}")
    if widths.max() > MAX_WIDTH_M:
        raise BadCurves(
            f"widths reach {widths.max():.3g} m; hair strands are well under {MAX_WIDTH_M} m (centimetres?)"
        )
    m = np.asarray(cache.GetLocalToWorldTransform(curves.GetPrim()), dtype=np.float64)  # row-vector convention
    world = points @ m[:3, :3] + m[3, :3]
    return CurveSet(
        curves.GetPrim().GetName(),
        world.astype(np.float32),
        counts.astype(np.int32),
        widths.astype(np.float32),
        interp,
        ctype,
        basis,
        wrap,
    )


def write_payload(hair: HairCurves, path: str | Path) -> None:
    """Write the canonical payload (see the module docstring) to ``path`` atomically."""
    from pxr import Usd, UsdGeom, Vt

    from .. import usd
    from ..atomic import atomic_path
    from ..errors import LibraryError

    layer, _ = usd.new_layer("hair-payload", PAYLOAD_ROOT, root_type="Xform", root_kind="component")
    stage = Usd.Stage.Open(layer)
    taken: set[str] = set()
    for s in hair.sets:
        name = usd.make_prim_name(s.name)
        while name in taken:
            name += "_"
        taken.add(name)
        c = UsdGeom.BasisCurves.Define(stage, f"/{PAYLOAD_ROOT}/{name}")
        c.CreateTypeAttr(s.curve_type)
        if s.curve_type != "linear":
            c.CreateBasisAttr(s.basis)
        c.CreateWrapAttr(s.wrap)
        c.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(s.points)))
        c.CreateCurveVertexCountsAttr(Vt.IntArray.FromNumpy(s.counts))
        c.CreateWidthsAttr(Vt.FloatArray.FromNumpy(s.widths))
        c.SetWidthsInterpolation(s.widths_interpolation)
        pad = float(s.widths.max()) / 2
        ext = np.stack([s.points.min(axis=0) - pad, s.points.max(axis=0) + pad]).astype(np.float32)
        c.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(ext))
    path = Path(path)
    with atomic_path(path, suffix=".usdc") as tmp:
        if not layer.Export(str(tmp)):
            raise LibraryError("USD could not export the hair payload", path=path)


def make_strands(
    roots: np.ndarray,
    directions: np.ndarray,
    length: float | np.ndarray,
    droop: float,
    rng: np.random.Generator,
    vertices: int = 6,
    width: float = 8e-5,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Synthetic strands for the default library and tests: from ``roots`` (C, 3) along unit
    ``directions`` (C, 3), ``length`` metres, bending down by ``droop`` (metres at the tip), with a
    little per-vertex jitter. Returns (points (C*V, 3), counts (C,), widths (C*V,) tapering)."""
    c = len(roots)
    t = np.linspace(0.0, 1.0, vertices)
    length = np.broadcast_to(np.asarray(length, dtype=np.float64), (c,))
    pts = roots[:, None, :] + directions[:, None, :] * (length[:, None, None] * t[None, :, None])
    pts[..., 1] -= droop * t[None, :] ** 2
    pts += rng.normal(0.0, 0.0005, pts.shape) * t[None, :, None]
    widths = np.broadcast_to(width * (1.0 - 0.7 * t), (c, vertices))
    return pts.reshape(-1, 3), np.full(c, vertices, np.int32), widths.reshape(-1).astype(np.float32)


def write_curves_file(
    path: str | Path, prims: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]], **layer_info
) -> None:
    """Write a *source* hair file: ``prims`` name -> (points, counts, vertex widths), as
    linear BasisCurves under ``/Hair`` (the default library and the tests use it; ``layer_info``
    sets e.g. ``metersPerUnit``)."""
    from pxr import Usd, UsdGeom, Vt

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, float(layer_info.get("metersPerUnit", 1.0)))
    root = UsdGeom.Xform.Define(stage, "/Hair")
    stage.SetDefaultPrim(root.GetPrim())
    for name, (pts, counts, widths) in prims.items():
        c = UsdGeom.BasisCurves.Define(stage, f"/Hair/{name}")
        c.CreateTypeAttr(UsdGeom.Tokens.linear)
        c.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(pts, dtype=np.float32)))
        c.CreateCurveVertexCountsAttr(Vt.IntArray.FromNumpy(np.asarray(counts, dtype=np.int32)))
        if widths is not None:
            c.CreateWidthsAttr(Vt.FloatArray.FromNumpy(np.asarray(widths, dtype=np.float32)))
            c.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
    stage.GetRootLayer().Export(str(path))
