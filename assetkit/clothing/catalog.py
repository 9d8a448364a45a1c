"""The clothing catalog ``catalogs/clothing.usda``.

::

    /Library                                Scope, kind assembly (defaultPrim)
    /Library/Clothing                       Scope, kind group
      /Garments/<category>/<name>           Scope, kind component: one displacement garment
        /Material                           Material (surface and displacement outputs)
          /Surface                          UsdPreviewSurface
          /TexCoord                         UsdPrimvarReader_float2 reading "st"
          /<Role>Texture                    UsdUVTexture per map (albedo sRGB, the rest raw)
      /Accessories/<category>/<name>        Xform, kind component: a mesh accessory, payload
                                            ../data/clothing/.../payload.usdc, xformOp:transform
                                            = the sidecar's attach, assetkit:parentJoint

Displacement is wired in metres: the texture's ``scale``/``bias`` map a value ``d`` to
``(d - midlevel) * displacement_scale``. Normal maps are decoded to [-1,1] with ``scale``/
``bias``; a DirectX map is wired through the OpenGL conversion ``normal_opengl.*`` that
ingest writes beside it (UsdPreviewSurface expects OpenGL's +Y). Sidecar fields are
``assetkit:sidecar:*`` attributes, check results ``assetkit:check:*``, stored files
``assetkit:file:*`` (paths relative to the library root with their sha256).
``assetkit:sidecarJson`` keeps the validated sidecar losslessly.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

from .. import usd
from ..catalog_index import CatalogEntries, read_entries
from ..library import Library
from . import paths
from .categories import ACCESSORY, GARMENT, require_category
from .maps import IMAGE_SUFFIXES
from .materials import MATERIAL_ROLES, author_preview_material
from .sidecar import Sidecar

DOMAIN = paths.NAME
ROOT = paths.PRIM


@dataclass
class ClothingEntry:
    """One catalogued asset. Paths are relative to the library root (POSIX).

    ``files``: stored file path -> sha256 (the copied source files plus derived ones);
    ``maps``: map role -> stored path (garments); ``coverage``: the downsampled coverage
    mask (uint8 (64,64) ``.npy``, garments); ``payload``: the mesh payload (accessories)."""

    asset_id: str
    sidecar: Sidecar
    source_sha256: str
    data_dir: str
    files: dict[str, str] = field(default_factory=dict)
    maps: dict[str, str] = field(default_factory=dict)
    resolution: tuple[int, int] = (0, 0)
    coverage: str = ""
    covered_share: float = 0.0
    payload: str = ""
    mesh_stats: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    infos: list[str] = field(default_factory=list)
    prim_path: str = ""

    @property
    def kind(self) -> str:
        return self.sidecar.kind

    @property
    def category(self) -> str:
        return self.sidecar.category


@dataclass
class ClothingCatalog:
    entries: dict[str, ClothingEntry] = field(default_factory=dict)

    def sorted_entries(self, kind: str | None = None) -> list[ClothingEntry]:
        return [self.entries[k] for k in sorted(self.entries) if kind is None or self.entries[k].kind == kind]


def _camel(name: str) -> str:
    head, *rest = name.split("_")
    return head + "".join(w.capitalize() for w in rest)


def _unique_name(taken: set[str], text: str, key: str) -> str:
    """A prim name for ``text`` not yet in ``taken`` ("a-b" and "a_b" both make "a_b": the
    second gets a hash suffix of its asset id)."""
    name = usd.make_prim_name(text)
    if name in taken:
        name = f"{name}_{hashlib.sha256(key.encode()).hexdigest()[:8]}"
    taken.add(name)
    return name


def _rel_from_catalog(rel: str) -> str:
    # Catalog layers live in catalogs/, data in the sibling data/: paths go one level up.
    return f"../{rel}"


def _author_material(stage, prim_path: str, entry: ClothingEntry) -> None:
    s = entry.sidecar
    textures = {role: _rel_from_catalog(rel) for role, rel in entry.maps.items()}
    author_preview_material(stage, f"{prim_path}/Material", textures, (s.displacement_scale, s.displacement_midlevel))


def _set_common_attrs(spec, entry: ClothingEntry) -> None:
    s = entry.sidecar
    spec.assetInfo = {"identifier": entry.asset_id, "name": entry.asset_id, "version": entry.source_sha256}
    usd.set_attr(spec, "assetId", "string", entry.asset_id)
    usd.set_attr(spec, "assetKind", "token", s.kind)
    usd.set_attr(spec, "sourceSha256", "string", entry.source_sha256)
    usd.set_attr(spec, "dataDir", "string", entry.data_dir)
    usd.set_attr(spec, "sidecarJson", "string", json.dumps(s.to_dict(), sort_keys=True))
    for key in ("category", "name", "licence", "gender_fit"):
        usd.set_attr(spec, f"sidecar:{_camel(key)}", "string", getattr(s, key))
    usd.set_attr(spec, "sidecar:tags", "string[]", list(s.tags))
    usd.set_file_attrs(spec, entry.files)
    usd.set_attr(spec, "check:warnings", "string[]", entry.warnings)
    usd.set_attr(spec, "check:infos", "string[]", entry.infos)


def write_catalog(library: Library, catalog: ClothingCatalog) -> None:
    """Rebuild ``clothing.usda`` from ``catalog`` and replace it atomically (the commit point)."""
    from pxr import Gf, Usd, UsdGeom

    layer, root = usd.new_domain_layer(DOMAIN, ROOT)
    # LoadNone: the payloads are only referenced here, never opened.
    stage = Usd.Stage.Open(layer, Usd.Stage.LoadNone)
    groups: dict[str, object] = {}

    def group(path: str):
        if path not in groups:
            parent, _, name = path.rpartition("/")
            parent_spec = group(parent) if parent else root
            groups[path] = usd.define_prim(parent_spec, name, kind="group")
        return groups[path]

    taken: dict[str, set[str]] = {}
    for e in catalog.sorted_entries():
        s = e.sidecar
        top = "Garments" if s.kind == GARMENT else "Accessories"
        parent = group(f"{top}/{usd.make_prim_name(s.category)}")
        prim_name = _unique_name(taken.setdefault(str(parent.path), set()), s.name, e.asset_id)
        prim_path = f"{parent.path}/{prim_name}"
        if s.kind == GARMENT:
            spec = usd.define_prim(parent, prim_name, kind="component")
            _set_common_attrs(spec, e)
            for key in ("displacement_scale", "displacement_midlevel"):
                usd.set_attr(spec, f"sidecar:{_camel(key)}", "double", getattr(s, key))
            usd.set_attr(spec, "sidecar:normalConvention", "token", s.normal_convention)
            usd.set_attr(spec, "sidecar:layer", "int", s.layer)
            usd.set_attr(spec, "sidecar:side", "token", s.side or "none")
            usd.set_attr(spec, "sidecar:onePiece", "bool", s.one_piece)
            usd.set_attr(spec, "check:resolution", "int[]", list(e.resolution))
            usd.set_attr(spec, "check:coveredShare", "double", e.covered_share)
            usd.set_attr(spec, "coverage", "string", e.coverage)
            roles = sorted(e.maps)
            usd.set_attr(spec, "map:roles", "string[]", roles)
            usd.set_attr(spec, "map:paths", "string[]", [e.maps[r] for r in roles])
            _author_material(stage, prim_path, e)
        else:
            xf = UsdGeom.Xform.Define(stage, prim_path)
            Usd.ModelAPI(xf.GetPrim()).SetKind("component")
            xf.AddTransformOp().Set(Gf.Matrix4d([list(r) for r in s.attach]))
            xf.GetPrim().GetPayloads().AddPayload(_rel_from_catalog(e.payload))
            spec = layer.GetPrimAtPath(prim_path)
            _set_common_attrs(spec, e)
            usd.set_attr(spec, "parentJoint", "token", require_category(s.category).parent_joint)
            usd.set_attr(spec, "payload", "string", e.payload)
            for key in ("vertices", "faces", "components", "boundary_edges"):
                usd.set_attr(spec, f"check:{_camel(key)}", "int", int(e.mesh_stats.get(key, 0)))
            usd.set_attr(spec, "check:sizeMetres", "double", float(e.mesh_stats.get("size_m", 0.0)))
        e.prim_path = prim_path
    usd.save_layer(layer, library.catalog(DOMAIN))
    _entries(library)  # parsed once now, so readers start from its index (assetkit.catalog_index)


def _entries(library: Library) -> CatalogEntries:
    return read_entries(library, DOMAIN, "assetId", None)


def read_catalog(library: Library) -> ClothingCatalog:
    """Parse ``clothing.usda`` into entries (no image or mesh is opened)."""
    catalog = ClothingCatalog()
    for prim_path, a in _entries(library).entries:
        sidecar = Sidecar.from_dict(json.loads(a["sidecarJson"]))
        entry = ClothingEntry(
            asset_id=a["assetId"],
            sidecar=sidecar,
            source_sha256=a["sourceSha256"],
            data_dir=a["dataDir"],
            files=dict(zip(a["file:paths"], a["file:sha256"], strict=False)),
            warnings=list(a["check:warnings"]),
            infos=list(a["check:infos"]),
            prim_path=prim_path,
        )
        if sidecar.kind == GARMENT:
            entry.maps = dict(zip(a["map:roles"], a["map:paths"], strict=False))
            width, height = (int(v) for v in a["check:resolution"])
            entry.resolution = (width, height)
            entry.coverage = a["coverage"]
            entry.covered_share = float(a["check:coveredShare"])
        elif sidecar.kind == ACCESSORY:
            entry.payload = a["payload"]
            entry.mesh_stats = {
                "vertices": a["check:vertices"],
                "faces": a["check:faces"],
                "components": a["check:components"],
                "boundary_edges": a["check:boundaryEdges"],
                "size_m": a["check:sizeMetres"],
            }
        catalog.entries[entry.asset_id] = entry
    return catalog


def entry_path(library: Library, rel: str) -> Path:
    """Absolute path of a catalogued file (``rel`` relative to the library root)."""
    return library.root / rel


def referenced_files(library: Library, catalog: ClothingCatalog) -> list[tuple[str, str, str | None]]:
    """``(asset, file, sha256)`` of every stored file of every catalogued asset."""
    return [(e.asset_id, rel, sha) for e in catalog.sorted_entries() for rel, sha in sorted(e.files.items())]


# The files a renderer needs per asset, by role: a garment's maps (the material's textures); an
# accessory's mesh payload and the textures its material binds (images named for a role beside
# the mesh; displacement is never bound on a mesh).
ACCESSORY_TEXTURE_ROLES = tuple(r for r in MATERIAL_ROLES if r != "displacement")
RENDER_ROLES = {GARMENT: MATERIAL_ROLES, ACCESSORY: ("payload", *ACCESSORY_TEXTURE_ROLES)}


def render_files(entry: ClothingEntry) -> dict[str, str]:
    """``{role: stored path}`` (relative to the library root) of the files a renderer needs for
    ``entry``; roles from :data:`RENDER_ROLES` of its kind. The payload's own texture paths are
    relative to it, so the payload and these textures keep working when copied together."""
    if entry.sidecar.kind == GARMENT:
        return dict(sorted(entry.maps.items()))
    out = {"payload": entry.payload}
    folder = entry.payload.rpartition("/")[0] + "/files/"
    for path in sorted(entry.files):  # the name order ingest's material_textures binds in
        name = path[len(folder) :] if path.startswith(folder) else ""
        stem, dot, suffix = name.rpartition(".")
        if name and "/" not in name and dot and f".{suffix.lower()}" in IMAGE_SUFFIXES:
            if stem.lower() in ACCESSORY_TEXTURE_ROLES:
                out.setdefault(stem.lower(), path)
    return out
