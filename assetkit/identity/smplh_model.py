"""The shape part of an SMPL-H model file: template mesh and identity (shape) basis.

Reads the plain ``.npz`` release of SMPL-H (``model.npz`` per gender, as distributed with
MANO/AMASS), always with ``allow_pickle=False``. Only ``v_template`` (V,3) and ``shapedirs``
(V,3,K) are loaded; the other members (``f``, ``J_regressor``, ``weights``,
``kintree_table``, ``posedirs``) are not needed for shape transfer, so only their npy headers
are read, to check that their vertex counts agree with the template.

Units: SMPL models are in metres. A shape with betas ``b`` (K,) has rest-pose vertices
``v_template + shapedirs @ b`` (V,3).

The pickled ``.pkl`` release is refused: unpickling it needs chumpy and runs code.
"""

from __future__ import annotations

import io
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..budgets import MAX_SOURCE_BYTES, check_zip_claims
from ..errors import (
    BadShape,
    MissingKey,
    NonFiniteValues,
    NotAFile,
    UnreadableFile,
    UnsupportedFormat,
)
from ..hashing import sha256_bytes
from ..safe_io import read_regular_bytes

REQUIRED = ("v_template", "shapedirs")
# Optional members and the axis of each that counts vertices (checked from the npy header).
VERTEX_AXIS = {"weights": 0, "posedirs": 0, "J_regressor": 1}

PICKLE_MESSAGE = (
    "is a pickled SMPL-H model; assetkit does not unpickle model files (that needs chumpy and "
    "runs code from the file). Use the plain .npz release of the model (model.npz per gender, "
    "as distributed with MANO/AMASS) instead"
)


@dataclass(frozen=True)
class ShapeModel:
    """Template and shape basis of one SMPL-H model file.

    ``v_template`` (V,3) float64 metres; ``shapedirs`` (V,3,K) float64 metres per unit beta;
    ``sha256`` of the file's bytes (``sha256:<hex>``); ``name`` the file name.
    """

    path: str
    name: str
    sha256: str
    v_template: np.ndarray
    shapedirs: np.ndarray

    @property
    def vertices(self) -> int:
        return int(self.v_template.shape[0])

    @property
    def betas(self) -> int:
        return int(self.shapedirs.shape[2])

    def template_flat(self) -> np.ndarray:
        """``v_template`` flattened to (3V,), vertex-major (x0, y0, z0, x1, ...)."""
        return self.v_template.reshape(-1)

    def basis_flat(self) -> np.ndarray:
        """``shapedirs`` as a (3V, K) matrix, rows in :meth:`template_flat` order."""
        return self.shapedirs.reshape(-1, self.betas)

    def info(self) -> dict:
        return {"name": self.name, "sha256": self.sha256, "vertices": self.vertices, "betas": self.betas}


def read_shape_model(path: str | Path) -> ShapeModel:
    """Read and validate an SMPL-H ``.npz`` model file's template and shape basis."""
    path = Path(path)
    p = str(path)
    if not path.exists():
        raise UnreadableFile("model file does not exist", path=p)
    if not path.is_file():
        raise NotAFile("is not a regular file (expected an SMPL-H model .npz)", path=p)
    data = read_regular_bytes(path, MAX_SOURCE_BYTES, "model file")  # FIFOs/devices refused, bounded
    if data[:1] == b"\x80" or path.suffix.lower() in (".pkl", ".pickle"):
        raise UnsupportedFormat(PICKLE_MESSAGE, path=p)
    if data[:4] not in (b"PK\x03\x04", b"PK\x05\x06"):
        raise UnsupportedFormat("not an .npz (zip) archive, so not an SMPL-H model .npz", path=p)
    try:
        npz = np.load(io.BytesIO(data), allow_pickle=False)
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        raise UnreadableFile(f"truncated or corrupt npz ({exc})", path=p) from None
    check_zip_claims(npz.zip.infolist(), len(data), p)  # a zip bomb is refused before inflating
    members = set(npz.files)
    missing = [k for k in REQUIRED if k not in members]
    if missing:
        raise MissingKey(
            f"missing key {missing[0]!r}: not an SMPL-H model file (has: {', '.join(sorted(members)) or 'nothing'})",
            path=p,
        )
    v_template = _numeric(_member(npz, "v_template", p), "v_template", p)
    shapedirs = _numeric(_member(npz, "shapedirs", p), "shapedirs", p)
    if v_template.ndim != 2 or v_template.shape[1] != 3 or v_template.shape[0] == 0:
        raise BadShape(f"v_template has shape {v_template.shape}, expected (V, 3)", path=p)
    v = v_template.shape[0]
    if shapedirs.ndim != 3 or shapedirs.shape[1] != 3 or shapedirs.shape[2] == 0:
        raise BadShape(f"shapedirs has shape {shapedirs.shape}, expected (V, 3, K)", path=p)
    if shapedirs.shape[0] != v:
        raise BadShape(f"shapedirs has {shapedirs.shape[0]} vertices but v_template has {v}", path=p)
    for key, arr in (("v_template", v_template), ("shapedirs", shapedirs)):
        bad = ~np.isfinite(arr.reshape(v, -1)).all(axis=1)
        if bad.any():
            raise NonFiniteValues(
                f"{key} holds NaN or Inf at {int(bad.sum())} vertex(es), first at vertex {int(np.flatnonzero(bad)[0])}",
                path=p,
            )
    _check_optional_members(data, members, v, p)
    return ShapeModel(p, path.name, sha256_bytes(data), v_template, shapedirs)


def check_same_vertices(models: dict[str, ShapeModel], reference: str = "neutral") -> None:
    """Raise :class:`BadShape` naming the file whose vertex count differs from ``reference``'s."""
    ref = models[reference]
    for gender, model in models.items():
        if model.vertices != ref.vertices:
            raise BadShape(
                f"the {gender} model has {model.vertices} vertices but the {reference} model "
                f"({ref.name}) has {ref.vertices}; the models must share one mesh topology",
                path=model.path,
            )


def _member(npz, key: str, p: str) -> np.ndarray:
    try:
        return npz[key]
    except ValueError as exc:
        if "allow_pickle" in str(exc):
            raise UnreadableFile(
                f"member {key!r} is an object array (pickled Python objects); refused", path=p
            ) from None
        raise UnreadableFile(f"member {key!r} is unreadable ({exc})", path=p) from None
    except (zipfile.BadZipFile, EOFError, OSError, zlib.error) as exc:
        raise UnreadableFile(f"member {key!r} is truncated or corrupt ({exc})", path=p) from None


def _numeric(arr: np.ndarray, key: str, p: str) -> np.ndarray:
    if arr.dtype.kind not in "fiu":
        raise BadShape(f"{key} has dtype {arr.dtype}, expected numbers", path=p)
    return np.asarray(arr, dtype=np.float64)


def _check_optional_members(data: bytes, members: set[str], v: int, p: str) -> None:
    """Vertex counts of the members not loaded, from their npy headers (no data read)."""
    shapes: dict[str, tuple[int, ...]] = {}
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        for key in (*VERTEX_AXIS, "f"):
            if key not in members:
                continue
            try:
                with z.open(key + ".npy") as fh:
                    version = np.lib.format.read_magic(fh)
                    read = (
                        np.lib.format.read_array_header_1_0
                        if version == (1, 0)
                        else np.lib.format.read_array_header_2_0
                    )
                    shape, _, dtype = read(fh)
            except (KeyError, ValueError, zipfile.BadZipFile, EOFError, OSError, zlib.error) as exc:
                raise UnreadableFile(f"member {key!r} is unreadable ({exc})", path=p) from None
            # Some converted releases store unused members as pickled objects (e.g. a sparse
            # J_regressor): never loaded here, so nothing to check and nothing to refuse.
            if not dtype.hasobject:
                shapes[key] = shape
    for key, axis in VERTEX_AXIS.items():
        found = shapes.get(key)
        if found is not None and (len(found) <= axis or found[axis] != v):
            raise BadShape(
                f"{key} has shape {found}, whose vertex axis does not match v_template's {v} vertices", path=p
            )
    if "f" in shapes and (len(shapes["f"]) != 2 or shapes["f"][1] != 3):
        raise BadShape(f"f (faces) has shape {shapes['f']}, expected (F, 3)", path=p)
