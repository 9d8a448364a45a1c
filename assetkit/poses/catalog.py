"""The pose catalog ``catalogs/poses.usda``: one prim per sequence, hand library and
expression library, with their provenance and where their data sits in ``data/poses/``.

::

    /Library                                 Scope, kind assembly (defaultPrim)
    /Library/Poses                           Scope, kind group
      /<dataset>/<subject>/<name>            Scope, kind component: one mocap sequence
      /PoseLibraries                         Scope, kind group (renamed if a dataset takes the name)
        /Hands/<name>                        a MANO hand pose library (one side)
        /Expressions/<name>                  an expression library

Everything sits under the one default prim, so the layer composes cleanly when sublayered.

Prim names are made safe for USD; original names stay in attributes. Attributes are in the
``assetkit:`` namespace; ``assetInfo`` holds ``identifier`` (the source path) and ``version``
(the source file's sha256).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import io
import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .. import usd
from ..atomic import atomic_path, atomic_write_text
from ..errors import LibraryError
from ..library import Library
from ..schema import POSE_CATALOG_INDEX_VERSION
from . import paths
from .store import StoredRange

# Betas written into the layer: SMPL-H uses 16, and NVIDIA's UsdAsciiPerformanceChecker flags
# arrays over 64 values in a .usda. Longer vectors (MoSh stores 300) are kept whole in
# data/poses/betas/<digest>.npy, named by the layer's ``betasFile``; ``betaCount`` says how many.
USD_BETAS = 16


@dataclass
class SequenceEntry:
    """One catalogued mocap sequence (all times in seconds, rates in frames per second)."""

    sequence_id: str
    dataset: str
    subject: str
    name: str
    source_file: str  # relative to the ingested folder, POSIX separators
    source_sha256: str
    source_kind: str
    surface_model: str
    source_fps: float
    fps_origin: str
    stored_fps: float
    frame_count: int
    source_frame_count: int
    duration: float
    gender: str
    gender_origin: str  # "file" | "subject-shape" | "default"
    betas: list[float]  # all of them, however many the source has (the layer holds the first 16)
    hands_captured: bool
    left_hand_captured: bool
    right_hand_captured: bool
    store: StoredRange
    # The --fps asked for; stored_fps is lower when the source is slower (its frames kept once).
    target_fps: float = 0.0  # 0 (a catalog written before this was recorded): taken to be stored_fps
    prim_path: str = ""

    def __post_init__(self) -> None:
        if not self.target_fps:
            self.target_fps = self.stored_fps


@dataclass
class PoseLibraryEntry:
    """A hand pose or expression library: where its arrays are stored and where they came from."""

    library_id: str
    kind: str  # "hands" | "expressions"
    name: str
    source_file: str
    source_sha256: str
    source_kind: str
    count: int
    data_path: str  # relative to the library root
    side: str = ""  # hands: "L" | "R"
    names: list[str] = field(default_factory=list)  # expressions: blendshape names
    has_eye_pose: bool = False
    has_jaw: bool = False
    data_sha256: str = ""  # of the stored file at data_path (QA verifies it)
    prim_path: str = ""


@dataclass
class PoseCatalog:
    sequences: dict[str, SequenceEntry] = field(default_factory=dict)
    libraries: dict[str, PoseLibraryEntry] = field(default_factory=dict)

    def sorted_sequences(self) -> list[SequenceEntry]:
        return [self.sequences[k] for k in sorted(self.sequences)]

    def sorted_libraries(self, kind: str | None = None) -> list[PoseLibraryEntry]:
        return [self.libraries[k] for k in sorted(self.libraries) if kind is None or self.libraries[k].kind == kind]


_SEQ_TYPES = {
    "sequenceId": "string",
    "dataset": "string",
    "subject": "string",
    "name": "string",
    "sourceFile": "string",
    "sourceSha256": "string",
    "sourceKind": "token",
    "surfaceModel": "token",
    "sourceFps": "double",
    "fpsOrigin": "token",
    "storedFps": "double",
    "frameCount": "int",
    "sourceFrameCount": "int",
    "duration": "double",
    "gender": "token",
    "genderOrigin": "token",
    "betas": "float[]",
    "betaCount": "int",
    "betasFile": "string",
    "targetFps": "double",
    "handsCaptured": "bool",
    "leftHandCaptured": "bool",
    "rightHandCaptured": "bool",
    "store:segment": "string",
    "store:start": "int64",
    "store:count": "int",
}
_LIB_TYPES = {
    "libraryId": "string",
    "libraryKind": "token",
    "name": "string",
    "sourceFile": "string",
    "sourceSha256": "string",
    "sourceKind": "token",
    "count": "int",
    "dataPath": "string",
    "side": "token",
    "blendshapeNames": "string[]",
    "hasEyePose": "bool",
    "hasJaw": "bool",
    "dataSha256": "string",
}


@functools.cache  # the same few dozen field names for every entry
def _camel(name: str) -> str:
    head, *rest = name.split("_")
    return head + "".join(w.capitalize() for w in rest)


def _shallow(obj) -> dict:
    # dataclasses.asdict deep-copies every list: a third of the catalog write time at 2M frames
    return {f.name: getattr(obj, f.name) for f in fields(obj)}


def _seq_values(library: Library, e: SequenceEntry) -> dict:
    d = {_camel(k): v for k, v in _shallow(e).items() if k not in ("store", "prim_path")}
    d["store:segment"], d["store:start"], d["store:count"] = e.store.segment, e.store.start, e.store.count
    d["betas"], d["betaCount"] = e.betas[:USD_BETAS], len(e.betas)
    if len(e.betas) > USD_BETAS:
        d["betasFile"] = _write_betas(library, e.betas)
    d["targetFps"] = e.target_fps
    return d


def _betas_rel(betas) -> str:
    return paths.betas_file(hashlib.sha256(np.asarray(betas, dtype="<f4").tobytes()).hexdigest()[:24])


def _write_betas(library: Library, betas: list[float]) -> str:
    """Store a long beta vector (float32) under its content digest; returns the relative path.

    Written before the layer that names it (a kill leaves an unreferenced file, swept by
    :func:`collect_betas_garbage`), never rewritten once present."""
    arr = np.asarray(betas, dtype="<f4")
    rel = _betas_rel(arr)
    path = library.root / rel
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        np.save(buf, arr, allow_pickle=False)
        with atomic_path(path) as tmp:
            tmp.write_bytes(buf.getvalue())
    return rel


def _read_betas(library: Library, rel: str, count: int, path: Path) -> list[float]:
    try:
        arr = np.load(library.root / rel, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise LibraryError(f"betas file {rel} named by the catalog is unreadable ({exc})", path=path) from None
    if arr.shape != (count,):
        raise LibraryError(f"betas file {rel} holds shape {arr.shape}, the catalog says {count} betas", path=path)
    return [float(b) for b in arr]


def collect_betas_garbage(library: Library, catalog: PoseCatalog) -> None:
    """Remove stored beta vectors no catalogued sequence names (after the catalog commit)."""
    folder = library.root / paths.BETAS
    if not folder.is_dir():
        return
    live = {_betas_rel(e.betas) for e in catalog.sequences.values() if len(e.betas) > USD_BETAS}
    for f in folder.iterdir():
        if f"{paths.BETAS}/{f.name}" not in live:
            try:
                f.unlink()
            except OSError:
                pass


def _unique_name(parent_children: set[str], text: str, key: str) -> str:
    name = usd.make_prim_name(text)
    if name in parent_children:
        name = f"{name}_{hashlib.sha256(key.encode()).hexdigest()[:8]}"
    parent_children.add(name)
    return name


def write_catalog(library: Library, catalog: PoseCatalog) -> None:
    """Rebuild ``poses.usda`` from ``catalog`` and replace the file atomically (the commit point)."""
    save_catalog_layer(library, catalog, build_catalog_layer(library, catalog))


def build_catalog_layer(library: Library, catalog: PoseCatalog):
    """The ``poses.usda`` layer of ``catalog``, in memory (an ``Sdf.Layer``); sets each entry's
    ``prim_path`` and writes long beta vectors (content-named, unreferenced until the layer is
    saved). Ingest builds it while the frame store's columns are being hashed."""
    with usd.change_block():  # one change notification for the whole layer, not one per spec
        return _build_layer(library, catalog)


def _build_layer(library: Library, catalog: PoseCatalog):
    layer, root = usd.new_domain_layer(paths.NAME, paths.PRIM)
    groups: dict[tuple[str, ...], tuple[object, set[str]]] = {(): (root, set())}

    def group(path: tuple[str, ...]):
        if path not in groups:
            parent, names = group(path[:-1])
            spec = usd.define_prim(parent, _unique_name(names, path[-1], "/".join(path)), kind="group")
            groups[path] = (spec, set())
        return groups[path]

    for e in catalog.sorted_sequences():
        parent, names = group((e.dataset, e.subject) if e.subject else (e.dataset,))
        spec = usd.define_prim(parent, _unique_name(names, e.name, e.sequence_id), kind="component")
        spec.assetInfo = {"identifier": e.source_file, "name": e.sequence_id, "version": e.source_sha256}
        for key, value in _seq_values(library, e).items():
            usd.set_attr(spec, key, _SEQ_TYPES[key], value)
        e.prim_path = str(spec.path)
    if catalog.libraries:
        root_names = groups[()][1]
        libroot = usd.define_prim(root, _unique_name(root_names, "PoseLibraries", "\0libraries"), kind="group")
        kinds: dict[str, tuple[Any, set[str]]] = {}
        for entry in catalog.sorted_libraries():
            if entry.kind not in kinds:
                kinds[entry.kind] = (usd.define_prim(libroot, entry.kind.capitalize(), kind="group"), set())
            parent, names = kinds[entry.kind]
            spec = usd.define_prim(parent, _unique_name(names, entry.name, entry.library_id), kind="component")
            spec.assetInfo = {"identifier": entry.source_file, "name": entry.library_id, "version": entry.source_sha256}
            values = {_camel(k): v for k, v in _shallow(entry).items() if k not in ("prim_path", "kind", "names")}
            values["libraryKind"] = entry.kind
            values["blendshapeNames"] = entry.names
            for key, value in values.items():
                usd.set_attr(spec, key, _LIB_TYPES[key], value)
            entry.prim_path = str(spec.path)
    return layer


def save_catalog_layer(library: Library, catalog: PoseCatalog, layer) -> None:
    """Replace ``poses.usda`` with ``layer`` (from :func:`build_catalog_layer` of ``catalog``)
    atomically: the commit point. Then refresh the JSON index."""
    with catalog_commit(library, catalog) as export:
        export(layer)


@contextlib.contextmanager
def catalog_commit(library: Library, catalog: PoseCatalog) -> Iterator[Callable[[Any], None]]:
    """Yield ``export(layer)``, which writes ``layer`` (built from ``catalog``) to a temp file
    beside ``poses.usda`` and the JSON index for those bytes; on a clean exit the last layer
    exported replaces ``poses.usda`` atomically (the commit point), on an exception the temp
    file is removed and the catalog is untouched.

    So ingest exports the layer while the frame store's columns are still being hashed and
    commits both after. The index is written once, for the last layer exported (an ingest that
    compacts the store exports twice), just before the rename: it names the sha256 of the layer
    it describes, and an index that does not match the catalog on disk is ignored."""
    target = library.catalog("poses")
    index: str | None = None  # the JSON index of the last layer exported
    with atomic_path(target, suffix=".usda") as tmp:

        def export(layer) -> None:
            nonlocal index
            usd.export_layer(layer, tmp, target)
            index = _cache_text(hashlib.sha256(tmp.read_bytes()).hexdigest(), catalog)  # the entries as now

        yield export
        if index is None:
            raise LibraryError("no catalog layer was exported; poses.usda left as it was", path=target)
        _write_cache(library, index)


# Parsing a large poses.usda costs ~1 s per 10,000 sequences, so readers keep a JSON index of
# it in data/poses/, keyed by the layer's sha256. The layer stays the only source of truth: an
# index whose hash does not match is ignored and rebuilt.


def _cache_path(library: Library) -> Path:
    return paths.catalog_index(library)


def _cache_text(digest: str, catalog: PoseCatalog) -> str:
    """The JSON index of ``catalog`` for the layer of sha256 ``digest`` (hex)."""
    obj = {
        "version": POSE_CATALOG_INDEX_VERSION,
        "catalog_sha256": digest,
        "sequences": [{**_shallow(e), "store": _shallow(e.store)} for e in catalog.sorted_sequences()],
        "libraries": [_shallow(e) for e in catalog.sorted_libraries()],
    }
    return json.dumps(obj, sort_keys=True, separators=(",", ":"))


def _write_cache(library: Library, text: str) -> None:
    try:
        atomic_write_text(_cache_path(library), text)
    except OSError:
        pass  # a read-only library still works, only slower


def _read_cache(library: Library, digest: str) -> PoseCatalog | None:
    try:
        obj = json.loads(_cache_path(library).read_text())
    except (OSError, ValueError):
        return None
    if obj.get("version") != POSE_CATALOG_INDEX_VERSION or obj.get("catalog_sha256") != digest:
        return None
    catalog = PoseCatalog()
    try:
        for d in obj["sequences"]:
            d["store"] = StoredRange(**d["store"])
            e = SequenceEntry(**d)
            catalog.sequences[e.sequence_id] = e
        for d in obj["libraries"]:
            entry = PoseLibraryEntry(**d)
            catalog.libraries[entry.library_id] = entry
    except (KeyError, TypeError):
        return None
    return catalog


def read_catalog(library: Library) -> PoseCatalog:
    """Parse ``poses.usda`` into entries (no image or frame data is touched)."""
    path = library.catalog("poses")
    catalog = PoseCatalog()
    if not path.exists():
        return catalog
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise LibraryError(f"catalog layer cannot be read ({exc.strerror or exc})", path=path) from None
    digest = hashlib.sha256(data).hexdigest()
    cached = _read_cache(library, digest)
    if cached is not None:
        return cached
    layer = usd.open_layer(path, data)
    stack = list(layer.rootPrims)
    while stack:
        spec = stack.pop()
        stack.extend(spec.nameChildren)
        attrs = usd.get_attrs(spec)
        if "sequenceId" in attrs:
            e = SequenceEntry(
                sequence_id=attrs["sequenceId"],
                dataset=attrs["dataset"],
                subject=attrs["subject"],
                name=attrs["name"],
                source_file=attrs["sourceFile"],
                source_sha256=attrs["sourceSha256"],
                source_kind=attrs["sourceKind"],
                surface_model=attrs["surfaceModel"],
                source_fps=attrs["sourceFps"],
                fps_origin=attrs["fpsOrigin"],
                stored_fps=attrs["storedFps"],
                frame_count=attrs["frameCount"],
                source_frame_count=attrs["sourceFrameCount"],
                duration=attrs["duration"],
                gender=attrs["gender"],
                gender_origin=attrs["genderOrigin"],
                betas=(
                    _read_betas(library, attrs["betasFile"], int(attrs["betaCount"]), path)
                    if int(attrs.get("betaCount", 0)) > len(attrs["betas"]) and attrs.get("betasFile")
                    else [float(b) for b in attrs["betas"]]
                ),
                hands_captured=attrs["handsCaptured"],
                left_hand_captured=attrs["leftHandCaptured"],
                right_hand_captured=attrs["rightHandCaptured"],
                store=StoredRange(attrs["store:segment"], int(attrs["store:start"]), int(attrs["store:count"])),
                target_fps=float(attrs.get("targetFps", attrs["storedFps"])),
                prim_path=str(spec.path),
            )
            catalog.sequences[e.sequence_id] = e
        elif "libraryId" in attrs:
            entry = PoseLibraryEntry(
                library_id=attrs["libraryId"],
                kind=attrs["libraryKind"],
                name=attrs["name"],
                source_file=attrs["sourceFile"],
                source_sha256=attrs["sourceSha256"],
                source_kind=attrs["sourceKind"],
                count=attrs["count"],
                data_path=attrs["dataPath"],
                side=attrs["side"],
                names=list(attrs["blendshapeNames"]),
                has_eye_pose=attrs["hasEyePose"],
                has_jaw=attrs["hasJaw"],
                data_sha256=attrs.get("dataSha256", ""),
                prim_path=str(spec.path),
            )
            catalog.libraries[entry.library_id] = entry
    _write_cache(library, _cache_text(digest, catalog))
    return catalog


def referenced_files(library: Library, catalog: PoseCatalog) -> list[tuple[str, str, str | None]]:
    """``(asset, file, sha256)`` of every file the pose catalog refers to: hand and expression
    libraries, long beta vectors, and per frame-store segment its ``segment.json`` (no hash by design) and column
    files with the hashes the segment records (``""`` for a segment without them, or whose
    ``segment.json`` does not parse: integrity.store reports that)."""
    import json

    from .store import COLUMNS

    refs: list[tuple[str, str, str | None]] = [
        (e.library_id, e.data_path, e.data_sha256) for e in catalog.sorted_libraries()
    ]
    # betas beyond the layer's 16: content-named files (the name is the hash, so none recorded)
    refs += [(e.sequence_id, _betas_rel(e.betas), None) for e in catalog.sorted_sequences() if len(e.betas) > USD_BETAS]
    for segment in sorted({e.store.segment for e in catalog.sequences.values()}):
        meta_rel = f"{paths.segment(segment)}/segment.json"
        refs.append((segment, meta_rel, None))
        try:
            meta = json.loads(library.path(meta_rel).read_text())
        except (OSError, ValueError):
            continue
        hashes = meta.get("sha256", {}) if isinstance(meta, dict) else {}
        refs += [(segment, f"{paths.segment(segment)}/{c}.npy", hashes.get(c, "")) for c in COLUMNS]
    return refs
