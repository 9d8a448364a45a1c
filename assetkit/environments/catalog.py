"""The environment catalog ``catalogs/environments.usda``.

::

    /Library                                Scope, kind assembly (defaultPrim)
      /Environments                         Scope, kind group (the domain root)
        /<name>                             UsdLux.DomeLight, one per map
          inputs:texture:file                 @../data/environments/<name>/<hash12>/<file>@
          inputs:texture:format               "latlong"
          inputs:exposure                     the sidecar's exposure_ev (stops)
          xformOp:rotateY                     the sidecar's rotation_offset_deg (degrees about +Y)
          assetkit:envId, sourceFile, sourceSha256, dataDir, sidecarJson, thumbnail
          assetkit:sidecar:tags, licence, setting
          assetkit:stats:meanLuminance, illuminanceUp, dominantDirection (double3, Y up, the
          map's own frame), dominantShare, maxLuminance, upperShare, lighting (token)
          assetkit:check:resolution (int[2] width, height), check:pixelFormat
          assetkit:file:paths / file:sha256   stored files relative to the library root

Blender's USD importer turns a DomeLight into the scene's World lighting (with
``create_world_material=True`` and a World in the scene); a renderer referencing one entry
into its own stage composes this prim, so the texture path (relative to this layer) still
resolves. Statistics are of the unrotated map at exposure 0 (see :mod:`.latlong`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from .. import usd
from ..catalog_index import CatalogEntries, read_entries
from ..library import Library
from .latlong import EnvStats
from .paths import NAME, PRIM
from .sidecar import EnvSidecar


@dataclass
class EnvEntry:
    """One catalogued map. Paths are relative to the library root (POSIX)."""

    env_id: str
    sidecar: EnvSidecar
    stats: EnvStats
    source_file: str
    source_sha256: str
    data_dir: str
    map_file: str
    thumbnail: str
    resolution: tuple[int, int]
    pixel_format: str
    files: dict[str, str] = field(default_factory=dict)
    prim_path: str = ""

    @property
    def setting(self) -> str:
        return self.sidecar.setting


@dataclass
class EnvCatalog:
    entries: dict[str, EnvEntry] = field(default_factory=dict)

    def sorted_entries(self) -> list[EnvEntry]:
        return [self.entries[k] for k in sorted(self.entries)]


_STATS = (  # EnvStats field -> catalog attribute
    ("mean_luminance", "stats:meanLuminance"),
    ("illuminance_up", "stats:illuminanceUp"),
    ("dominant_share", "stats:dominantShare"),
    ("max_luminance", "stats:maxLuminance"),
    ("upper_share", "stats:upperShare"),
)


def write_catalog(library: Library, catalog: EnvCatalog) -> None:
    """Rebuild ``environments.usda`` from ``catalog`` and replace it atomically (the commit point)."""
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

    layer, root = usd.new_domain_layer(NAME, PRIM)
    stage = Usd.Stage.Open(layer, Usd.Stage.LoadNone)
    root_path = str(root.path)
    for e in catalog.sorted_entries():
        path = f"{root_path}/{usd.make_prim_name(e.env_id)}"
        dome = UsdLux.DomeLight.Define(stage, path)
        dome.CreateTextureFileAttr(Sdf.AssetPath(f"../{e.map_file}"))
        dome.CreateTextureFormatAttr(UsdLux.Tokens.latlong)
        dome.CreateExposureAttr(float(e.sidecar.exposure_ev))
        UsdGeom.Xformable(dome).AddRotateYOp().Set(float(e.sidecar.rotation_offset_deg))
        spec = layer.GetPrimAtPath(path)
        spec.assetInfo = {"identifier": e.env_id, "name": e.env_id, "version": e.source_sha256}
        usd.set_attr(spec, "envId", "string", e.env_id)
        usd.set_attr(spec, "sourceFile", "string", e.source_file)
        usd.set_attr(spec, "sourceSha256", "string", e.source_sha256)
        usd.set_attr(spec, "dataDir", "string", e.data_dir)
        usd.set_attr(spec, "mapFile", "string", e.map_file)
        usd.set_attr(spec, "thumbnail", "string", e.thumbnail)
        usd.set_attr(spec, "sidecarJson", "string", json.dumps(e.sidecar.to_dict(), sort_keys=True))
        usd.set_attr(spec, "sidecar:tags", "string[]", list(e.sidecar.tags))
        usd.set_attr(spec, "sidecar:licence", "string", e.sidecar.licence)
        usd.set_attr(spec, "sidecar:setting", "token", e.sidecar.setting or "unspecified")
        for key, attr in _STATS:
            usd.set_attr(spec, attr, "double", float(getattr(e.stats, key)))
        usd.set_attr(spec, "stats:dominantDirection", "double3", Gf.Vec3d(*e.stats.dominant_direction))
        usd.set_attr(spec, "stats:lighting", "token", e.stats.lighting)
        usd.set_attr(spec, "check:resolution", "int[]", list(e.resolution))
        usd.set_attr(spec, "check:pixelFormat", "token", e.pixel_format)
        usd.set_file_attrs(spec, e.files)
        e.prim_path = path
    usd.save_layer(layer, library.catalog(NAME))
    _entries(library)  # parsed once now, so readers start from its index (assetkit.catalog_index)


def _entries(library: Library) -> CatalogEntries:
    return read_entries(library, NAME, "envId", PRIM)


def read_catalog(library: Library) -> EnvCatalog:
    """Parse ``environments.usda`` into entries (no map is opened)."""
    catalog = EnvCatalog()
    for prim_path, a in _entries(library).entries:
        stats = EnvStats(
            **{key: float(a[attr]) for key, attr in _STATS},
            dominant_direction=tuple(float(v) for v in a["stats:dominantDirection"]),  # type: ignore[arg-type]
        )
        w, h = (int(v) for v in a["check:resolution"])
        entry = EnvEntry(
            env_id=a["envId"],
            sidecar=EnvSidecar.from_dict(json.loads(a["sidecarJson"])),
            stats=stats,
            source_file=a["sourceFile"],
            source_sha256=a["sourceSha256"],
            data_dir=a["dataDir"],
            map_file=a["mapFile"],
            thumbnail=a["thumbnail"],
            resolution=(w, h),
            pixel_format=str(a["check:pixelFormat"]),
            files=dict(zip(a["file:paths"], a["file:sha256"], strict=True)),
            prim_path=prim_path,
        )
        catalog.entries[entry.env_id] = entry
    return catalog


def referenced_files(library: Library, catalog: EnvCatalog) -> list[tuple[str, str, str | None]]:
    """``(asset, file, sha256)`` of every stored file of every catalogued environment."""
    return [(e.env_id, rel, sha) for e in catalog.sorted_entries() for rel, sha in sorted(e.files.items())]
