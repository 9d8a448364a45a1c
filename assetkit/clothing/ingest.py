"""The clothing ingest domain: ``<root>/<category>/<name>/asset.json`` folders.

Per asset: hash every file of the folder (the asset's source hash); if the catalog holds
that hash, it is unchanged. Otherwise validate the sidecar and run the checks (:mod:`.maps`
for garments, :mod:`.meshes` for accessories). An asset with any error is rejected with its
messages and keeps its previously catalogued version; one with only warnings is ingested
and its warnings are recorded. Accepted files are copied into a new, never-modified folder
``data/clothing/<category>/<name>/<hash12>/`` (``files/`` plus the derived ``coverage.npy``
or ``payload.usdc``), then the catalog is rewritten once (the commit point) and folders no
entry points to are removed.
"""

from __future__ import annotations

import io
import os
import shutil
from pathlib import Path

import numpy as np

from .. import usd
from ..atomic import atomic_folder, prune_versions
from ..errors import AssetkitError, BadImage, BadMesh, BadSidecar, UnreadableFile
from ..hashing import combine_hashes, sha256_file
from ..ingest_types import IngestOptions, Outcome
from ..library import Library
from ..progress import ProgressSink
from ..safe_io import is_disk_full, library_write_error, rejection
from ..staging import collect_entries, discover_roots, map_assets
from . import paths
from .catalog import ClothingEntry, read_catalog, write_catalog
from .categories import GARMENT, category_names
from .findings import Finding, errors, finding
from .maps import CHECK_MAX_PIXELS, IMAGE_SUFFIXES, check_garment_maps, read_map, write_opengl_normal_map
from .materials import MATERIAL_ROLES
from .meshes import check_accessory_folder, check_uv
from .payload import write_payload
from .sidecar import SIDECAR_NAME, read_sidecar

MAX_MESSAGES = 4  # error messages quoted in a rejection; the rest are counted


def _root_kind(path: Path) -> str:
    """ "root" (holds ``<category>/<name>/asset.json``), "category" (a known category's folder
    holding ``<name>/asset.json``), "asset" (``asset.json`` inside, in a known category's
    folder) or "" (not clothing)."""
    try:
        if (path / "face").is_dir() or (path / "body").is_dir():
            return ""  # a texture root, whatever else it holds
        if any(p.is_file() for p in path.glob(f"*/*/{SIDECAR_NAME}")):
            return "root"
        if path.name in category_names() and any(p.is_file() for p in path.glob(f"*/{SIDECAR_NAME}")):
            return "category"
        if path.parent.name in category_names() and (path / SIDECAR_NAME).is_file():
            return "asset"
    except OSError:
        pass
    return ""


def claims_directory(path: str | Path) -> bool:
    """A clothing root holds ``<category>/<name>/asset.json``; a known category's folder or a
    single asset folder inside one is accepted too. A texture root (``face/`` or ``body/``
    inside) is never one."""
    return _root_kind(Path(path)) != ""


def _asset_files(folder: Path) -> list[str]:
    """Files of an asset folder, POSIX paths relative to it, sorted; hidden ones skipped."""
    out = []
    for dirpath, dirnames, filenames in os.walk(folder):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for f in filenames:
            if not f.startswith("."):
                out.append((Path(dirpath) / f).relative_to(folder).as_posix())
    return sorted(out)


def source_hash(folder: Path, files: list[str]) -> tuple[str, dict[str, str]]:
    """(combined hash of the asset folder, {relative file: sha256})."""
    shas = {rel: sha256_file(folder / rel) for rel in files}
    return combine_hashes(shas.items()), shas


def check_textures(folder: Path, asset_id: str) -> list[Finding]:
    """Every image beside an accessory mesh decodes."""
    out = []
    for p in sorted(folder.iterdir()):
        if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES:
            try:
                read_map(p, "texture", max_pixels=CHECK_MAX_PIXELS)
            except AssetkitError as exc:
                out.append(finding("error", "mesh.textures", exc.message, asset_id, p.name))
    return out


def material_textures(folder: Path) -> dict[str, str]:
    """Images beside an accessory mesh named for a material role (``albedo.png`` ...):
    role -> file name. Other images are stored but not bound."""
    out: dict[str, str] = {}
    for p in sorted(folder.iterdir()):
        role = p.stem.lower()
        if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES and role in MATERIAL_ROLES and role != "displacement":
            out.setdefault(role, p.name)
    return out


def _reject_message(findings: list[Finding]) -> str:
    errs = errors(findings)
    text = "; ".join(f.text() for f in errs[:MAX_MESSAGES])
    if len(errs) > MAX_MESSAGES:
        text += f"; and {len(errs) - MAX_MESSAGES} more"
    return text


def _save_npy(path: Path, arr: np.ndarray) -> None:
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    path.write_bytes(buf.getvalue())


def _store(
    library: Library, folder: Path, asset_id: str, source_sha: str, files: list[str], derive
) -> tuple[str, Path]:
    """Copy the asset into its version folder (built under a temp name, then renamed into
    place, so a killed ingest leaves no half folder). ``derive(tmp_dir)`` writes derived files.
    Returns (folder relative to the library root, absolute folder)."""
    rel = paths.version_dir(asset_id, source_sha)
    final = library.root / rel
    if final.is_dir():  # same content stored before: version folders are never modified
        return rel, final
    with atomic_folder(final) as tmp:
        for f in files:
            dst = tmp / paths.FILES / f
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(folder / f, dst)
        derive(tmp)
    return rel, final


def process_asset(
    library: Library,
    folder: Path,
    category_name: str,
    name: str,
    files: list[str],
    shas: dict[str, str],
    source_sha: str,
) -> tuple[ClothingEntry, list[Finding]]:
    """Validate, check and store one asset folder; raise an :class:`AssetkitError` if rejected."""
    asset_id = f"{category_name}/{name}"
    sidecar = read_sidecar(folder / SIDECAR_NAME, category_name, name)
    if sidecar.kind == GARMENT:
        mc = check_garment_maps(folder, sidecar, asset_id)
        findings = mc.findings
        if errors(findings):
            raise BadImage(_reject_message(findings), path=folder, asset_id=asset_id)
        derived = ["coverage.npy"]
        normal_file = mc.images["normal"].file
        if sidecar.normal_convention == "directx":
            derived.append("normal_opengl" + Path(normal_file).suffix.lower())

        def derive(tmp: Path) -> None:
            if mc.coverage is not None:  # garments always carry a coverage mask (maps checked above)
                _save_npy(tmp / "coverage.npy", mc.coverage)
            if len(derived) > 1:
                write_opengl_normal_map(folder / normal_file, tmp / derived[1])

        rel, final = _store(library, folder, asset_id, source_sha, files, derive)
        maps = {role: f"{rel}/files/{img.file}" for role, img in mc.images.items()}
        if len(derived) > 1:
            maps["normal"] = f"{rel}/{derived[1]}"
        entry = ClothingEntry(
            asset_id,
            sidecar,
            source_sha,
            rel,
            maps=maps,
            resolution=mc.resolution,
            coverage=f"{rel}/coverage.npy",
            covered_share=mc.covered_share,
        )
    else:
        mesh, findings = check_accessory_folder(folder, asset_id)
        findings += check_textures(folder, asset_id)
        textures = material_textures(folder)
        if mesh is not None:
            findings += check_uv(mesh, textures, asset_id)
        if mesh is None or errors(findings):
            raise BadMesh(_reject_message(findings), path=folder, asset_id=asset_id)
        rel_tex = {role: f"./files/{fname}" for role, fname in textures.items()}
        cat, _, name = asset_id.partition("/")
        mesh_name = usd.asset_prim_name(cat, name)
        rel, final = _store(
            library,
            folder,
            asset_id,
            source_sha,
            files,
            lambda tmp: write_payload(mesh, tmp / "payload.usdc", rel_tex, mesh_name),
        )
        t = mesh.topology
        stats = {
            "vertices": len(mesh.points),
            "faces": len(mesh.faces),
            "components": int(t.get("connected_components_number", 1)),
            "boundary_edges": int(t.get("boundary_edges", 0)),
            "size_m": float(np.ptp(mesh.points, axis=0).max()),
        }
        entry = ClothingEntry(asset_id, sidecar, source_sha, rel, payload=f"{rel}/payload.usdc", mesh_stats=stats)
        derived = ["payload.usdc"]
    stored = {f: sha256_file(final / "files" / f) for f in files}
    moved = sorted(f for f in files if stored[f] != shas[f])
    if moved:  # the version folder is left unreferenced; garbage collection removes it
        raise UnreadableFile(
            f"{', '.join(moved)} changed while being ingested; ingest again", path=folder, asset_id=asset_id
        )
    entry.files = {f"{rel}/files/{f}": stored[f] for f in files}
    entry.files.update({f"{rel}/{d}": sha256_file(final / d) for d in derived})
    entry.warnings = [f.text() for f in findings if f.severity == "warning"]
    entry.infos = [f.text() for f in findings if f.severity == "info"]
    return entry, findings


def _discover(root: Path, outcomes: list[Outcome]) -> list[tuple[Path, str, str]]:
    kind = _root_kind(root)
    if kind == "asset":
        return [(root, root.parent.name, root.name)]
    found = []
    cat_dirs = [root] if kind == "category" else sorted(p for p in root.iterdir() if not p.name.startswith("."))
    for cat_dir in cat_dirs:
        if not cat_dir.is_dir():
            outcomes.append(
                Outcome(
                    str(cat_dir),
                    "ignored",
                    message="a file at the top of a clothing root; assets sit in <category>/<name>/ folders",
                )
            )
            continue
        for asset_dir in sorted(p for p in cat_dir.iterdir() if not p.name.startswith(".")):
            if asset_dir.is_dir():
                found.append((asset_dir, cat_dir.name, asset_dir.name))
            else:
                outcomes.append(
                    Outcome(str(asset_dir), "ignored", message="not inside a <category>/<name>/ asset folder")
                )
    return found


def ingest_asset(
    store: Library, item: tuple[Path, str, str, tuple[str, str] | None]
) -> tuple[Outcome, ClothingEntry | None]:
    """One asset folder, start to end: hash, compare with the catalogued version (``item``:
    folder, category, name, and the catalogued ``(source hash, kind)`` or None), validate,
    check, store its version folder under ``store`` (the library, or a cluster run's staging
    area: :mod:`assetkit.staging`). Returns its outcome and, if ingested, its entry. Never
    raises for a bad asset; raises :class:`~assetkit.errors.LibraryError` when the library's
    disk is full (stop, commit nothing)."""
    folder, cat, name, prev = item
    asset_id, path = f"{cat}/{name}", str(folder)

    def rejected(error: str, message: str) -> tuple[Outcome, None]:
        return Outcome(path, "rejected", asset_id=asset_id, error=error, message=message), None

    try:
        files = _asset_files(folder)
        if SIDECAR_NAME not in files:
            raise BadSidecar(f"no {SIDECAR_NAME} in the asset folder", path=folder)
        sha, shas = source_hash(folder, files)
    except OSError as exc:
        return rejected("UnreadableFile", f"asset files cannot be read ({exc.strerror or exc})")
    except Exception as exc:  # any failure reading one asset is that asset's rejection
        return rejected(*rejection(exc))
    if prev is not None and prev[0] == sha:
        return Outcome(path, "unchanged", kind=prev[1], asset_id=asset_id, message="same content as catalogued"), None
    try:
        entry, _ = process_asset(store, folder, cat, name, files, shas, sha)
    except AssetkitError as exc:
        kept = "; the catalogued version is kept" if prev is not None else ""
        return rejected(type(exc).__name__, exc.message + kept)
    except OSError as exc:
        if is_disk_full(exc):  # the library's disk, not this asset: stop, commit nothing
            raise library_write_error(exc, store.root) from None
        return rejected("UnreadableFile", f"cannot be read or stored ({exc.strerror or exc})")
    except Exception as exc:  # RecursionError, an odd USD type, a pxr error: this asset only
        return rejected(*rejection(exc))
    return Outcome(path, "ingested", kind=entry.kind, asset_id=asset_id, message=_ingested_message(entry)), entry


def ingest_roots(library: Library, roots: list[Path], options: IngestOptions, progress: ProgressSink) -> list[Outcome]:
    """Ingest clothing roots; the caller holds the library lock. One outcome per asset."""
    catalog = read_catalog(library)
    outcomes: list[Outcome] = []
    assets = discover_roots(roots, _discover, outcomes)
    # duplicates are found here; every other asset is one task (in this process, or on the
    # cluster's workers), its outcome kept at its place in the input order
    seen: dict[str, str] = {}
    slots: list[Outcome | None] = []
    items: list[tuple[Path, str, str, tuple[str, str] | None]] = []
    for folder, cat, name in assets:
        asset_id = f"{cat}/{name}"
        if asset_id in seen:
            slots.append(
                Outcome(
                    str(folder),
                    "rejected",
                    asset_id=asset_id,
                    error="DuplicateAsset",
                    message=f"same asset id {asset_id!r} as {seen[asset_id]}",
                )
            )
            continue
        seen[asset_id] = str(folder)
        prev = catalog.entries.get(asset_id)
        slots.append(None)
        items.append((folder, cat, name, None if prev is None else (prev.source_sha256, prev.kind)))
    results = iter(
        map_assets(
            library,
            options.client,
            ingest_asset,
            items,
            progress=progress,
            what="clothing assets",
            unit="assets",
            main_thread_imports=("pymeshlab",),  # see MainThreadImports
        )
    )
    # a duplicate's outcome stays at its slot; every other slot takes the next task's result
    in_order = ((slot, None) if slot is not None else next(results) for slot in slots)
    if collect_entries(in_order, outcomes, catalog.entries, lambda e: e.asset_id):
        write_catalog(library, catalog)
    garbage_collect(library, {e.data_dir for e in catalog.entries.values()})
    return outcomes


def _ingested_message(e: ClothingEntry) -> str:
    if e.kind == GARMENT:
        w, h = e.resolution
        msg = f"{e.category} garment, {w}x{h} maps, covers {e.covered_share:.1%} of UV space"
    else:
        s = e.mesh_stats
        msg = f"{e.category} mesh, {s['vertices']} vertices, {s['faces']} faces, {s['size_m']:.3f} m across"
    if e.warnings:
        msg += f"; {len(e.warnings)} warning(s): " + "; ".join(e.warnings[:MAX_MESSAGES])
    return msg


def garbage_collect(library: Library, live: set[str]) -> list[Path]:
    """Remove version folders under ``data/clothing/`` that no catalog entry points to, and
    temp folders killed ingests left. Call under the library lock, after the catalog is written."""
    return prune_versions(library.root, paths.DATA, live, depth=2)
