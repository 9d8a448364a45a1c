"""A small pose library with known ground truth, for the sampling tests.

Every sequence holds an exact T-pose (zero body pose plus 0.005 rad jitter) for its first and
last ``hold`` frames and moves in between with large joint angles, so the T-pose frames are
known without any rule in assetkit. Sequences ``*_cap`` have varying (captured) hands, the
others a constant hand pose. The MANO libraries hold recognisable rows (row i of the left
library is ``i * 0.001 + 0.1`` in every value; right ``-(i * 0.001 + 0.2)``), and the
expression library has known activations (rows 0..9 all zero).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from assetkit.ingest import IngestOptions, ingest
from assetkit.library import Library

HOLD = 30  # frames at 30 fps: one second of T-pose at each end


def motion_sequence(frames: int, seed: int, captured: bool, fps: float = 30.0) -> dict:
    rng = np.random.default_rng(seed)
    poses = np.zeros((frames, 156))
    t = np.arange(frames) / fps
    mid = slice(HOLD, frames - HOLD)
    k = frames - 2 * HOLD
    # Large, varied motion: each joint follows its own sinusoid with amplitude 0.4-1.0 rad.
    amp = rng.uniform(0.4, 1.0, 63)
    freq = rng.uniform(0.3, 1.5, 63)
    phase = rng.uniform(0, 2 * np.pi, 63)
    poses[mid, 3:66] = amp * np.sin(2 * np.pi * freq * t[mid, None] + phase)
    poses[:, 3:66] += rng.normal(0, 0.005, (frames, 63))
    poses[:, 0:3] = [0.0, rng.uniform(-3, 3), 0.0]
    if captured:
        poses[:, 66:156] = 0.3 * np.sin(2 * np.pi * 0.5 * t[:, None] + rng.uniform(0, 6, 90))
    else:
        poses[:, 66:156] = rng.normal(0, 0.1, 90)[None]
    assert k > 0
    return {
        "poses": poses,
        "trans": rng.normal(0, 0.5, (frames, 3)),
        "betas": rng.normal(0, 1, 16),
        "gender": np.array("female"),
        "mocap_framerate": np.array(fps),
    }


def left_bank(n: int = 50) -> np.ndarray:
    return np.repeat((np.arange(n) * 0.001 + 0.1)[:, None], 45, axis=1)


def right_bank(n: int = 40) -> np.ndarray:
    return -np.repeat((np.arange(n) * 0.001 + 0.2)[:, None], 45, axis=1)


def expression_library(frames: int = 60, k: int = 4) -> dict:
    rng = np.random.default_rng(7)
    w = rng.uniform(0.2, 1.0, (frames, k))
    w[:10] = 0.0
    eye = rng.normal(0, 0.1, (frames, 6))
    return {
        "weights": w,
        "names": np.array([f"shape{i}" for i in range(k)]),
        "eye_pose": eye,
        "jaw": rng.normal(0, 0.1, (frames, 3)),
    }


def build_sources(root: Path, hands: str = "both", expressions: bool = True, n_seq: int = 6) -> Path:
    """Write the source tree; ``hands``: both | left | none."""
    for i in range(n_seq):
        ds = "DSA" if i % 2 == 0 else "DSB"
        captured = i % 3 == 0
        name = f"seq{i:02d}_{'cap' if captured else 'const'}_poses.npz"
        path = root / "amass" / ds / f"subj{i % 2}" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **motion_sequence(150 + 20 * i, seed=i, captured=captured))
    if hands in ("both", "left"):
        (root / "mano").mkdir(parents=True, exist_ok=True)
        np.save(root / "mano" / "handsOnly_REGISTRATIONS_r_lm___POSES___L.npy", left_bank())
        if hands == "both":
            np.save(root / "mano" / "handsOnly_REGISTRATIONS_r_lm___POSES___R.npy", right_bank())
    if expressions:
        (root / "expr").mkdir(parents=True, exist_ok=True)
        np.savez(root / "expr" / "faces.npz", **expression_library())
    return root


def build_library(tmp: Path, **kwargs) -> Library:
    src = build_sources(tmp / "src", **kwargs)
    lib = Library(tmp / "lib")
    roots = [p for p in (src / "amass", src / "mano", src / "expr") if p.exists()]
    report = ingest(lib, roots, IngestOptions(fps=30.0, workers=1))
    assert report.ok, report.rejected
    return lib


def known_tpose_mask(lib: Library) -> np.ndarray:
    """(N,) bool over global frames: True in the held T-pose frames of every sequence."""
    from assetkit.poses.frames import FrameIndex

    idx = FrameIndex.open(lib)
    parts = []
    for e in idx.sequences:
        m = np.zeros(e.frame_count, dtype=bool)
        m[:HOLD] = True
        m[-HOLD:] = True
        parts.append(m)
    return np.concatenate(parts)
