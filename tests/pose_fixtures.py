"""Builders of pose source files in their real layouts, for the ingest tests (imported by
``test_readers``, ``test_ingest_*``). Nothing here reads a file outside the test's tmp_path."""

from __future__ import annotations

import io
import pickle
import struct
from pathlib import Path

import numpy as np

from assetkit.poses.arkit import ARKIT_BLENDSHAPES


class Py2Pickler(pickle._Pickler):
    """Writes pickles as Python 2 did: every str/bytes as a py2 ``str`` (STRING/BINSTRING
    opcodes, the bytes that latin-1 decoding restores) and numpy under ``numpy.core``."""

    dispatch = pickle._Pickler.dispatch.copy()

    def _save_py2_string(self, obj):
        data = obj.encode("latin-1") if isinstance(obj, str) else bytes(obj)
        if self.proto == 0:
            self.write(pickle.STRING + repr(data)[1:].encode("ascii") + b"\n")
        elif len(data) < 256:
            self.write(pickle.SHORT_BINSTRING + bytes([len(data)]) + data)
        else:
            self.write(pickle.BINSTRING + struct.pack("<i", len(data)) + data)
        self.memoize(obj)

    dispatch[str] = _save_py2_string
    dispatch[bytes] = _save_py2_string

    def save_global(self, obj, name=None):
        module = getattr(obj, "__module__", "")
        if module.startswith("numpy._core"):
            # py2-era numpy lived at numpy.core; write the GLOBAL opcode by hand.
            name = name or obj.__qualname__
            module = module.replace("numpy._core", "numpy.core")
            self.write(pickle.GLOBAL + module.encode() + b"\n" + name.encode() + b"\n")
            self.memoize(obj)
            return
        super().save_global(obj, name)

    dispatch[type] = save_global


def py2_pickle(obj, protocol: int = 2) -> bytes:
    buf = io.BytesIO()
    Py2Pickler(buf, protocol=protocol).dump(obj)
    return buf.getvalue()


def mosh_legacy(frames: int = 20, fps: float = 120.0, seed: int = 3, width: int = 156) -> dict:
    """Keys of an old (Python 2) MoSh stage-II result."""
    rng = np.random.default_rng(seed)
    return {
        "pose_est_fullposes": rng.normal(0, 0.2, (frames, width)),
        "pose_est_trans": rng.normal(0, 1, (frames, 3)),
        "shape_est_betas": rng.normal(0, 1, 10),
        "mocap_framerate": fps,
        "gender": "male",
        "marker_labels": ["C7", "CLAV", "LFHD"],
    }


def mosh_stageii(frames: int = 24, fps: float = 60.0, seed: int = 4, width: int = 165) -> dict:
    """Keys of a MoSh++ stage-II result (``fullpose``; rate under ``stageii_debug_details``)."""
    rng = np.random.default_rng(seed)
    return {
        "fullpose": rng.normal(0, 0.2, (frames, width)),
        "trans": rng.normal(0, 1, (frames, 3)),
        "betas": rng.normal(0, 1, 16),
        "gender": "female",
        "surface_model_type": "smplx",
        "stageii_debug_details": {"mocap_frame_rate": np.float64(fps), "stageii_errs": {"data": 0.01}},
        "markers_latent": np.zeros((5, 3)),
        "latent_labels": ["a", "b", "c", "d", "e"],
    }


def livelink_csv(frames: int = 6, yaw: float = 0.0, pitch: float = 0.0, fps: float = 60.0) -> str:
    """A Live Link Face ARKit CSV: Timecode, BlendShapeCount, 52 blendshapes, head and eye angles."""
    head = [
        "Timecode",
        "BlendShapeCount",
        *ARKIT_BLENDSHAPES,
        "HeadYaw",
        "HeadPitch",
        "HeadRoll",
        "LeftEyeYaw",
        "LeftEyePitch",
        "LeftEyeRoll",
        "RightEyeYaw",
        "RightEyePitch",
        "RightEyeRoll",
    ]
    lines = [",".join(head)]
    for i in range(frames):
        w = [0.0] * len(ARKIT_BLENDSHAPES)
        w[ARKIT_BLENDSHAPES.index("JawOpen")] = i / max(frames - 1, 1)
        tc = f"10:00:00:{i:02d}.000"
        lines.append(
            ",".join(
                [
                    tc,
                    "52",
                    *(f"{v:.6f}" for v in w),
                    "0.1",
                    "0",
                    "0",
                    f"{yaw}",
                    f"{pitch}",
                    "0",
                    f"{yaw}",
                    f"{pitch}",
                    "0",
                ]
            )
        )
    return "\n".join(lines) + "\n"


def npz_bytes(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def npy_bytes(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr)
    return buf.getvalue()


def write(path: Path, data: bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path
