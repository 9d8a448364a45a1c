"""The texture catalog ``catalogs/textures.usda``.

::

    /Library                      Scope, kind assembly (defaultPrim)
    /Library/Textures             Scope, assetkit:statsTable, assetkit:regionMask:*
      /Face/<name>                Material: one face texture set
        /Surface                  UsdPreviewSurface (diffuseColor, normal, displacement)
        /TexCoord                 UsdPrimvarReader_float2 reading primvar "st"
        /Albedo /Normal /Displacement   UsdUVTexture on the set's maps
      /Body/<name>                the same for body texture sets

The albedo's ``sourceColorSpace`` is ``sRGB`` or ``raw`` (linear) as read from the file; data
maps are always ``raw``. Texture ``inputs:file`` paths are relative to the catalog file.
Every fact about a set is an ``assetkit:`` attribute on its Material: id, region, gender,
source, licence, per map ``maps:<role>:{file,sha256,sourceFile,width,height,channels,format,
colourSpace}`` (``file`` relative to the library root), the skin mask's origin and the
skin-tone statistics ``skin:*`` (see :mod:`assetkit.textures.skintone`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import PurePosixPath

from .. import usd
from ..catalog_index import CatalogEntries, read_entries
from ..library import Library
from . import paths
from .skintone import SkinToneStats

REGION_PRIMS = {"face": "Face", "body": "Body"}
MAP_KEYS = {
    "file": "string",
    "sha256": "string",
    "sourceFile": "string",
    "width": "int",
    "height": "int",
    "channels": "int",
    "format": "token",
    "colourSpace": "token",
}


@dataclass
class MapRecord:
    """One stored map: ``file`` relative to the library root (POSIX), ``source_file`` relative
    to the ingested root."""

    file: str
    sha256: str
    source_file: str
    width: int
    height: int
    channels: int
    pixel_format: str
    colour_space: str  # "sRGB" | "linear" (albedo) | "raw" (data maps)


@dataclass
class TextureEntry:
    """One catalogued texture set."""

    texture_id: str  # "face/<name>" | "body/<name>"
    region: str
    name: str
    gender: str  # male | female | neutral | unknown (no sidecar gender)
    source: str
    licence: str
    content_sha256: str  # over every source file's hash and the mask used
    maps: dict[str, MapRecord]
    mask_source: str  # "map" | "region" | "alpha"
    stats: SkinToneStats
    stats_step: int
    sidecar_file: str = ""
    sidecar_sha256: str = ""
    warnings: list[str] = field(default_factory=list)  # check warnings at ingest (e.g. 8-bit displacement)
    prim_path: str = ""


@dataclass
class TextureCatalog:
    entries: dict[str, TextureEntry] = field(default_factory=dict)
    stats_table: str = ""  # relative to the library root
    region_masks: dict[str, tuple[str, str]] = field(default_factory=dict)  # region -> (file, sha256)

    def sorted_entries(self, region: str | None = None) -> list[TextureEntry]:
        return [self.entries[k] for k in sorted(self.entries) if region is None or self.entries[k].region == region]


def _texture(stage, path, role: str, file_rel: str, colour_space: str, st_output):
    from pxr import Sdf, UsdShade

    tex = UsdShade.Shader.Define(stage, path)
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(file_rel))
    tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set(colour_space)
    tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(st_output)
    tex.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("clamp")
    tex.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("clamp")
    if role == "normal":
        # Tangent-space normals are stored as n * 0.5 + 0.5; decode to [-1, 1].
        tex.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set((2.0, 2.0, 2.0, 1.0))
        tex.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set((-1.0, -1.0, -1.0, 0.0))
    return tex


def _catalog_relative(file_rel: str) -> str:
    # Catalogs sit in <library>/catalogs/, data in <library>/data/.
    return str(PurePosixPath("..") / file_rel)


def _define_material(stage, path, entry: TextureEntry):
    from pxr import Sdf, UsdShade

    mat = UsdShade.Material.Define(stage, path)
    surf = UsdShade.Shader.Define(stage, path.AppendChild("Surface"))
    surf.CreateIdAttr("UsdPreviewSurface")
    surf.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.5)
    st = UsdShade.Shader.Define(stage, path.AppendChild("TexCoord"))
    st.CreateIdAttr("UsdPrimvarReader_float2")
    st.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
    st_out = st.CreateOutput("result", Sdf.ValueTypeNames.Float2)
    albedo = entry.maps["albedo"]
    tex = _texture(
        stage,
        path.AppendChild("Albedo"),
        "albedo",
        _catalog_relative(albedo.file),
        "sRGB" if albedo.colour_space == "sRGB" else "raw",
        st_out,
    )
    surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
        tex.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
    )
    if "normal" in entry.maps:
        ntex = _texture(
            stage, path.AppendChild("Normal"), "normal", _catalog_relative(entry.maps["normal"].file), "raw", st_out
        )
        surf.CreateInput("normal", Sdf.ValueTypeNames.Normal3f).ConnectToSource(
            ntex.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
        )
    surf_out = surf.CreateOutput("surface", Sdf.ValueTypeNames.Token)
    mat.CreateSurfaceOutput().ConnectToSource(surf_out)
    if "displacement" in entry.maps:
        dtex = _texture(
            stage,
            path.AppendChild("Displacement"),
            "displacement",
            _catalog_relative(entry.maps["displacement"].file),
            "raw",
            st_out,
        )
        surf.CreateInput("displacement", Sdf.ValueTypeNames.Float).ConnectToSource(
            dtex.CreateOutput("r", Sdf.ValueTypeNames.Float)
        )
        mat.CreateDisplacementOutput().ConnectToSource(surf.CreateOutput("displacement", Sdf.ValueTypeNames.Token))
    return mat


def _entry_values(e: TextureEntry) -> dict[str, tuple[str, object]]:
    s = e.stats
    out: dict[str, tuple[str, object]] = {
        "textureId": ("string", e.texture_id),
        "region": ("token", e.region),
        "name": ("string", e.name),
        "gender": ("token", e.gender),
        "source": ("string", e.source),
        "licence": ("string", e.licence),
        "contentSha256": ("string", e.content_sha256),
        "maskSource": ("token", e.mask_source),
        "sidecarFile": ("string", e.sidecar_file),
        "sidecarSha256": ("string", e.sidecar_sha256),
        "maps:roles": ("string[]", sorted(e.maps)),
        "warnings": ("string[]", list(e.warnings)),
        "skin:meanLinear": ("double3", s.mean_linear),
        "skin:stdLinear": ("double3", s.std_linear),
        "skin:srgb8Mean": ("double3", s.srgb8_mean),
        "skin:labMean": ("double3", s.lab_mean),
        "skin:labStd": ("double3", s.lab_std),
        "skin:itaDeg": ("double", s.ita_deg),
        "skin:monk": ("int", s.monk),
        "skin:pixelCount": ("int64", s.pixel_count),
        "skin:subsampleStep": ("int", e.stats_step),
    }
    for role, m in e.maps.items():
        vals = {
            "file": m.file,
            "sha256": m.sha256,
            "sourceFile": m.source_file,
            "width": m.width,
            "height": m.height,
            "channels": m.channels,
            "format": m.pixel_format,
            "colourSpace": m.colour_space,
        }
        for k, v in vals.items():
            out[f"maps:{role}:{k}"] = (MAP_KEYS[k], v)
    return out


def write_catalog(library: Library, catalog: TextureCatalog) -> None:
    """Rebuild ``textures.usda`` from ``catalog`` and replace it atomically (the commit point)."""
    from pxr import Usd, UsdGeom

    layer, root = usd.new_domain_layer(paths.NAME, paths.PRIM)
    if catalog.stats_table:
        usd.set_attr(root, "statsTable", "string", catalog.stats_table)
    for region, (file, sha) in sorted(catalog.region_masks.items()):
        usd.set_attr(root, f"regionMask:{region}:file", "string", file)
        usd.set_attr(root, f"regionMask:{region}:sha256", "string", sha)
    stage = Usd.Stage.Open(layer)
    for region, prim_name in REGION_PRIMS.items():
        entries = catalog.sorted_entries(region)
        if not entries:
            continue
        group = UsdGeom.Scope.Define(stage, root.path.AppendChild(prim_name))
        Usd.ModelAPI(group.GetPrim()).SetKind("group")
        used: set[str] = set()
        for e in entries:
            name = usd.make_prim_name(e.name)
            if name in used:
                import hashlib

                name = f"{name}_{hashlib.sha256(e.texture_id.encode()).hexdigest()[:8]}"
            used.add(name)
            path = group.GetPath().AppendChild(name)
            _define_material(stage, path, e)
            spec = layer.GetPrimAtPath(path)
            spec.assetInfo = {
                "identifier": e.maps["albedo"].source_file,
                "name": e.texture_id,
                "version": e.content_sha256,
            }
            for key, (type_name, value) in _entry_values(e).items():
                usd.set_attr(spec, key, type_name, value)
            e.prim_path = str(path)
    usd.save_layer(layer, library.catalog("textures"))
    _entries(library)  # parsed once now, so readers start from its index (assetkit.catalog_index)


def _vec(v) -> tuple[float, float, float]:
    return tuple(float(x) for x in v)  # type: ignore[return-value]


def _entries(library: Library) -> CatalogEntries:
    return read_entries(library, paths.NAME, "textureId", paths.PRIM, walk="groups")


def read_catalog(library: Library) -> TextureCatalog:
    """Parse ``textures.usda`` into entries (no image is decoded)."""
    catalog = TextureCatalog()
    read = _entries(library)  # region groups, then sets
    rattrs = read.root
    catalog.stats_table = rattrs.get("statsTable", "")
    for region in REGION_PRIMS:
        if f"regionMask:{region}:file" in rattrs:
            catalog.region_masks[region] = (rattrs[f"regionMask:{region}:file"], rattrs[f"regionMask:{region}:sha256"])
    for prim_path, a in read.entries:
        maps = {}
        for role in a["maps:roles"]:
            p = f"maps:{role}:"
            maps[role] = MapRecord(
                a[p + "file"],
                a[p + "sha256"],
                a[p + "sourceFile"],
                int(a[p + "width"]),
                int(a[p + "height"]),
                int(a[p + "channels"]),
                a[p + "format"],
                a[p + "colourSpace"],
            )
        stats = SkinToneStats(
            mean_linear=_vec(a["skin:meanLinear"]),
            std_linear=_vec(a["skin:stdLinear"]),
            srgb8_mean=_vec(a["skin:srgb8Mean"]),
            lab_mean=_vec(a["skin:labMean"]),
            lab_std=_vec(a["skin:labStd"]),
            ita_deg=float(a["skin:itaDeg"]),
            monk=int(a["skin:monk"]),
            pixel_count=int(a["skin:pixelCount"]),
        )
        e = TextureEntry(
            texture_id=a["textureId"],
            region=a["region"],
            name=a["name"],
            gender=a["gender"],
            source=a["source"],
            licence=a["licence"],
            content_sha256=a["contentSha256"],
            maps=maps,
            mask_source=a["maskSource"],
            stats=stats,
            stats_step=int(a["skin:subsampleStep"]),
            sidecar_file=a["sidecarFile"],
            sidecar_sha256=a["sidecarSha256"],
            warnings=list(a.get("warnings", [])),
            prim_path=prim_path,
        )
        catalog.entries[e.texture_id] = e
    return catalog


def referenced_files(library: Library, catalog: TextureCatalog) -> list[tuple[str, str, str | None]]:
    """``(asset, file, sha256)`` of every file the texture catalog refers to: each set's maps,
    the region masks and the stats table (content-named, so no recorded hash)."""
    refs: list[tuple[str, str, str | None]] = []
    for e in catalog.sorted_entries():
        refs += [(e.texture_id, m.file, m.sha256) for m in e.maps.values()]
    refs += [(f"region-mask/{region}", file, sha) for region, (file, sha) in sorted(catalog.region_masks.items())]
    if catalog.stats_table:
        refs.append(("stats-table", catalog.stats_table, None))
    return refs
