"""What the catalog browser shows: per domain a :class:`Section` of :class:`Asset` cards.

Each collector reads one domain's catalog (and, for pictures, the files it names) and returns
its section, or None when the library holds nothing of that domain. Collectors never write
to the library, except that pose classes are fitted when absent (as QA does), so that the
pose section can show them; ``fit_classes=False`` leaves them unfitted.

Pictures are PNG bytes (:mod:`assetkit.preview.images`, :mod:`assetkit.preview.gallery`); the
site writer puts them in files. Everything is sorted, so the same library gives the same site.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..library import Library
from ..preview import images as I

THUMB = 96


@dataclass
class Picture:
    caption: str
    png: bytes


@dataclass
class Asset:
    """One card and its page. ``key`` is unique in the site (``<section>/<asset id>``);
    ``facets`` are the values the section's filters select on; ``files`` are paths relative
    to the library root with their recorded sha256 (and size in bytes when the file exists)."""

    key: str
    title: str
    group: str
    attrs: dict[str, object]
    files: list[tuple[str, str, int | None]] = field(default_factory=list)
    pictures: list[Picture] = field(default_factory=list)
    facets: dict[str, str] = field(default_factory=dict)
    swatch: str = ""  # "#rrggbb" for skin tones
    subtitle: str = ""


@dataclass
class Section:
    """One domain's part of the site: assets in display order, the facets offered as filters
    (name -> values in menu order), a one-line description and notes (what is missing)."""

    name: str
    title: str
    description: str
    assets: list[Asset]
    filters: dict[str, list[str]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    pictures: list[Picture] = field(default_factory=list)  # section-level pictures (pose class galleries)


def _file_entry(library: Library, rel: str, sha: str) -> tuple[str, str, int | None]:
    path = library.root / rel
    return rel, sha, path.stat().st_size if path.is_file() else None


def _png(rgb8) -> bytes | None:
    return None if rgb8 is None else I.png_bytes(rgb8)


def _hex(rgb) -> str:
    r, g, b = (int(np.clip(round(float(v)), 0, 255)) for v in rgb)
    return f"#{r:02x}{g:02x}{b:02x}"


def collect_textures(library: Library, **_) -> Section | None:
    """Skin texture sets sorted by ITA° (darkest first), with their Monk bucket; filters by
    gender, Monk bucket and region."""
    from ..textures.catalog import read_catalog

    catalog = read_catalog(library)
    if not catalog.entries:
        return None
    entries = sorted(catalog.entries.values(), key=lambda e: (e.stats.ita_deg, e.texture_id))
    assets = []
    for e in entries:
        st = e.stats
        files = [_file_entry(library, m.file, m.sha256) for _, m in sorted(e.maps.items())]
        pictures = []
        for role, kind in (("albedo", "colour"), ("displacement", "scalar"), ("normal", "colour")):
            m = e.maps.get(role)
            png = _png(I.map_thumbnail(library.root / m.file, kind, m.colour_space, THUMB)) if m else None
            if png:
                pictures.append(Picture(role, png))
        assets.append(
            Asset(
                key=f"textures/{e.texture_id}",
                title=e.texture_id,
                group="",  # one run sorted by ITA°: the region is a filter
                subtitle=f"ITA {st.ita_deg:.1f}° · Monk {st.monk} · {e.gender} {e.region}",
                attrs={
                    "region": e.region,
                    "gender": e.gender,
                    "ITA°": round(st.ita_deg, 2),
                    "Monk bucket": st.monk,
                    "mean sRGB (8-bit)": [round(v, 1) for v in st.srgb8_mean],
                    "mean CIELAB": [round(v, 2) for v in st.lab_mean],
                    "skin pixels measured": st.pixel_count,
                    "skin mask": e.mask_source,
                    "source": e.source,
                    "licence": e.licence,
                    "content sha256": e.content_sha256,
                    "maps": ", ".join(f"{r} {m.width}×{m.height} {m.colour_space}" for r, m in sorted(e.maps.items())),
                    "ingest warnings": "; ".join(e.warnings) or "none",
                },
                files=files,
                pictures=pictures,
                facets={"gender": e.gender, "bucket": str(st.monk), "region": e.region},
                swatch=_hex(st.srgb8_mean),
            )
        )
    genders = sorted({e.gender for e in entries})
    buckets = [str(b) for b in range(1, 11)]
    return Section(
        "textures",
        "Skin textures",
        f"{len(entries)} texture sets sorted by ITA° (darker → lighter), with Monk Skin Tone buckets.",
        assets,
        filters={"gender": genders, "bucket": buckets, "region": sorted({e.region for e in entries})},
    )


def collect_clothing(library: Library, **_) -> Section | None:
    """Garments grouped by category (albedo and displacement thumbnails, coverage over the body
    UV layout) and mesh accessories (drawn front and side); filters by category and gender fit."""
    from ..clothing.catalog import read_catalog
    from ..preview.clothing import accessory_picture, body_uv_layout, garment_pictures

    catalog = read_catalog(library)
    if not catalog.entries:
        return None
    layout = body_uv_layout(library)
    assets = []
    for e in sorted(catalog.entries.values(), key=lambda e: (e.kind != "garment", e.category, e.asset_id)):
        s = e.sidecar
        attrs: dict[str, object] = {
            "kind": e.kind,
            "category": e.category,
            "gender fit": s.gender_fit,
            "licence": s.licence,
            "tags": ", ".join(s.tags) or "none",
            "source sha256": e.source_sha256,
        }
        if e.kind == "garment":
            attrs.update(
                {
                    "layer": s.layer,
                    "displacement scale (m)": s.displacement_scale,
                    "displacement midlevel": s.displacement_midlevel,
                    "normal convention": s.normal_convention or "none",
                    "resolution": f"{e.resolution[0]}×{e.resolution[1]}",
                    "UV share covered": f"{e.covered_share:.1%}",
                    "maps": ", ".join(sorted(e.maps)),
                }
            )
            pictures = [Picture(c, png) for c, png in garment_pictures(library, e, layout, THUMB)]
        else:
            attrs.update({f"mesh {k}": v for k, v in sorted(e.mesh_stats.items())})
            png = accessory_picture(library, e, THUMB)
            pictures = [Picture("mesh, front and three-quarter", png)] if png else []
        if s.side:
            attrs["side"] = s.side
        attrs["warnings"] = "; ".join(e.warnings) or "none"
        assets.append(
            Asset(
                key=f"clothing/{e.asset_id}",
                title=e.asset_id,
                group=f"{e.kind}s: {e.category}",
                subtitle=f"{e.kind} · {s.gender_fit}",
                attrs=attrs,
                files=[_file_entry(library, rel, sha) for rel, sha in sorted(e.files.items())],
                pictures=pictures,
                facets={"category": e.category, "fit": s.gender_fit},
            )
        )
    notes = (
        []
        if layout is not None
        else ["no body region mask in the texture catalog: coverage is drawn on a blank UV square"]
    )
    return Section(
        "clothing",
        "Clothing",
        f"{sum(e.kind == 'garment' for e in catalog.entries.values())} garments by category and "
        f"{sum(e.kind == 'accessory' for e in catalog.entries.values())} mesh accessories.",
        assets,
        filters={
            "category": sorted({e.category for e in catalog.entries.values()}),
            "fit": sorted({e.sidecar.gender_fit for e in catalog.entries.values()}),
        },
        notes=notes,
    )


def collect_poses(library: Library, fit_classes: bool = True, **_) -> Section | None:
    """Pose classes as galleries of representative frames (T-pose components marked), and one
    card per sequence with four frames across it; filters by dataset and gender."""
    from ..poses.catalog import read_catalog
    from ..poses.classify import ensure_classes, load_classes
    from ..preview.fk import skeleton_for
    from ..preview.gallery import class_galleries
    from ..preview.sheet import Cell, png_bytes, render_cells

    catalog = read_catalog(library)
    if not catalog.sequences:
        return None
    notes = []
    classes = load_classes(library)
    if classes is None and fit_classes:
        classes = ensure_classes(library)[0]
    if classes is None:
        notes.append("pose classes are not fitted; run `assetkit classify-poses`")
    skel = skeleton_for(library)
    if skel.note:
        notes.append(f"approximate skeleton ({skel.note})")
    pictures = [
        Picture(f"class {s.klass}: {s.count:,} frames" + (" (T-pose component)" if s.tpose else ""), png_bytes(s.image))
        for s in (class_galleries(library, classes, skeleton=skel) if classes is not None else [])
    ]
    from ..poses.frames import FrameIndex
    from ..preview.fk import forward_kinematics

    index = FrameIndex.open(library, catalog)
    assets = []
    for s, e in enumerate(index.sequences):
        first, last = int(index.offsets[s]), int(index.offsets[s + 1])
        pick = np.unique(np.linspace(first, last - 1, 4).round().astype(int))
        joints = forward_kinematics(index.gather("pose", pick).reshape(-1, 54, 3), skel, root=False)
        cells = [
            Cell(j, [f"frame {f - first}", f"t = {(f - first) / e.stored_fps:.2f} s"])
            for f, j in zip(pick, joints, strict=True)
        ]
        strip = png_bytes(render_cells(cells, skel.parents, len(cells), e.sequence_id))
        assets.append(
            Asset(
                key=f"poses/{e.sequence_id}",
                title=e.sequence_id,
                group=e.dataset,
                subtitle=f"{e.frame_count} frames · {e.stored_fps:g} fps · {e.gender}",
                attrs={
                    "dataset": e.dataset,
                    "subject": e.subject,
                    "gender": f"{e.gender} ({e.gender_origin})",
                    "frames stored": e.frame_count,
                    "stored fps": e.stored_fps,
                    "source fps": f"{e.source_fps:g} ({e.fps_origin})",
                    "duration (s)": round(e.duration, 3),
                    "source frames": e.source_frame_count,
                    "source kind": e.source_kind,
                    "surface model": e.surface_model,
                    "hands captured": f"left {e.left_hand_captured}, right {e.right_hand_captured}",
                    "betas": [round(b, 3) for b in e.betas[:10]],
                    "source file": e.source_file,
                    "frame store": f"{e.store.segment} rows {e.store.start}..{e.store.start + e.store.count - 1}",
                },
                files=[(e.source_file, e.source_sha256, None)],
                pictures=[Picture("four frames across the sequence", strip)],
                facets={"dataset": e.dataset, "gender": e.gender},
            )
        )
    libs = catalog.sorted_libraries()
    for lib_entry in libs:
        assets.append(
            Asset(
                key=f"poses/{lib_entry.library_id}",
                title=lib_entry.library_id,
                group=f"{lib_entry.kind} libraries",
                subtitle=f"{lib_entry.count:,} {lib_entry.kind} poses",
                attrs={
                    "kind": lib_entry.kind,
                    "count": lib_entry.count,
                    "side": lib_entry.side or "n/a",
                    "source file": lib_entry.source_file,
                    "source kind": lib_entry.source_kind,
                    "eye pose": lib_entry.has_eye_pose,
                    "jaw": lib_entry.has_jaw,
                    "blendshapes": len(lib_entry.names),
                },
                files=[
                    _file_entry(library, lib_entry.data_path, lib_entry.data_sha256),
                    (lib_entry.source_file, lib_entry.source_sha256, None),
                ],
                facets={"dataset": "pose libraries", "gender": "n/a"},
            )
        )
    return Section(
        "poses",
        "Poses",
        f"{len(index.sequences)} sequences, {index.n_frames:,} frames"
        + (f", {len(pictures)} pose classes" if pictures else "")
        + f", {len(libs)} hand/expression libraries.",
        assets,
        filters={
            "dataset": sorted({a.facets["dataset"] for a in assets}),
            "gender": sorted({a.facets["gender"] for a in assets}),
        },
        notes=notes,
        pictures=pictures,
    )


def collect_identity(library: Library, **_) -> Section | None:
    """The identity fits (body-shape transfer, face Gaussians) with their key figures and inputs."""
    from ..errors import AssetkitError
    from ..identity import store

    assets, notes = [], []
    for key, path, load in (
        ("body_transfer", store.body_path(library), store.load_body_fit),
        ("face_gaussians", store.face_path(library), store.load_face_fit),
    ):
        if not path.is_file():
            notes.append(
                f"no {key} fit: render recipes cannot be made until `assetkit identity fit-{key.split('_')[0]}` runs"
            )
            continue
        rel = path.relative_to(library.root).as_posix()
        try:
            stored = load(library)
        except AssetkitError as exc:
            notes.append(f"{rel}: {exc.message}")
            continue
        fit: Any = stored.fit  # BodyTransferFit or FaceGaussians, by ``key``
        attrs: dict[str, object] = {"fit hash": stored.fit_hash}
        if key == "body_transfer":
            attrs["neutral betas"] = fit.neutral_betas
            for g, t in sorted(fit.genders.items()):
                attrs[f"{g}: template residual RMS / max (mm)"] = (
                    f"{t.residuals['template_rms_mm']:.3f} / {t.residuals['template_max_mm']:.3f}"
                )
                attrs[f"{g}: transfer error RMS / max (mm)"] = (
                    f"{t.transfer_error['rms_mm']:.3f} / {t.transfer_error['max_mm']:.3f}"
                )
            inputs = [(f"{v['name']} ({g} model)", v["sha256"], None) for g, v in sorted(fit.inputs.items())]
        else:
            attrs["dimensions"] = fit.dims
            attrs["rows per label"] = ", ".join(f"{k} {v}" for k, v in sorted(fit.table["label_counts"].items()))
            for k, g in sorted(fit.fits.items()):
                attrs[f"{k}: method, shrinkage"] = f"{g.method}, {g.shrinkage:.3f}"
                attrs[f"{k}: condition number"] = round(g.condition_number, 2)
            inputs = [(f"{fit.table['name']} (face table)", fit.table["sha256"], None)]
        assets.append(
            Asset(
                key=f"identity/{key}",
                title=key.replace("_", " "),
                group="",
                subtitle=stored.fit_hash[:19],
                attrs=attrs,
                files=[_file_entry(library, rel, stored.fit_hash), *inputs],
            )
        )
    if not assets and not notes:
        return None
    return Section("identity", "Identity", f"{len(assets)} of 2 identity fits present.", assets, notes=notes)


def collect_environments(library: Library, **_) -> Section | None:
    """HDR environment maps (latlong) with their tone-mapped thumbnails and lighting statistics;
    filters by setting and lighting."""
    from ..environments.catalog import read_catalog

    catalog = read_catalog(library)
    if not catalog.entries:
        return None
    assets = []
    for e in catalog.sorted_entries():
        st, sc = e.stats, e.sidecar
        thumb = library.root / e.thumbnail if e.thumbnail else None
        png = _png(I.map_thumbnail(thumb, "colour", "sRGB", 2 * THUMB)) if thumb is not None else None
        assets.append(
            Asset(
                key=f"environments/{e.env_id}",
                title=e.env_id,
                group="",
                subtitle=f"{sc.setting or 'setting not stated'} · {st.lighting}",
                attrs={
                    "setting": sc.setting or "not stated",
                    "lighting": st.lighting,
                    "resolution": f"{e.resolution[0]}×{e.resolution[1]} {e.pixel_format}",
                    "mean luminance": round(st.mean_luminance, 4),
                    "illuminance up": round(st.illuminance_up, 4),
                    "dominant direction (Y up)": [round(v, 3) for v in st.dominant_direction],
                    "dominant share": round(st.dominant_share, 4),
                    "energy above the horizon": round(st.upper_share, 4),
                    "max luminance": round(st.max_luminance, 2),
                    "exposure (EV)": sc.exposure_ev,
                    "rotation offset (°)": sc.rotation_offset_deg,
                    "tags": ", ".join(sc.tags) or "none",
                    "licence": sc.licence,
                    "source file": e.source_file,
                },
                files=[_file_entry(library, rel, sha) for rel, sha in sorted(e.files.items())],
                pictures=[Picture("latlong, tone-mapped", png)] if png else [],
                facets={"setting": sc.setting or "not stated", "lighting": st.lighting},
            )
        )
    return Section(
        "environments",
        "Environments",
        f"{len(assets)} HDR environment maps (equirectangular).",
        assets,
        filters={k: sorted({a.facets[k] for a in assets}) for k in ("setting", "lighting")},
    )


MAX_STRANDS = 1500  # drawn per hair asset; enough to see the shape, quick to draw


def hair_strands(library: Library, entry) -> list[np.ndarray]:
    """Up to :data:`MAX_STRANDS` strands (each (n, 3) metres) of a hair asset's payload, evenly chosen."""
    from ..hair.curves import read_curves

    try:
        curves = read_curves(library.root / entry.payload)
    except Exception:  # a broken payload is a QA finding; the page lacks its drawing
        return []
    strands = []
    for cs in curves.sets:
        starts = np.concatenate([[0], np.cumsum(cs.counts)[:-1]])
        strands += [cs.points[a : a + n].astype(np.float64) for a, n in zip(starts, cs.counts, strict=True)]
    if len(strands) > MAX_STRANDS:
        strands = [strands[i] for i in np.linspace(0, len(strands) - 1, MAX_STRANDS).round().astype(int)]
    return strands


def collect_hair(library: Library, **_) -> Section | None:
    """Hair assets (BasisCurves) by kind, strands drawn front and side in their authored colour;
    filters by kind and gender fit."""
    from ..hair.catalog import read_catalog

    catalog = read_catalog(library)
    if not catalog.entries:
        return None
    assets = []
    for e in catalog.sorted_entries():
        s, st = e.sidecar, e.stats
        colour = I.hair_colour(s.melanin, s.redness)
        strands = hair_strands(library, e)
        pictures = [Picture("strands, front and side", I.png_bytes(I.curves_drawing(strands, colour, THUMB)))]
        assets.append(
            Asset(
                key=f"hair/{e.asset_id}",
                title=e.asset_id,
                group=s.kind,
                subtitle=f"{s.gender_fit} · melanin {s.melanin:g} · {st.get('curves', 0):,} curves",
                attrs={
                    "kind": s.kind,
                    "gender fit": s.gender_fit,
                    "melanin": s.melanin,
                    "redness": s.redness,
                    "length": s.length or "n/a",
                    "curves": st.get("curves", ""),
                    "points": st.get("points", ""),
                    "mean strand length (m)": round(float(st.get("mean_length_m", 0.0)), 4),
                    "extent min (m)": st.get("extent_min", ""),
                    "extent max (m)": st.get("extent_max", ""),
                    "tags": ", ".join(s.tags) or "none",
                    "licence": s.licence,
                    "payload": e.payload,
                },
                files=[_file_entry(library, rel, sha) for rel, sha in sorted(e.files.items())],
                pictures=pictures,
                facets={"kind": s.kind, "fit": s.gender_fit},
                swatch="#{:02x}{:02x}{:02x}".format(*colour),
            )
        )
    return Section(
        "hair",
        "Hair",
        f"{len(assets)} hair assets (strands parented to the head).",
        assets,
        filters={k: sorted({a.facets[k] for a in assets}) for k in ("kind", "fit")},
    )


Collector = Callable[..., Section | None]
COLLECTORS: dict[str, Collector] = {
    "textures": collect_textures,
    "clothing": collect_clothing,
    "poses": collect_poses,
    "identity": collect_identity,
    "environments": collect_environments,
    "hair": collect_hair,
}
"""Domain name -> collector. Sections follow the domain registry's order; a registered domain
without a collector is listed from its catalog's component prims (:func:`~assetkit.browse.site.generic_section`)."""
