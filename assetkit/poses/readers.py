"""Readers for mocap and pose-library files, recognised by content rather than by name.

Every reader takes the file's bytes (read once, so the hash and the parse see the same data)
and returns a validated record, or raises an :class:`AssetkitError` subclass naming the
problem. npz/npy files are always loaded with ``allow_pickle=False``; pickles only through
:mod:`assetkit.safe_pickle`.

Recognised inputs:

- AMASS SMPL+H ``*_poses.npz``: ``poses`` (F,156), ``trans`` (F,3), ``betas``, ``gender``
  (0-d str or bytes), ``mocap_framerate``; ``dmpls``/``marker_*`` ignored.
- AMASS SMPL-X ``*_stageii.npz``: ``mocap_frame_rate``, ``poses`` (F,165) and/or the split
  keys ``root_orient`` (F,3), ``pose_body`` (F,63), ``pose_jaw`` (F,3), ``pose_eye`` (F,6:
  left then right), ``pose_hand`` (F,90: left then right), ``trans``, ``betas``, ``gender``.
- Partial SMPL-X/SMPL+H npz from other tools (no frame rate, no gender): need ``source_fps``.
- MoSh/MoSh++ stage-II pickles, new (``fullpose``, ``trans``, ``betas``, frame rate in
  ``stageii_debug_details``) and old Python 2 (``pose_est_fullposes``, ``pose_est_trans``,
  ``shape_est_betas``, ``mocap_framerate``).
- Subject shape files (``shape.npz``, ``*_stagei.npz``): gender and betas only.
- MANO hand pose libraries ``*___L.npy`` / ``*___R.npy``: (N,45) axis-angle, radians.
- Expression libraries: npz with ``weights`` (F,K), ``names`` (K,), optional ``eye_pose``
  (F,6) and ``jaw`` (F,3); Live Link Face ARKit CSV (see :mod:`assetkit.poses.arkit`).
"""

from __future__ import annotations

import io
import re
import zipfile
import zlib
from pathlib import Path

import numpy as np

from ..budgets import (
    MAX_AXIS_ANGLE_RAD,
    MAX_BETA,
    MAX_EXPRESSION_WEIGHT,
    MAX_FPS,
    MAX_NPY_HEADER_BYTES,
    MAX_TRANSLATION_M,
    MIN_FPS,
    check_bound,
    check_claim,
    check_pickle_arrays,
    check_stored_finite,
    check_zip_claims,
    npy_claim,
)
from ..errors import (
    BadFrameRate,
    BadShape,
    EmptyFile,
    EmptySequence,
    MissingKey,
    NonFiniteValues,
    UnknownGender,
    UnreadableFile,
    UnsafePickle,
    UnsupportedFormat,
)
from ..safe_pickle import placeholder_name, safe_loads
from . import layout as L
from .arkit import read_arkit_csv
from .digest import Ranges, local_header
from .digest import crc32 as _crc32
from .paths import SOURCE_SUFFIXES
from .records import ExpressionLibrary, HandLibrary, Motion, Record, SubjectShape

_MAGICS = (b"PK\x03\x04", b"\x93NUMPY", b"\x80")  # zip (npz), npy, pickle protocol >= 2


def looks_like_pose_file(path: Path) -> bool:
    """Whether ingest should hand ``path`` to :func:`read_source`: a pose suffix, or bytes that
    start like an npz, npy or pickle (files from tools that drop the suffix)."""
    if path.suffix.lower() in SOURCE_SUFFIXES:
        return True
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError:
        return False
    return any(head.startswith(m) for m in _MAGICS)


def read_source(
    path: Path, data: bytes, *, source_fps: float | None = None, member_crcs: Ranges | None = None
) -> Record:
    """Recognise and read one file's bytes. ``source_fps`` supplies a missing frame rate;
    ``member_crcs``: CRC-32s already computed over byte ranges of ``data``
    (:func:`~assetkit.poses.digest.digest_source`), used for an npz member whose data is
    exactly such a range."""
    p = str(path)
    if len(data) == 0:
        raise EmptyFile("file is empty (0 bytes)", path=p)
    suffix = path.suffix.lower()
    if data[:4] in (b"PK\x03\x04", b"PK\x05\x06"):
        return _read_npz(path, data, source_fps, member_crcs or {})
    if data[:6] == b"\x93NUMPY":
        return _read_npy(path, data)
    if data[:1] == b"\x80" or suffix in (".pkl", ".pickle"):
        return _read_pickle(path, data, source_fps)
    if suffix == ".csv":
        return read_arkit_csv(path, data)
    if suffix == ".npz":
        raise UnreadableFile("not a zip archive, so not an .npz (truncated or another format)", path=p)
    if suffix == ".npy":
        raise UnreadableFile("no NumPy .npy header (truncated or another format)", path=p)
    raise UnsupportedFormat("not a format assetkit reads (npz, npy, pkl, csv)", path=p)


# --- npz ---------------------------------------------------------------------------------
class _Members:
    """Lazy, checked access to the members of an npz (``allow_pickle=False``)."""

    def __init__(self, path: Path, data: bytes, member_crcs: Ranges):
        self.path = str(path)
        self.member_crcs = member_crcs
        try:
            self.npz = np.load(io.BytesIO(data), allow_pickle=False)
        except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
            raise UnreadableFile(f"truncated or corrupt npz ({exc})", path=self.path) from None
        self.keys = set(self.npz.files)
        self.data = data
        # A zip bomb (1.9 MB inflating to 1.9 GB) is refused from the central directory,
        # before any member is inflated.
        check_zip_claims(self.npz.zip.infolist(), len(data), self.path)

    def __contains__(self, key: str) -> bool:
        return key in self.keys

    def raw(self, key: str) -> np.ndarray:
        if key not in self.keys:
            raise MissingKey(f"missing key {key!r} (has: {', '.join(sorted(self.keys)) or 'nothing'})", path=self.path)
        try:
            arr = self._stored_view(key)
            if arr is None:
                self._check_member_header(key)
            return self.npz[key] if arr is None else arr
        except ValueError as exc:
            if "max_header_size" in str(exc):
                raise UnreadableFile(f"member {key!r}: {_HEADER_TOO_LARGE}", path=self.path) from None
            if "allow_pickle" in str(exc):
                raise UnreadableFile(
                    f"member {key!r} is an object array (pickled Python objects); refused", path=self.path
                ) from None
            raise UnreadableFile(f"member {key!r} is unreadable ({exc})", path=self.path) from None
        except (zipfile.BadZipFile, EOFError, OSError, zlib.error) as exc:
            raise UnreadableFile(f"member {key!r} is truncated or corrupt ({exc})", path=self.path) from None
        except (NotImplementedError, RuntimeError) as exc:  # zipfile: unknown compression, encrypted
            raise UnreadableFile(f"member {key!r} cannot be decoded ({exc})", path=self.path) from None

    def get(self, key: str) -> np.ndarray | None:
        return self.raw(key) if key in self.keys else None

    def _member_info(self, key: str):
        zf = self.npz.zip
        name = key + ".npy" if key + ".npy" in zf.NameToInfo else key
        return zf.NameToInfo.get(name)

    def _check_member_header(self, key: str) -> None:
        """For a compressed member: its npy header's shape must fit the member's recorded
        uncompressed size, since numpy allocates the whole array before inflating into it."""
        info = self._member_info(key)
        if info is None:
            return
        with self.npz.zip.open(info) as fh:
            shape, dtype, header_len = npy_header(fh.read(16 + MAX_NPY_HEADER_BYTES), self.path, f"member {key!r}")
        if not dtype.hasobject:  # object members are refused by the loader in its own words
            check_claim(npy_claim(shape, dtype), max(0, info.file_size - header_len), f"member {key!r}", self.path)

    def _stored_view(self, key: str) -> np.ndarray | None:
        """A read-only array over the file's bytes for an uncompressed (``np.savez``) member,
        CRC-checked like zipfile would; None for members numpy's own reader must decode.

        Ingest throughput: this skips a full copy of every pose array (AMASS ships ZIP_STORED).
        """
        zf = self.npz.zip
        name = key + ".npy" if key + ".npy" in zf.NameToInfo else key
        info = zf.NameToInfo.get(name)
        if info is None or info.compress_type != zipfile.ZIP_STORED or info.flag_bits & 0x1:
            return None
        header = local_header(self.data, info.header_offset)
        if header is None:
            raise UnreadableFile(f"member {key!r} is truncated or corrupt (bad local header)", path=self.path)
        start = header.data_at
        end = start + info.compress_size
        if end > len(self.data):
            raise UnreadableFile(f"member {key!r} is truncated or corrupt (file ends early)", path=self.path)
        member = memoryview(self.data)[start:end]
        crc = self.member_crcs.get((start, end))
        if (_crc32(member) if crc is None else crc) != info.CRC:
            raise UnreadableFile(f"member {key!r} is truncated or corrupt (Bad CRC-32)", path=self.path)
        fp = io.BytesIO(member[: 16 + 65536])
        version = np.lib.format.read_magic(fp)
        plain = _plain_npy_header(member, version)
        if plain is not None:
            shape, fortran, dtype, offset = plain
            fp.seek(offset)
        elif version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(fp)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(fp)
        else:
            return None
        if dtype.hasobject:
            raise ValueError("Object arrays cannot be loaded when allow_pickle=False")
        count = npy_claim(shape, np.dtype(np.uint8))  # Python ints: a huge shape cannot overflow
        if fp.tell() + count * dtype.itemsize != len(member):
            raise UnreadableFile(
                f"member {key!r} holds {len(member) - fp.tell()} data bytes, its header says {count * dtype.itemsize}",
                path=self.path,
            )
        arr = np.frombuffer(member, dtype=dtype, count=count, offset=fp.tell())
        return arr.reshape(shape[::-1]).T if fortran else arr.reshape(shape)


# The header np.save writes: {'descr': '<f8', 'fortran_order': False, 'shape': (1234, 156), }
_PLAIN_HEADER = re.compile(
    rb"\{'descr': '([<>|=]?[biufc](?:16|[1248]))', 'fortran_order': (True|False), 'shape': \(((?:\d+, ?)*\d*)\), \} *\n"
)


def _plain_npy_header(member, version) -> tuple[tuple[int, ...], bool, np.dtype, int] | None:
    """``(shape, fortran, dtype, data offset)`` of a v1 npy header in np.save's exact form and
    a plain numeric dtype, or None (numpy's parser then reads it). numpy parses every header
    with ``ast.literal_eval``: ~40 µs, a few per file, about 1 CPU-s over the paper library."""
    if version != (1, 0):
        return None
    size = int.from_bytes(member[8:10], "little")
    m = _PLAIN_HEADER.fullmatch(bytes(member[10 : 10 + size]))
    if m is None:
        return None
    shape = tuple(int(d) for d in m.group(3).replace(b" ", b"").split(b",") if d)
    return shape, m.group(2) == b"True", np.dtype(m.group(1).decode()), 10 + size


_HEADER_TOO_LARGE = f"npy header is longer than the {MAX_NPY_HEADER_BYTES:,} bytes numpy parses safely; refused"


def npy_header(head: bytes, path: str, what: str) -> tuple[tuple[int, ...], np.dtype, int]:
    """``(shape, dtype, header length)`` parsed from the first bytes of an npy stream, without
    reading its data. Raises :class:`UnreadableFile` for a bad magic, an oversized header or a
    malformed one; object dtypes are left for the loader to refuse in its own words."""
    fp = io.BytesIO(head)
    if head[:6] == b"\x93NUMPY" and len(head) >= 12:
        size_field = head[8:10] if head[6] == 1 else head[8:12]
        if int.from_bytes(size_field, "little") > MAX_NPY_HEADER_BYTES:
            raise UnreadableFile(f"{what}: {_HEADER_TOO_LARGE}", path=path)
    try:
        version = np.lib.format.read_magic(fp)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(fp, max_header_size=MAX_NPY_HEADER_BYTES)
        else:
            shape, _, dtype = np.lib.format.read_array_header_2_0(fp, max_header_size=MAX_NPY_HEADER_BYTES)
    except ValueError as exc:
        if "max_header_size" in str(exc) or "Header info length" in str(exc):
            raise UnreadableFile(f"{what}: {_HEADER_TOO_LARGE}", path=path) from None
        raise UnreadableFile(f"{what} has no valid npy header ({exc})", path=path) from None
    except (EOFError, OSError) as exc:
        raise UnreadableFile(f"{what} has a truncated npy header ({exc})", path=path) from None
    return tuple(int(d) for d in shape), np.dtype(dtype), fp.tell()


_SMPLH_ONLY_KEYS = frozenset({"mocap_framerate", "dmpls"})  # AMASS SMPL+H spellings
_MOTION_KEYS = frozenset({"trans", "mocap_framerate", "mocap_frame_rate", "dmpls"})  # named in the error


def _read_npz(path: Path, data: bytes, source_fps: float | None, member_crcs: Ranges) -> Record:
    m = _Members(path, data, member_crcs)
    keys = m.keys
    p = m.path
    if "weights" in keys and "names" in keys:
        return _expressions_from(m)
    is_smplx = bool(keys & {"pose_body", "root_orient", "surface_model_type", "mocap_frame_rate", "pose_hand"})
    if not is_smplx and "poses" in keys and not keys & _SMPLH_ONLY_KEYS:
        # other tools' partial SMPL-X files may hold just poses (F,165) and trans: 165 is SMPL-X
        poses = m.raw("poses")
        is_smplx = poses.ndim == 2 and poses.shape[1] == L.SMPLX_WIDTH
    if "poses" in keys or "root_orient" in keys or "pose_body" in keys:
        if is_smplx:
            return _smplx_from(m, source_fps)
        return _smplh_from(m, source_fps)
    motion_keys = sorted(keys & _MOTION_KEYS)
    if "trans" in keys and m.raw("trans").ndim == 2:
        # Per-frame translation makes it a motion file, however it is named: without poses it
        # is broken, not a subject shape file (stage-I files carry a frame rate but no trans).
        smplx = "mocap_frame_rate" in keys
        raise MissingKey(
            f"missing key 'poses'{' (or root_orient and pose_body)' if smplx else ''}: the file has motion keys "
            f"({', '.join(motion_keys)}) but no pose data",
            path=p,
        )
    if "betas" in keys and (path.name == "shape.npz" or path.name.endswith("_stagei.npz") or "gender" in keys):
        kind = "smplx-stagei" if path.name.endswith("_stagei.npz") else "smplh-shape"
        return SubjectShape(kind, _gender(m.get("gender"), p, optional=True), _vector(m.raw("betas"), "betas", p))
    raise UnsupportedFormat(
        f"npz holds no pose data assetkit recognises (keys: {', '.join(sorted(keys)) or 'none'})", path=p
    )


def _smplh_from(m: _Members, source_fps: float | None) -> Motion:
    p = m.path
    poses = _matrix(m.raw("poses"), "poses", p)
    width = poses.shape[1]
    if width == L.SMPLX_WIDTH:
        raise BadShape(
            "poses has width 165 (SMPL-X) in a file with SMPL+H keys (mocap_framerate/dmpls); add "
            "surface_model_type or the split keys, or export as SMPL+H (156)",
            path=p,
        )
    if width != L.SMPLH_WIDTH:
        raise BadShape(f"poses has width {width}; {_width_hint(width)} expected 156 (SMPL+H)", path=p)
    n = poses.shape[0]
    trans = _frames(m.raw("trans"), "trans", 3, n, p)
    fps, fps_src = _frame_rate(m, ("mocap_framerate", "mocap_frame_rate"), source_fps, p)
    motion = Motion(
        "amass-smplh",
        "smplh",
        fps,
        ((0, poses),),  # SMPL+H order is the layout's first 156 columns; the eyes stay zero
        np.zeros((n, 3)),
        trans,
        _vector(m.get("betas"), "betas", p),
        _gender(m.get("gender"), p, optional=True),
        fps_src,
    )
    return _check_motion(motion, p)


def _smplx_from(m: _Members, source_fps: float | None) -> Motion:
    p = m.path
    split = {"root_orient": 3, "pose_body": 63, "pose_jaw": 3, "pose_eye": 6, "pose_hand": 90}
    parts: dict[str, np.ndarray] = {}
    if "root_orient" in m or "pose_body" in m:
        for key in ("root_orient", "pose_body"):
            parts[key] = _matrix(m.raw(key), key, p)
        n = parts["root_orient"].shape[0]
        for key, width in split.items():
            if key in m:
                parts[key] = _frames(m.raw(key), key, width, n, p)
        if "poses" in m:
            poses = _matrix(m.raw("poses"), "poses", p)
            if poses.shape[1] != L.SMPLX_WIDTH:
                raise BadShape(f"poses has width {poses.shape[1]} but the SMPL-X split keys need 165", path=p)
            if poses.shape[0] != n:
                raise BadShape(f"poses has {poses.shape[0]} frames, root_orient {n}", path=p)
    else:
        poses = _matrix(m.raw("poses"), "poses", p)
        if poses.shape[1] != L.SMPLX_WIDTH:
            raise BadShape(
                f"poses has width {poses.shape[1]}; {_width_hint(poses.shape[1])} expected 165 (SMPL-X)", path=p
            )
        parts = {
            "root_orient": poses[:, 0:3],
            "pose_body": poses[:, 3:66],
            "pose_jaw": poses[:, 66:69],
            "pose_eye": poses[:, 69:75],
            "pose_hand": poses[:, 75:165],
        }
    for key, width in (("root_orient", 3), ("pose_body", 63)):
        if parts[key].shape[1] != width:
            raise BadShape(f"{key} has width {parts[key].shape[1]}, expected {width}", path=p)
    n = parts["root_orient"].shape[0]
    if parts["pose_body"].shape[0] != n:
        raise BadShape(f"pose_body has {parts['pose_body'].shape[0]} frames, root_orient {n}", path=p)
    trans = _frames(m.raw("trans"), "trans", 3, n, p)
    fps, fps_src = _frame_rate(m, ("mocap_frame_rate", "mocap_framerate"), source_fps, p)
    blocks = [(L.ROOT.start, parts["root_orient"]), (L.BODY.start, parts["pose_body"])]
    if "pose_hand" in parts:
        blocks.append((L.LEFT_HAND.start, parts["pose_hand"]))  # left then right, as the layout
    if "pose_eye" in parts:
        blocks.append((L.EYES.start, parts["pose_eye"]))
    jaw = parts.get("pose_jaw", np.zeros((n, 3)))
    model = "smplx"
    if "surface_model_type" in m:
        model = _text(m.raw("surface_model_type"), "surface_model_type", p).lower() or "smplx"
        if model not in ("smplx", "smplh", "smplx_locked_head"):
            raise UnsupportedFormat(f"surface_model_type {model!r} is not smplx or smplh", path=p)
        model = "smplh" if model == "smplh" else "smplx"
    kind = "amass-smplx" if {"mocap_frame_rate", "gender"} <= m.keys else "smplx-partial"
    motion = Motion(
        kind,
        model,
        fps,
        tuple(blocks),
        np.asarray(jaw, dtype=np.float64),
        trans,
        _vector(m.get("betas"), "betas", p),
        _gender(m.get("gender"), p, optional=True),
        fps_src,
    )
    return _check_motion(motion, p)


def _expressions_from(m: _Members) -> ExpressionLibrary:
    p = m.path
    weights = _matrix(m.raw("weights"), "weights", p)
    names_arr = m.raw("names")
    if names_arr.ndim != 1 or names_arr.dtype.kind not in "US":
        raise BadShape("names must be a 1-D array of strings", path=p)
    names = [n.decode("utf-8") if isinstance(n, bytes) else str(n) for n in names_arr.tolist()]
    if len(names) != weights.shape[1]:
        raise BadShape(f"names has {len(names)} entries, weights {weights.shape[1]} columns", path=p)
    n = weights.shape[0]
    if n == 0:
        raise EmptySequence("expression library has no frames", path=p)
    eye = _frames(m.raw("eye_pose"), "eye_pose", 6, n, p) if "eye_pose" in m else None
    jaw = _frames(m.raw("jaw"), "jaw", 3, n, p) if "jaw" in m else None
    for key, arr in (("weights", weights), ("eye_pose", eye), ("jaw", jaw)):
        if arr is not None:
            _check_finite(arr, key, p)
            check_stored_finite(arr, key, p)
    check_bound(weights, MAX_EXPRESSION_WEIGHT, "weights", "", p)
    for key, arr in (("eye_pose", eye), ("jaw", jaw)):
        if arr is not None:
            check_bound(arr, MAX_AXIS_ANGLE_RAD, key, "rad", p, per=3)
    return ExpressionLibrary(weights, names, eye, jaw)


# --- npy ---------------------------------------------------------------------------------
def _read_npy(path: Path, data: bytes) -> HandLibrary:
    p = str(path)
    shape, dtype, header_len = npy_header(data[: 16 + MAX_NPY_HEADER_BYTES], p, ".npy")
    claimed, held = npy_claim(shape, dtype), len(data) - header_len
    if claimed > held and not dtype.hasobject:  # before numpy allocates the claimed array; objects: refused below
        raise UnreadableFile(
            f"truncated or corrupt .npy: its header claims {claimed:,} data bytes, the file holds {held:,}", path=p
        )
    try:
        arr = np.load(io.BytesIO(data), allow_pickle=False)
    except ValueError as exc:
        if "max_header_size" in str(exc):
            raise UnreadableFile(_HEADER_TOO_LARGE, path=p) from None
        if "allow_pickle" in str(exc):
            raise UnreadableFile("object array (pickled Python objects); refused", path=p) from None
        raise UnreadableFile(f"truncated or corrupt .npy ({exc})", path=p) from None
    except (EOFError, OSError) as exc:
        raise UnreadableFile(f"truncated or corrupt .npy ({exc})", path=p) from None
    arr = _matrix(arr, "array", p)
    if arr.shape[1] != 45:
        raise UnsupportedFormat(f".npy of shape {arr.shape} is not a MANO hand pose library (N,45)", path=p)
    stem = path.stem
    side = "L" if stem.endswith("_L") else "R" if stem.endswith("_R") else None
    if side is None:
        raise UnsupportedFormat(
            "an (N,45) hand pose array, but the file name does not say the side "
            "(expected ..._L.npy or ..._R.npy, as MANO's handsOnly_REGISTRATIONS_r_lm___POSES___L.npy)",
            path=p,
        )
    if arr.shape[0] == 0:
        raise EmptySequence("hand pose library has no poses", path=p)
    _check_finite(arr, "hand poses", p)
    _check_rotations(arr, "hand poses", p)
    return HandLibrary(side, arr)


# --- pickles -----------------------------------------------------------------------------
def _read_pickle(path: Path, data: bytes, source_fps: float | None) -> Motion:
    p = str(path)
    obj = safe_loads(data, p)
    check_pickle_arrays(obj, len(data), p)  # numpy.ndarray((1000000, 165)) in 133 bytes: refused
    if not isinstance(obj, dict):
        raise UnsupportedFormat(f"pickle holds a {type(obj).__name__}, not a MoSh result dict", path=p)
    m = _DictMembers(p, obj)
    # Objects of classes outside the allow-list (MoSh++ pickles its OmegaConf configuration)
    # load as placeholders and are dropped; a field ingest reads must be real data.
    needed = m.needed
    gender_source = "gender"
    if "fullpose" in obj:
        kind, pose_key, trans_key, betas_key = "mosh-stageii", "fullpose", "trans", "betas"
        debug = needed(obj, "stageii_debug_details")
        fps_val = needed(obj, "mocap_frame_rate", needed(obj, "mocap_framerate"))
        if fps_val is None and isinstance(debug, dict):
            fps_val = needed(debug, "mocap_frame_rate", needed(debug, "mocap_framerate"), "stageii_debug_details.")
    elif "pose_est_fullposes" in obj:
        kind, pose_key, trans_key, betas_key = "mosh-legacy", "pose_est_fullposes", "pose_est_trans", "shape_est_betas"
        fps_val = needed(obj, "mocap_framerate", needed(obj, "mocap_frame_rate"))
    else:
        raise UnsupportedFormat(
            "pickle is not a MoSh stage-II result (no fullpose or pose_est_fullposes; keys: "
            f"{', '.join(sorted(map(str, obj)))})",
            path=p,
        )
    poses = _matrix(m.raw(pose_key), pose_key, p)
    n, width = poses.shape
    jaw = np.zeros((n, 3))
    blocks: tuple[tuple[int, np.ndarray], ...]
    if width == L.SMPLH_WIDTH:
        model = "smplh"
        blocks = ((0, poses),)
    elif width == L.SMPLX_WIDTH:
        model = "smplx"
        blocks = ((0, poses[:, 0:66]), (L.LEFT_HAND.start, poses[:, 75:165]), (L.EYES.start, poses[:, 69:75]))
        jaw = poses[:, 66:69].copy()
    else:
        raise BadShape(f"{pose_key} has width {width}; {_width_hint(width)} expected 156 or 165", path=p)
    trans = _frames(m.raw(trans_key), trans_key, 3, n, p)
    fps, fps_src = _rate_value(fps_val, source_fps, "mocap_frame_rate", p)
    betas = _vector(needed(obj, betas_key), betas_key, p)
    gender = needed(obj, "gender")
    if gender is None and kind == "mosh-legacy" and needed(obj, "shape_est_templatemodel") is not None:
        # Old MoSh records the gender only in the body model it fitted: .../male/model.pkl
        gender_source = "shape_est_templatemodel"
        gender = gender_from_model_path(_text(obj["shape_est_templatemodel"], gender_source, p), p)
    motion = Motion(
        kind,
        model,
        fps,
        blocks,
        jaw,
        trans,
        betas,
        _gender(None if gender is None else np.asarray(gender), p, optional=True, key=gender_source),
        fps_src,
    )
    return _check_motion(motion, p)


_MODEL_GENDERS = {"male": "male", "female": "female", "neutral": "neutral", "m": "male", "f": "female"}


def gender_from_model_path(text: str, path: str) -> str:
    """The gender of a body-model path as old MoSh records it in ``shape_est_templatemodel``:
    a folder named for it (``.../smplh/male/model.pkl``) or SMPL's file names
    (``basicModel_f_lbs_10_207_0_v1.0.0.pkl``, ``SMPLH_female.pkl``). Raises
    :class:`UnknownGender` naming the path when it says none."""
    parts = [q for q in text.replace("\\", "/").lower().split("/") if q]
    for folder in reversed(parts[:-1]):
        if folder in ("male", "female", "neutral"):
            return folder
    stem = parts[-1].rsplit(".", 1)[0] if parts else ""
    tokens = [t for t in stem.replace("-", "_").split("_") if t]
    found = {_MODEL_GENDERS[t] for t in tokens if t in _MODEL_GENDERS}
    found |= {g for g in ("female", "male", "neutral") if g in stem and not (g == "male" and "female" in stem)}
    if len(found) == 1:
        return found.pop()
    raise UnknownGender(f"shape_est_templatemodel {text!r} names no gender (male, female or neutral)", path=path)


class _DictMembers:
    def __init__(self, path: str, obj: dict):
        self.path, self.obj = path, obj

    def needed(self, container: dict, key: str, default=None, prefix: str = ""):
        """``container[key]`` (or ``default`` when absent), refusing a placeholder object."""
        if key not in container:
            return default
        value = container[key]
        name = placeholder_name(value)
        if name is not None:
            raise UnsafePickle(
                f"{prefix}{key} is a {name} object, not numpy data; assetkit builds only numpy arrays and "
                "plain containers from a pickle",
                path=self.path,
            )
        return value

    def raw(self, key: str) -> np.ndarray:
        if key not in self.obj:
            raise MissingKey(f"missing key {key!r}", path=self.path)
        self.needed(self.obj, key)
        try:
            return np.asarray(self.obj[key])
        except (ValueError, TypeError) as exc:  # ragged nested lists, odd objects
            raise BadShape(f"{key} is not a regular array ({exc})", path=self.path) from None


# --- value checks ------------------------------------------------------------------------
def _width_hint(width: int) -> str:
    hints = {
        72: "72 is SMPL (no finger joints), not supported;",
        99: "99 looks like SMPL+H with PCA hands;",
        66: "66 is body only, without hands;",
        156: "156 is SMPL+H;",
        165: "165 is SMPL-X;",
    }
    return hints.get(width, "")


def _numeric(arr: np.ndarray, key: str, path: str) -> np.ndarray:
    if arr.dtype.kind not in "fiub":
        raise BadShape(f"{key} has dtype {arr.dtype}, expected numbers", path=path)
    return np.asarray(arr, dtype=np.float64)


def _matrix(arr: np.ndarray, key: str, path: str) -> np.ndarray:
    arr = _numeric(np.asarray(arr), key, path)
    if arr.ndim != 2:
        raise BadShape(f"{key} has shape {arr.shape}, expected (frames, width)", path=path)
    if arr.shape[0] == 0:
        raise EmptySequence(f"{key} has zero frames", path=path)
    return arr


def _frames(arr: np.ndarray, key: str, width: int, n: int, path: str) -> np.ndarray:
    arr = _numeric(np.asarray(arr), key, path)
    if arr.ndim != 2 or arr.shape[1] != width:
        raise BadShape(f"{key} has shape {arr.shape}, expected ({n}, {width})", path=path)
    if arr.shape[0] != n:
        raise BadShape(f"{key} has {arr.shape[0]} frames but poses has {n}", path=path)
    return arr


def _vector(arr, key: str, path: str) -> np.ndarray:
    if arr is None:
        return np.zeros(0)
    arr = _numeric(np.asarray(arr), key, path)
    if arr.ndim == 2 and arr.shape[0] >= 1:
        arr = arr[0]  # per-frame betas (some exporters): the subject shape is constant
    if arr.ndim != 1:
        raise BadShape(f"{key} has shape {arr.shape}, expected a vector", path=path)
    _check_finite(arr, key, path)
    return arr


def _text(arr, key: str, path: str) -> str:
    value = np.asarray(arr)
    if value.size != 1:
        raise BadShape(f"{key} should be a single string, has shape {value.shape}", path=path)
    item = value.reshape(()).item()
    if isinstance(item, bytes):
        try:
            item = item.decode("utf-8")
        except UnicodeDecodeError:
            item = item.decode("latin-1")
    if not isinstance(item, str):
        raise BadShape(f"{key} should be a string, is {type(item).__name__}", path=path)
    return item.strip()


def _gender(arr, path: str, optional: bool, key: str = "gender") -> str | None:
    if arr is None:
        if optional:
            return None
        raise MissingKey("missing key 'gender'", path=path)
    g = _text(arr, key, path).lower()
    if g not in L.GENDERS:
        raise UnknownGender(f"{key} {g!r} is not one of {', '.join(L.GENDERS)}", path=path)
    return g


def _frame_rate(m: _Members, keys: tuple[str, ...], source_fps: float | None, path: str):
    for key in keys:
        if key in m:
            return _rate_value(m.raw(key), source_fps, key, path)
    return _rate_value(None, source_fps, keys[0], path)


def _rate_value(value, source_fps: float | None, key: str, path: str) -> tuple[float, str]:
    if value is None:
        if source_fps is None:
            raise MissingKey(f"missing key {key!r} (the frame rate); pass --source-fps to supply it", path=path)
        value, origin = source_fps, "flag"
    else:
        origin = "file"
    try:
        fps = float(np.asarray(value, dtype=np.float64).reshape(()))
    except (TypeError, ValueError):
        raise BadFrameRate(f"frame rate {value!r} is not a number", path=path) from None
    if not np.isfinite(fps) or fps <= 0:
        raise BadFrameRate(f"frame rate {fps:g} is not a positive number", path=path)
    if fps > MAX_FPS:
        raise BadFrameRate(f"frame rate {fps:g} fps is implausible (more than {MAX_FPS:g})", path=path)
    if fps < MIN_FPS:  # 0.005 fps would resample 30 frames to 174,001
        raise BadFrameRate(f"frame rate {fps:g} fps is implausible (less than {MIN_FPS:g})", path=path)
    return fps, origin


def _check_finite(arr: np.ndarray, key: str, path: str) -> None:
    # Fast path: any NaN/Inf makes the sum non-finite (one pass, no boolean temporary); a sum
    # that overflows from finite values falls through to the exact check below.
    with np.errstate(over="ignore", invalid="ignore"):
        if arr.size == 0 or np.isfinite(np.sum(arr)):
            return
    finite = np.isfinite(arr)
    if not finite.all():
        bad = ~finite.reshape(finite.shape[0], -1).all(axis=1) if arr.ndim > 1 else ~finite
        rows = np.flatnonzero(bad)
        raise NonFiniteValues(f"{key} holds NaN or Inf in {rows.size} row(s), first at row {int(rows[0])}", path=path)


def _check_rotations(arr: np.ndarray, key: str, path: str) -> None:
    """Finite in float32 (what the store keeps) and every axis-angle within the plausible angle."""
    check_stored_finite(arr, key, path)
    check_bound(arr, MAX_AXIS_ANGLE_RAD, key, "rad", path, per=3)


def _check_motion(motion: Motion, path: str) -> Motion:
    if motion.frames == 0:
        raise EmptySequence("sequence has zero frames", path=path)
    if not _plainly_valid(motion):  # the exact checks, in their order, name the first problem
        for key in ("pose", "jaw", "trans"):
            _check_finite(getattr(motion, key), key, path)
        # Values the float32 store turns into Inf (1e300), and finite values no capture holds
        # (2**63 from a uint64 array): refused here, not found later by QA or sampling.
        _check_rotations(motion.pose, "pose", path)
        _check_rotations(motion.jaw, "jaw", path)
        check_stored_finite(motion.trans, "trans", path)
        check_bound(motion.trans, MAX_TRANSLATION_M, "trans", "m", path)
    check_stored_finite(motion.betas, "betas", path)
    check_bound(motion.betas, MAX_BETA, "betas", "sd", path)
    return motion


def _plainly_valid(motion: Motion) -> bool:
    """True when per-column minima and maxima alone prove that the pose, jaw and translation
    pass every check of :func:`_check_motion`: all finite, and every axis-angle's norm within
    ``MAX_AXIS_ANGLE_RAD`` even with each component at its column's largest magnitude (so also
    finite in float32). Two reductions over the source arrays instead of a norm per joint and
    frame and a float32 copy: most of the reading time at the paper library's scale. False
    says nothing (the exact checks then run)."""
    bound = MAX_AXIS_ANGLE_RAD * (1 - 1e-9)  # margin for rounding in the exact norm
    with np.errstate(invalid="ignore", over="ignore"):
        for lo, hi in (motion.column_ranges, (motion.jaw.min(axis=0), motion.jaw.max(axis=0))):
            if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
                return False
            big = np.maximum(np.abs(lo), np.abs(hi))
            if float((big.reshape(-1, 3) ** 2).sum(axis=1).max()) > bound * bound:
                return False
        lo, hi = motion.trans.min(axis=0), motion.trans.max(axis=0)
        if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
            return False
        return float(np.maximum(np.abs(lo), np.abs(hi)).max()) <= MAX_TRANSLATION_M
