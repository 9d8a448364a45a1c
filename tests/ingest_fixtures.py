"""A mixed pose source tree in the real layouts, shared by the ingest path tests.

AMASS SMPL+H takes at 30/60/120/50/59.94/24 fps (float64 and float32 arrays, constant and
varying hands, bytes and str genders, one without gender beside a ``shape.npz``), SMPL-X
stage-II with and without the split keys, MoSh++ and old MoSh pickles, a MANO hand library,
and two bad files (NaN in one frame, a truncated zip).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tests.conftest import make_tree, smplh_npz, smplx_npz
from tests.pose_fixtures import mosh_legacy, mosh_stageii, npy_bytes, py2_pickle


def _resting(frames: int, seed: int) -> np.ndarray:
    # near the SMPL zero pose with arms down (1.1 rad at each shoulder), not exact zeros
    rng = np.random.default_rng(seed)
    poses = rng.normal(0, 0.05, (frames, 156))
    poses[:, 16 * 3 + 2] += -1.1
    poses[:, 17 * 3 + 2] += 1.1
    return poses


def mixed_pose_tree(root: Path) -> Path:
    """Write the tree under ``root``; returns ``root``. 14 files: 11 ingest, 1 shape file is
    recognised, 2 are rejected."""
    nan = smplh_npz(frames=30, seed=9)
    nan["poses"][17, 40] = np.nan
    spec: dict = {
        "DS/S1/a_poses.npz": smplh_npz(frames=61, fps=60.0, seed=1),
        "DS/S1/b_poses.npz": smplh_npz(frames=121, fps=120.0, seed=2, hands="constant", gender=np.array(b"female")),
        "DS/S1/c_poses.npz": smplh_npz(frames=53, fps=50.0, seed=3),
        "DS/S2/d_poses.npz": smplh_npz(frames=70, fps=59.94, seed=4, gender=None),
        "DS/S2/shape.npz": {"gender": np.array("female"), "betas": np.linspace(-1, 1, 16)},
        "DS/S2/e_poses.npz": smplh_npz(frames=40, fps=24.0, seed=5, hands="zeros"),
        "DS/S2/f_poses.npz": smplh_npz(frames=45, fps=30.0, seed=6, poses=_resting(45, 6).astype(np.float32)),
        "X/S3/g_stageii.npz": smplx_npz(frames=91, fps=120.0, seed=7),
        "X/S3/h_stageii.npz": smplx_npz(frames=31, fps=60.0, seed=8, split=False),
        "MoSh/S4/i_stageii.pkl": py2_pickle(mosh_stageii(frames=48, fps=60.0)),
        "MoSh/S4/j.pkl": py2_pickle(mosh_legacy(frames=40, fps=120.0)),
        "mano/hands___L.npy": npy_bytes(np.random.default_rng(10).normal(0, 0.3, (7, 45))),
        "DS/S1/nan_poses.npz": nan,
    }
    make_tree(root, spec)
    good = (root / "DS/S1/a_poses.npz").read_bytes()
    (root / "DS/S1/cut_poses.npz").write_bytes(good[: len(good) // 2])
    return root
