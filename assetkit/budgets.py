"""Every input limit in one place: sizes, counts and plausibility bounds checked at ingest.

No numpy at import: leaf modules and the CLI read the constants.

The rule behind the sizes: compare what a file *claims* (an npy header's shape, a zip
member's uncompressed size, a pickle's arrays, a PLY's element count, the frames a resample
would produce) with what the file's own size can hold, **before** allocating. So no input
under 10 MB drives peak memory past 2 GB (``tests/test_hostile_fuzz.py`` checks it under
``RLIMIT_AS``). ``docs/robustness.md`` explains each limit.

Plausibility bounds reject finite but absurd values (1e300 overflows float32 to Inf; 2**63
takes over the interest weights) with a message naming the array and the bound.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

from .errors import BadShape, NonFiniteValues, UnreadableFile

# --- sizes -------------------------------------------------------------------------------
MAX_SOURCE_BYTES = 8 << 30  # a mocap file larger than this is not one
MAX_JSON_BYTES = 4 << 20  # sidecars, asset.json, manifests: small by nature
MAX_JSON_DEPTH = 64  # nesting of a sidecar; real ones nest 3-4 deep
# Decompressed bytes an npz may claim: generous for real data (AMASS ships stored npz, ratio
# 1; float mocap deflates ~1.1-3x) and a floor for tiny, very regular test-like files.
DECOMPRESS_RATIO = 32
DECOMPRESS_FLOOR = 256 << 20
MAX_NPY_HEADER_BYTES = 10_000  # numpy's own default max_header_size
# Stored frames one sequence may resample to (30 fps: 4.6 hours); ``ingest --max-frames``.
DEFAULT_MAX_FRAMES = 500_000
PICKLE_ARRAY_SLACK = 1 << 16  # array bytes a pickle may hold beyond its own size (headers)

# --- plausibility ------------------------------------------------------------------------
MIN_FPS = 1.0
MAX_FPS = 1000.0
MAX_AXIS_ANGLE_RAD = 4 * math.pi  # |axis-angle| beyond two turns is not a rotation anyone stores
MAX_TRANSLATION_M = 1.0e4  # 10 km from the origin: a unit mistake (mm) or garbage
MAX_BETA = 100.0  # shape coefficients are in standard deviations (|b| < 5 in practice)
MAX_EXPRESSION_WEIGHT = 10.0  # blendshape activations live in [0, 1] (some rigs overshoot to 2)


def decompressed_budget(file_bytes: int) -> int:
    """Bytes an archive of ``file_bytes`` may decompress to."""
    return max(DECOMPRESS_FLOOR, DECOMPRESS_RATIO * int(file_bytes))


def check_zip_claims(infos, file_bytes: int, path: str | None) -> None:
    """Refuse an npz/zip whose members' recorded uncompressed sizes exceed
    :func:`decompressed_budget` of the archive's size (``infos``: ``ZipFile.infolist()``),
    before any member is inflated: a 1.9 MB zip bomb inflating to 1.9 GB is refused here."""
    claimed = sum(int(i.file_size) for i in infos)
    check_claim(claimed, decompressed_budget(file_bytes), "the archive's members, uncompressed,", path)


def check_claim(claimed: int, limit: int, what: str, path: str | None) -> None:
    """Raise :class:`UnreadableFile` when a header's claim exceeds what the file can hold."""
    if claimed > limit:
        raise UnreadableFile(f"{what} claims {claimed:,} bytes, more than the {limit:,} this file can hold", path=path)


def npy_claim(shape: tuple[int, ...], dtype: np.dtype) -> int:
    """Bytes an npy header's ``shape`` and ``dtype`` claim (Python ints: no overflow)."""
    count = 1
    for d in shape:
        count *= int(d)
    return count * int(dtype.itemsize)


def array_bytes(obj: object, depth: int = 0) -> int:
    """Total ``nbytes`` of the numpy arrays in ``obj`` (dicts, lists, tuples; 8 levels deep)."""
    import numpy as np

    if isinstance(obj, np.ndarray):
        return int(obj.nbytes) if obj.dtype != object else sum(array_bytes(v, depth + 1) for v in obj.flat)
    if depth > 8:
        return 0
    if isinstance(obj, dict):
        return sum(array_bytes(v, depth + 1) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return sum(array_bytes(v, depth + 1) for v in obj)
    return 0


def check_pickle_arrays(obj: object, pickle_bytes: int, path: str | None) -> None:
    """A pickle carries its arrays' bytes, so arrays larger than the pickle were *allocated*
    from a claim (``numpy.ndarray((1000000, 165))``), not read: refuse them."""
    held = array_bytes(obj)
    if held > pickle_bytes + PICKLE_ARRAY_SLACK:
        raise UnreadableFile(
            f"pickle builds {held:,} bytes of arrays from {pickle_bytes:,} bytes of data (arrays made from a "
            "shape, not from data); refused",
            path=path,
        )


def check_frames_budget(frames: int, max_frames: int, what: str, path: str | None) -> None:
    """Refuse a resample that would produce more than ``max_frames`` stored frames."""
    if frames > max_frames:
        raise BadShape(
            f"{what} would store {frames:,} frames, more than --max-frames {max_frames:,}",
            path=path,
        )


def check_stored_finite(arr: np.ndarray, key: str, path: str | None, dtype: str = "float32") -> np.ndarray:
    """``arr`` converted to the stored ``dtype``, refused if any value is NaN/Inf **after** the
    conversion (1e300 is finite in float64 and Inf in float32). Returns the converted array."""
    import numpy as np

    with np.errstate(over="ignore", invalid="ignore"):
        stored = np.asarray(arr).astype(dtype, copy=False)
    if stored.size and not np.isfinite(stored).all():
        bad = ~np.isfinite(stored).reshape(stored.shape[0], -1).all(axis=1) if stored.ndim > 1 else ~np.isfinite(stored)
        rows = np.flatnonzero(bad)
        raise NonFiniteValues(
            f"{key} holds NaN, Inf or values beyond {np.dtype(dtype).name} range in {rows.size} row(s), "
            f"first at row {int(rows[0])}",
            path=path,
        )
    return stored


def check_bound(arr: np.ndarray, bound: float, key: str, unit: str, path: str | None, per: int = 0) -> None:
    """Refuse ``arr`` if any value (``per=0``) or any ``per``-vector's norm exceeds ``bound``.

    ``arr`` (F, ...) rows of frames; ``per=3``: each row holds axis-angle triples and the bound
    applies to each rotation's angle. The message names the first offending row."""
    import numpy as np

    if arr.size == 0:
        return
    a = np.asarray(arr, dtype=np.float64)
    rows = a.reshape(a.shape[0], -1) if a.ndim > 1 else a.reshape(-1, 1)
    with np.errstate(over="ignore", invalid="ignore"):
        mag = np.linalg.norm(rows.reshape(rows.shape[0], -1, per), axis=2) if per else np.abs(rows)
    flat = int(np.argmax(np.where(np.isnan(mag), np.inf, mag)))
    row = flat // mag.shape[1]
    worst = float(mag.reshape(-1)[flat])
    if not worst <= bound:
        what = "rotation angle" if per == 3 else "value"
        units = f" {unit}" if unit else ""
        raise BadShape(
            f"{key}: {what} {worst:.4g}{units} at row {row} is beyond the plausible {bound:.4g}{units}",
            path=path,
        )
