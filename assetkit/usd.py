"""USD layer helpers shared by the catalogs: metadata, typed custom attributes, atomic save,
and validation with usd-core's ``UsdValidation`` and (when installed) ``usd_validation_nvidia``.

Conventions of every assetkit layer: ``metersPerUnit = 1``, ``upAxis = "Y"`` (SMPL's frame),
one root prim that is the ``defaultPrim``, assetkit metadata under
``customLayerData["assetkit"]`` = {schemaVersion, version, domain}. Custom attributes live in
the ``assetkit:`` namespace.

Catalog layers compose into one asset: every domain layer (``catalogs/<domain>.usda``) holds
``/Library`` (Scope, kind assembly, the default prim) with the domain's root
``/Library/<Prim>`` (Scope, kind group) beneath it, and ``library.usda`` sublayers them all, so
the composed ``/Library`` holds every domain and referencing ``library.usda`` brings everything.
A domain writes its layer with :func:`new_domain_layer`, reads it with :func:`domain_root`, and
nothing else: the composition (and the migration of older layers, :func:`migrate_catalog_layer`)
follows from those two.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from pathlib import Path

from .atomic import atomic_path
from .errors import LibraryError, SchemaVersionError
from .schema import CATALOG_MIGRATABLE_VERSION, CATALOG_READABLE, CATALOG_SCHEMA_VERSION, check_version
from .version import __version__

NAMESPACE = "assetkit"
LIBRARY_PRIM = "Library"  # the default prim of every catalog layer; domain roots are its children


@functools.cache  # called per authored attribute: ~90,000 times for a 2M-frame catalog
def _pxr():
    from pxr import Sdf, Tf, Usd, UsdGeom, Vt  # noqa: F401  (imported lazily: ~0.2 s)

    return Sdf, Tf, Usd, UsdGeom, Vt


def new_layer(domain: str, root_name: str, root_type: str = "Scope", root_kind: str | None = "assembly"):
    """An anonymous ``.usda`` layer with assetkit metadata and one root prim; returns (layer, root spec)."""
    Sdf, *_ = _pxr()
    layer = Sdf.Layer.CreateAnonymous(f"{domain}.usda")
    layer.defaultPrim = root_name
    layer.SetPermissionToEdit(True)
    layer.pseudoRoot.SetInfo("metersPerUnit", 1.0)
    layer.pseudoRoot.SetInfo("upAxis", "Y")
    layer.customLayerData = {
        NAMESPACE: {"schemaVersion": CATALOG_SCHEMA_VERSION, "version": __version__, "domain": domain}
    }
    root = Sdf.PrimSpec(layer, root_name, Sdf.SpecifierDef, root_type)
    if root_kind:
        root.SetInfo("kind", root_kind)
    return layer, root


def new_domain_layer(domain: str, prim: str):
    """A domain's catalog layer: ``/Library`` (Scope, kind assembly, the default prim) holding the
    domain root ``/Library/<prim>`` (Scope, kind group); returns (layer, domain root spec).

    Every domain layer is written through this, so that ``library.usda``, which sublayers them,
    composes every domain under its one default prim.
    """
    layer, library = new_layer(domain, LIBRARY_PRIM)
    return layer, define_prim(library, prim, kind="group")


def domain_root(layer, prim: str):
    """The spec of the domain root ``/Library/<prim>`` in a catalog layer, or ``None``."""
    return layer.GetPrimAtPath(f"/{LIBRARY_PRIM}/{prim}")


def asset_specs(specs, id_attr: str):
    """``(prim spec, attrs)`` of every spec at or below ``specs`` that carries the ``assetkit:``
    attribute ``id_attr`` (an asset entry of a catalog layer); specs without it are walked into,
    an asset's own children are not. Depth first, last child first (the order readers relied on)."""
    stack = list(specs)
    while stack:
        spec = stack.pop()
        attrs = get_attrs(spec)
        if id_attr not in attrs:
            stack.extend(spec.nameChildren)
            continue
        yield spec, attrs


def set_file_attrs(prim_spec, files: dict[str, str]) -> None:
    """Author an entry's stored files: ``file:paths`` (sorted) and ``file:sha256`` beside them."""
    names = sorted(files)
    set_attr(prim_spec, "file:paths", "string[]", names)
    set_attr(prim_spec, "file:sha256", "string[]", [files[n] for n in names])


def migrate_catalog_layer(path: str | Path, prim: str | None) -> bool:
    """Bring a catalog layer of an older schema to the current one in place (atomically).

    Schema 1 -> 2: the domain root ``/<prim>`` moves under ``/Library`` (``prim`` ``None`` for the
    root ``library.usda``, whose metadata only changes). Prim specs are copied with Sdf, which
    remaps paths inside the moved tree (shader connections, material bindings); asset paths are
    relative to the file, which does not move. Returns whether the layer was rewritten; a layer
    already current is left alone, a layer of an unknown version raises as :func:`open_layer`.
    """
    Sdf, *_ = _pxr()
    path = Path(path)
    # The header alone first (0.2 ms, against ~1 s to parse a 4,000-sequence poses.usda twice):
    # a current layer needs nothing, and its readers parse (and check) it when they need it.
    head = Sdf.Layer.OpenAsAnonymous(str(path), True)
    if (
        head is not None
        and dict(dict(head.customLayerData).get(NAMESPACE, {})).get("schemaVersion") in CATALOG_READABLE
    ):
        return False
    old = Sdf.Layer.OpenAsAnonymous(str(path))
    if old is None:
        raise LibraryError("catalog layer does not open as USD", path=path)
    meta = dict(dict(old.customLayerData).get(NAMESPACE, {}))
    if meta.get("schemaVersion") != CATALOG_MIGRATABLE_VERSION:
        open_layer(path)  # current: nothing to do; anything else: its version error
        return False
    domain = str(meta.get("domain", path.stem))
    if prim is None:
        new, _ = new_layer(domain, LIBRARY_PRIM)
        new.subLayerPaths = list(old.subLayerPaths)
    elif old.GetPrimAtPath(f"/{prim}") is None:
        new, _ = new_domain_layer(domain, prim)
    else:
        new, library = new_layer(domain, LIBRARY_PRIM)
        if not Sdf.CopySpec(old, f"/{prim}", new, library.path.AppendChild(prim)):
            raise LibraryError(f"could not move /{prim} under /{LIBRARY_PRIM}", path=path)
        domain_root(new, prim).SetInfo("kind", "group")
    save_layer(new, path)
    return True


def change_block():
    """``Sdf.ChangeBlock()``: authoring inside it sends one change notification at the end
    (byte-identical output; ~15 % faster for a layer of thousands of specs)."""
    Sdf, *_ = _pxr()
    return Sdf.ChangeBlock()


def define_prim(parent, name: str, type_name: str = "Scope", kind: str | None = None):
    """A ``def`` prim spec under ``parent`` (a PrimSpec)."""
    Sdf, *_ = _pxr()
    spec = Sdf.PrimSpec(parent, name, Sdf.SpecifierDef, type_name)
    if kind:
        spec.SetInfo("kind", kind)
    return spec


_TYPE_NAMES = {
    "string": "String",
    "token": "Token",
    "bool": "Bool",
    "int": "Int",
    "int64": "Int64",
    "float": "Float",
    "double": "Double",
    "string[]": "StringArray",
    "int[]": "IntArray",
    "float[]": "FloatArray",
    "double[]": "DoubleArray",
    "asset": "Asset",
    "color3f": "Color3f",
    "float3": "Float3",
    "double3": "Double3",
}


def value_type(type_name: str):
    """The ``Sdf.ValueTypeName`` of one of :func:`set_attr`'s type names."""
    Sdf, *_ = _pxr()
    return getattr(Sdf.ValueTypeNames, _TYPE_NAMES[type_name])


def set_attr(prim_spec, name: str, type_name: str, value, namespaced: bool = True):
    """Author a uniform custom attribute ``assetkit:<name>`` of USD type ``type_name``.

    ``type_name`` is one of ``string token bool int int64 float double string[] int[]
    float[] double[] asset color3f float3 double3``.
    """
    Sdf, _, _, _, Vt = _pxr()
    full = f"{NAMESPACE}:{name}" if namespaced else name
    vtype = getattr(Sdf.ValueTypeNames, _TYPE_NAMES[type_name])
    attr = Sdf.AttributeSpec(prim_spec, full, vtype, Sdf.VariabilityUniform, declaresCustom=namespaced)
    if type_name == "float[]":
        value = Vt.FloatArray([float(v) for v in value])
    elif type_name == "double[]":
        value = Vt.DoubleArray([float(v) for v in value])
    elif type_name == "int[]":
        value = Vt.IntArray([int(v) for v in value])
    elif type_name == "string[]":
        value = Vt.StringArray([str(v) for v in value])
    elif type_name == "asset":
        value = Sdf.AssetPath(str(value))
    attr.default = value
    return attr


class PrimAttrs(dict):
    """``{short name: value}`` of one catalog prim; a missing key raises :class:`LibraryError`
    naming the prim, the attribute and the layer file (a hand-edited or truncated catalog),
    never a bare ``KeyError``."""

    def __init__(self, values: dict, prim_path: str, layer_path: str):
        super().__init__(values)
        self.prim_path, self.layer_path = prim_path, layer_path

    def __missing__(self, key: str):
        raise LibraryError(
            f"catalog prim <{self.prim_path}> lacks the attribute {NAMESPACE}:{key}; re-ingest its source "
            "or restore the catalog from a backup",
            path=self.layer_path or None,
        )


def tf_error_text(exc: BaseException) -> str:
    """The useful part of a ``pxr.Tf.ErrorException``'s multi-line text (its last line is often
    a lone quote): the parser's own message, without the C++ namespaces, at most 300 chars."""
    text = " ".join(str(exc).split())
    if " : '" in text:
        text = text.rsplit(" : '", 1)[1].rstrip("' ")
    text = re.sub(r"pxrInternal_v\w+?__pxrReserved__(::|_)", "", text)
    return (text[:297] + "...") if len(text) > 300 else (text or type(exc).__name__)


def get_attrs(prim_spec) -> dict:
    """All ``assetkit:`` attributes of a prim spec as ``{short name: python value}`` (a
    :class:`PrimAttrs`: a missing one is a :class:`LibraryError` naming prim and attribute)."""
    out = {}
    prefix = NAMESPACE + ":"
    for attr in prim_spec.attributes:
        if attr.name.startswith(prefix):
            value = attr.default
            if hasattr(value, "path") and type(value).__name__ == "AssetPath":
                value = value.path
            elif type(value).__name__.endswith("Array"):
                value = list(value)
            out[attr.name[len(prefix) :]] = value
    layer = getattr(prim_spec, "layer", None)
    where = (getattr(layer, "realPath", "") or getattr(layer, "identifier", "")) if layer is not None else ""
    return PrimAttrs(out, str(prim_spec.path), where)


def make_prim_name(text: str) -> str:
    """A valid USD prim name made from arbitrary text (``01_01`` -> ``_01_01``)."""
    _, Tf, *_ = _pxr()
    # Tf replaces a leading digit ("01" -> "_1", "9" -> "_"), which loses it and makes AMASS
    # subject names like 01..09 collide; prefix instead so the digits survive.
    if text[:1].isdigit():
        text = "_" + text
    return Tf.MakeValidIdentifier(text) or "_"


def asset_prim_name(prefix: str, name: str) -> str:
    """The prim name that shows an asset in importers that name objects by prim (Blender):
    ``prefix`` (a region, slot or category, ``watch_right`` -> ``WatchRight``) then the asset's
    name: ``("face", "f01_0")`` -> ``Face_f01_0``, ``("top", "longsleeve")`` -> ``Top_longsleeve``."""
    return make_prim_name("".join(p.capitalize() for p in prefix.split("_")) + "_" + name)


def save_layer(layer, path: str | Path) -> None:
    """Export ``layer`` to ``path`` atomically (temp file in the same folder, then rename)."""
    path = Path(path)
    with atomic_path(path, suffix=".usda") as tmp:
        export_layer(layer, tmp, path)


def export_layer(layer, tmp: Path, path: Path) -> None:
    """Export ``layer`` to the temp file ``tmp`` that will replace ``path`` (named in errors)."""
    try:
        ok = layer.Export(str(tmp))
    except Exception as exc:  # pxr.Tf.ErrorException, e.g. ENOSPC while writing
        from .safe_io import library_write_error

        raise library_write_error(exc, path) from None
    if not ok:
        raise LibraryError("USD could not export the layer (disk full or not writable?)", path=path)


def open_layer(path: str | Path, data: bytes | None = None):
    """Open an assetkit catalog layer and check its schema version; returns the ``Sdf.Layer``.

    Opened fresh from disk every time (never a cached layer), since other processes replace
    catalog files atomically. With ``data`` (the file's bytes, already read), the layer is
    parsed from them, so a caller that hashed those bytes parses exactly what it hashed.
    """
    Sdf, *_ = _pxr()
    path = Path(path)
    if data is None and not path.is_file():
        raise LibraryError("catalog layer is missing", path=path)
    try:
        if data is None:
            layer = Sdf.Layer.OpenAsAnonymous(str(path))
        else:
            layer = Sdf.Layer.CreateAnonymous(path.name)
            if not layer.ImportFromString(data.decode("utf-8")):
                layer = None
    except (UnicodeDecodeError, Exception) as exc:  # pxr raises Tf.ErrorException with a multi-line text
        raise LibraryError(f"catalog layer does not parse as USD: {tf_error_text(exc)}", path=path) from None
    if layer is None:
        raise LibraryError("catalog layer does not open as USD", path=path)
    meta = dict(layer.customLayerData).get(NAMESPACE, {})
    found = meta.get("schemaVersion") if meta else None
    if found == CATALOG_MIGRATABLE_VERSION:
        raise SchemaVersionError(
            f"catalog layer has schema version {found} (domain roots beside /{LIBRARY_PRIM}); this assetkit "
            f"reads {sorted(CATALOG_READABLE)}. Migrate the library in place with `assetkit ingest --library "
            f"{path.parent.parent}` (no sources needed; any ingest into it migrates it)",
            path=path,
        )
    check_version(found, CATALOG_READABLE, "catalog layer", str(path))
    return layer


@dataclass(frozen=True)
class ValidationFinding:
    """One finding of a USD validator: which validator, rule, severity, message and where."""

    validator: str  # "usd" (pxr.UsdValidation) or "nvidia" (usd_validation_nvidia)
    rule: str
    severity: str  # "error" | "warning" | "info"
    message: str
    at: str = ""


def validate_usd(path: str | Path, *, nvidia: bool = True) -> list[ValidationFinding]:
    """Run usd-core's validators (all registered) and, if installed, NVIDIA's on ``path``."""
    from pxr import Usd, UsdValidation

    findings: list[ValidationFinding] = []
    stage = Usd.Stage.Open(str(path))
    registry = UsdValidation.ValidationRegistry()
    ctx = UsdValidation.ValidationContext(registry.GetOrLoadAllValidators())
    for err in ctx.Validate(stage):
        etype = err.GetType()
        sev = {
            UsdValidation.ValidationErrorType.Error: "error",
            UsdValidation.ValidationErrorType.Warn: "warning",
        }.get(etype, "info")
        findings.append(
            ValidationFinding(
                "usd",
                err.GetIdentifier() or err.GetName() or "",
                sev,
                err.GetMessage(),
                ";".join(_site_text(s) for s in err.GetSites()),
            )
        )
    if nvidia:
        findings.extend(_validate_nvidia(path))
    return findings


def _site_text(site) -> str:
    if not site.IsValid():
        return ""
    if site.IsPrim():
        return str(site.GetPrim().GetPath())
    if site.IsProperty():
        return str(site.GetProperty().GetPath())
    layer = site.GetLayer()
    return layer.identifier if layer else ""


def nvidia_available() -> bool:
    try:
        import usd_validation_nvidia  # noqa: F401
    except Exception:
        return False
    return True


def _validate_nvidia(path: str | Path) -> list[ValidationFinding]:
    if not nvidia_available():
        return []
    import logging

    import usd_validation_nvidia as unv

    logging.getLogger("usd_validation_nvidia").setLevel(logging.ERROR)
    findings: list[ValidationFinding] = []
    engine = unv.ValidationEngine()
    for issue in engine.validate(str(path)):
        sev = issue.severity.name.lower()
        sev = {"failure": "error", "error": "error", "warning": "warning"}.get(sev, "info")
        rule = getattr(issue.rule, "__name__", str(issue.rule)) if issue.rule else ""
        findings.append(ValidationFinding("nvidia", rule, sev, str(issue.message), str(issue.at or "")))
    return findings


MAX_SOURCE_LAYERS = 256  # layers one source USD file may pull in (sublayers, references, payloads)


def check_source_layers(path: str | Path, what: str = "USD file") -> None:
    """Before composing a *source* USD file (not a catalog): every layer it pulls in, and it
    itself, must be a regular file (:func:`assetkit.safe_io.require_regular`).

    ``Usd.Stage.Open`` opens sublayers, references and payloads by path; one that names a FIFO
    would block for ever, ``/dev/zero`` would be read until memory runs out. Each layer is
    opened alone (``Sdf.Layer.FindOrOpen`` does not compose) and its asset dependencies are
    checked in turn; missing ones are left for the stage to report."""
    import os

    from .errors import UnreadableFile
    from .safe_io import require_regular

    Sdf, *_ = _pxr()
    root = os.path.abspath(path)
    todo = [root]
    seen: set[str] = set()
    while todo:
        layer_path = todo.pop()
        if layer_path in seen:
            continue
        seen.add(layer_path)
        if len(seen) > MAX_SOURCE_LAYERS:
            raise UnreadableFile(f"{what} pulls in more than {MAX_SOURCE_LAYERS} layers", path=path)
        require_regular(layer_path, what if layer_path == root else "USD layer it references")
        try:
            layer = Sdf.Layer.FindOrOpen(layer_path)
        except Exception as exc:  # pxr.Tf.ErrorException: the parse error is the message
            lines = [ln for ln in str(exc).strip().splitlines() if ln.strip()]
            raise UnreadableFile(
                f"USD layer does not parse ({lines[-1] if lines else 'unknown error'})", path=layer_path
            ) from None
        if layer is None:
            raise UnreadableFile("USD layer does not open", path=layer_path)
        for asset in layer.GetCompositionAssetDependencies():
            dep = layer.ComputeAbsolutePath(asset) if asset else ""
            if dep and os.path.lexists(dep):
                todo.append(os.path.abspath(dep))
