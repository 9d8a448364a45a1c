"""The hair catalog ``catalogs/hair.usda``.

::

    /Library                                Scope, kind assembly (defaultPrim)
      /Hair                                 Scope, kind group (the domain root)
        /<Kind>                             Scope, kind group: Scalp, Eyebrows, Eyelashes, Beard
          /<name>                           Xform, kind component, payload
                                            ../data/hair/<kind>/<name>/<hash12>/payload.usdc
            assetkit:parentJoint = "head"   the curves are in the head joint's frame (metres, Y up)
            assetkit:assetId, assetKind, sourceSha256, dataDir, payload, sidecarJson
            assetkit:sidecar:genderFit, melanin, redness, length, tags, licence
            assetkit:check:curves, points, meanLengthMetres, extentMin, extentMax (double3)
            assetkit:file:paths / file:sha256

``melanin``/``redness`` are the authored colour as principled-hair-shader parameters (Blender's
Principled Hair BSDF "Melanin" and "Melanin Redness"); a recipe row's ``hair_melanin`` /
``hair_redness`` override them per identity.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from .. import usd
from ..catalog_index import CatalogEntries, read_entries
from ..library import Library
from .paths import KINDS, NAME, PARENT_JOINT, PRIM
from .sidecar import HairSidecar


@dataclass
class HairEntry:
    asset_id: str
    sidecar: HairSidecar
    source_sha256: str
    data_dir: str
    payload: str
    stats: dict = field(default_factory=dict)  # curves, points, mean_length_m, extent_min, extent_max
    files: dict[str, str] = field(default_factory=dict)
    prim_path: str = ""

    @property
    def kind(self) -> str:
        return self.sidecar.kind


@dataclass
class HairCatalog:
    entries: dict[str, HairEntry] = field(default_factory=dict)

    def sorted_entries(self, kind: str | None = None) -> list[HairEntry]:
        return [self.entries[k] for k in sorted(self.entries) if kind is None or self.entries[k].kind == kind]


def write_catalog(library: Library, catalog: HairCatalog) -> None:
    """Rebuild ``hair.usda`` from ``catalog`` and replace it atomically (the commit point)."""
    from pxr import Gf, Usd, UsdGeom

    layer, root = usd.new_domain_layer(NAME, PRIM)
    stage = Usd.Stage.Open(layer, Usd.Stage.LoadNone)  # payloads are referenced, never opened here
    groups = {}
    for kind in KINDS:
        if catalog.sorted_entries(kind):
            groups[kind] = usd.define_prim(root, kind.capitalize(), kind="group")
    for e in catalog.sorted_entries():
        s = e.sidecar
        path = f"{groups[s.kind].path}/{usd.make_prim_name(s.name)}"
        xf = UsdGeom.Xform.Define(stage, path)
        Usd.ModelAPI(xf.GetPrim()).SetKind("component")
        xf.GetPrim().GetPayloads().AddPayload(f"../{e.payload}")
        spec = layer.GetPrimAtPath(path)
        spec.assetInfo = {"identifier": e.asset_id, "name": e.asset_id, "version": e.source_sha256}
        usd.set_attr(spec, "assetId", "string", e.asset_id)
        usd.set_attr(spec, "assetKind", "token", s.kind)
        usd.set_attr(spec, "parentJoint", "token", PARENT_JOINT)
        usd.set_attr(spec, "sourceSha256", "string", e.source_sha256)
        usd.set_attr(spec, "dataDir", "string", e.data_dir)
        usd.set_attr(spec, "payload", "string", e.payload)
        usd.set_attr(spec, "sidecarJson", "string", json.dumps(s.to_dict(), sort_keys=True))
        usd.set_attr(spec, "sidecar:genderFit", "token", s.gender_fit)
        usd.set_attr(spec, "sidecar:melanin", "double", s.melanin)
        usd.set_attr(spec, "sidecar:redness", "double", s.redness)
        usd.set_attr(spec, "sidecar:length", "token", s.length or "unspecified")
        usd.set_attr(spec, "sidecar:tags", "string[]", list(s.tags))
        usd.set_attr(spec, "sidecar:licence", "string", s.licence)
        usd.set_attr(spec, "check:curves", "int", int(e.stats["curves"]))
        usd.set_attr(spec, "check:points", "int", int(e.stats["points"]))
        usd.set_attr(spec, "check:meanLengthMetres", "double", float(e.stats["mean_length_m"]))
        usd.set_attr(spec, "check:extentMin", "double3", Gf.Vec3d(*map(float, e.stats["extent_min"])))
        usd.set_attr(spec, "check:extentMax", "double3", Gf.Vec3d(*map(float, e.stats["extent_max"])))
        usd.set_file_attrs(spec, e.files)
        e.prim_path = path
    usd.save_layer(layer, library.catalog(NAME))
    _entries(library)  # parsed once now, so readers start from its index (assetkit.catalog_index)


def _entries(library: Library) -> CatalogEntries:
    return read_entries(library, NAME, "assetId", PRIM)


def read_catalog(library: Library) -> HairCatalog:
    """Parse ``hair.usda`` into entries (no payload is opened)."""
    catalog = HairCatalog()
    for prim_path, a in _entries(library).entries:
        entry = HairEntry(
            asset_id=a["assetId"],
            sidecar=HairSidecar.from_dict(json.loads(a["sidecarJson"])),
            source_sha256=a["sourceSha256"],
            data_dir=a["dataDir"],
            payload=a["payload"],
            stats={
                "curves": int(a["check:curves"]),
                "points": int(a["check:points"]),
                "mean_length_m": float(a["check:meanLengthMetres"]),
                "extent_min": [float(v) for v in a["check:extentMin"]],
                "extent_max": [float(v) for v in a["check:extentMax"]],
            },
            files=dict(zip(a["file:paths"], a["file:sha256"], strict=True)),
            prim_path=prim_path,
        )
        catalog.entries[entry.asset_id] = entry
    return catalog


def referenced_files(library: Library, catalog: HairCatalog) -> list[tuple[str, str, str | None]]:
    """``(asset, file, sha256)`` of every stored file of every catalogued hair asset."""
    return [(e.asset_id, rel, sha) for e in catalog.sorted_entries() for rel, sha in sorted(e.files.items())]
