"""Synthetic pose sources for the embedded default library, in the real AMASS/MANO layouts.

- ``amass/<dataset>/<subject>/<name>_poses.npz``: SMPL+H sequences at 30, 60 or 120 fps,
  4-9 s each, that start and end in a held T-pose (zero body pose, the SMPL rest pose) as
  real capture sessions do, blending into walking, waving, squatting or reaching motion.
  Some have captured (varying) finger motion, others a constant MANO-mean-like hand pose,
  one all-zero hands. Gender is stored as a 0-d str or bytes array, as AMASS files vary.
  Each subject folder has a ``shape.npz``.
- ``mano/handsOnly_REGISTRATIONS_r_lm___POSES___L.npy`` / ``___R.npy``: (N,45) hand poses.
- ``expressions/synthetic_expressions.npz``: ``weights`` (F,52) ARKit-named activations,
  ``names``, ``eye_pose`` (F,6), ``jaw`` (F,3); ``expressions/livelink_take.csv``: a Live
  Link Face CSV.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..poses import layout as L
from ..poses.arkit import ARKIT_BLENDSHAPES

J = {name: i for i, name in enumerate(L.BODY_JOINTS)}
DATASETS = {"SynthWalk": ("walk", "reach"), "SynthDance": ("wave", "walk"), "SynthFit": ("squat", "reach")}
RATES = (30.0, 60.0, 120.0)


def _mano_mean(side: str) -> np.ndarray:
    """A relaxed, slightly curled hand (stand-in for MANO's mean pose), (45,) radians."""
    curl = np.zeros((15, 3))
    curl[:12, 2] = np.tile([0.25, 0.35, 0.2], 4)  # index, middle, pinky, ring: flex about z
    curl[12:, :] = [[0.3, 0.1, 0.2], [0.1, 0.0, 0.15], [0.0, 0.0, 0.1]]  # thumb
    if side == "R":
        curl[:, 1:] *= -1  # the right hand is the left's mirror (y and z negated)
    return curl.reshape(45)


def _set(pose: np.ndarray, joint: str, values: np.ndarray, axis: int) -> None:
    j = J[joint]
    pose[:, 3 * j + axis] += values


def _motion(kind: str, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Body pose (F,66) incl. root for one motion type at times ``t`` (s)."""
    f = rng.uniform(0.8, 1.3)  # cadence, Hz
    w = 2 * np.pi * f * t
    p = np.zeros((t.size, 66))
    arms_down = -1.2  # rotate shoulders about z to bring T-pose arms to the sides
    if kind == "walk":
        _set(p, "left_hip", -0.5 * np.sin(w), 0)
        _set(p, "right_hip", 0.5 * np.sin(w), 0)
        _set(p, "left_knee", 0.6 * (1 + np.sin(w + 1.2)), 0)
        _set(p, "right_knee", 0.6 * (1 + np.sin(w + 1.2 + np.pi)), 0)
        _set(p, "left_shoulder", np.full(t.size, arms_down), 2)
        _set(p, "right_shoulder", np.full(t.size, -arms_down), 2)
        _set(p, "left_shoulder", 0.4 * np.sin(w), 1)
        _set(p, "right_shoulder", 0.4 * np.sin(w), 1)
        _set(p, "left_elbow", np.full(t.size, -0.3), 1)
        _set(p, "right_elbow", np.full(t.size, 0.3), 1)
    elif kind == "wave":
        _set(p, "right_shoulder", np.full(t.size, 0.9), 2)
        _set(p, "right_elbow", 1.2 + 0.5 * np.sin(2 * w), 1)
        _set(p, "left_shoulder", np.full(t.size, arms_down), 2)
        _set(p, "spine2", 0.1 * np.sin(w), 2)
        _set(p, "head", 0.2 * np.sin(0.5 * w), 1)
    elif kind == "squat":
        depth = 0.5 * (1 - np.cos(w))
        _set(p, "left_hip", -1.3 * depth, 0)
        _set(p, "right_hip", -1.3 * depth, 0)
        _set(p, "left_knee", 2.0 * depth, 0)
        _set(p, "right_knee", 2.0 * depth, 0)
        _set(p, "left_ankle", -0.4 * depth, 0)
        _set(p, "right_ankle", -0.4 * depth, 0)
        # Arms down at the sides (about 1.1 rad from the T-pose at each shoulder, each side its
        # own), swinging forward for balance as the hips go down, elbows a little bent.
        down, swing, bend = rng.normal(1.1, 0.06, 2), rng.uniform(0.5, 0.9), rng.uniform(0.1, 0.4, 2)
        _set(p, "left_shoulder", np.full(t.size, -down[0]), 2)
        _set(p, "right_shoulder", np.full(t.size, down[1]), 2)
        _set(p, "left_shoulder", -swing * depth, 1)
        _set(p, "right_shoulder", swing * depth, 1)
        _set(p, "left_elbow", np.full(t.size, -bend[0]), 1)
        _set(p, "right_elbow", np.full(t.size, bend[1]), 1)
    else:  # reach
        _set(p, "spine1", 0.3 * np.sin(0.5 * w), 0)
        _set(p, "spine3", 0.4 * np.sin(0.5 * w), 1)
        _set(p, "left_shoulder", 0.6 * np.sin(w), 1)
        _set(p, "right_elbow", 0.8 * (1 + np.sin(w)), 1)
        _set(p, "left_collar", 0.2 * np.sin(w), 2)
    p[:, 3:] += rng.normal(0, 0.01, (t.size, 63))  # capture jitter
    return p


def _sequence(kind: str, fps: float, seconds: float, captured: str, rng: np.random.Generator):
    n = int(round(seconds * fps)) + 1
    t = np.arange(n) / fps
    hold = rng.uniform(0.6, 1.0)  # T-pose hold at each end, s
    ramp = 0.5
    inside = np.clip(np.minimum(t - hold, t[-1] - hold - t) / ramp, 0.0, 1.0)
    blend = 0.5 - 0.5 * np.cos(np.pi * inside)  # 0 in the T-pose holds, 1 in the motion
    body = _motion(kind, t, rng) * blend[:, None]
    yaw0 = rng.uniform(-np.pi, np.pi)
    body[:, 0:3] = 0.0
    body[:, 1] = yaw0 + 0.3 * blend * np.sin(0.3 * t)
    poses = np.zeros((n, 156))
    poses[:, :66] = body
    if captured == "captured":
        phase = rng.uniform(0, 2 * np.pi, 2)
        for side, sl, ph in (("L", L.LEFT_HAND, phase[0]), ("R", L.RIGHT_HAND, phase[1])):
            curl = 0.5 + 0.5 * np.sin(2 * np.pi * 0.7 * t + ph)
            poses[:, sl] = _mano_mean(side)[None] * (0.5 + 1.5 * curl[:, None])
    elif captured == "mean":
        poses[:, L.LEFT_HAND] = _mano_mean("L")
        poses[:, L.RIGHT_HAND] = _mano_mean("R")
    speed = 1.1 if kind == "walk" else 0.05
    heading = np.array([np.sin(yaw0), 0.0, np.cos(yaw0)])
    trans = np.zeros((n, 3))
    trans[:, 1] = 0.93 - 0.25 * (kind == "squat") * blend
    trans += heading[None] * (speed * np.cumsum(blend) / fps)[:, None]
    return poses, trans


def make_sources(folder: Path, seed: int) -> list[Path]:
    rng = np.random.default_rng([seed, 1])
    amass = folder / "amass"
    genders = ("male", "female", "neutral")
    count = 0
    for d, (dataset, kinds) in enumerate(DATASETS.items()):
        for s in range(2):
            subject = f"S{d}{s + 1:02d}"
            sub = amass / dataset / subject
            sub.mkdir(parents=True, exist_ok=True)
            gender = genders[(d + s) % 3]
            betas = rng.normal(0, 0.8, 16)
            np.savez(sub / "shape.npz", gender=np.array(gender), betas=betas)
            for k in range(6):
                kind = kinds[k % 2]
                fps = RATES[(count + d) % 3]
                captured = ("captured", "mean", "captured", "mean", "mean", "captured")[k]
                if count == 7:
                    captured = "zeros"
                poses, trans = _sequence(kind, fps, rng.uniform(4.0, 9.0), captured, rng)
                g = np.array(gender) if k % 2 else np.array(gender.encode())  # str or bytes, as AMASS varies
                np.savez(
                    sub / f"{subject}_{kind}{k:02d}_poses.npz",
                    poses=poses,
                    trans=trans,
                    betas=betas,
                    gender=g,
                    mocap_framerate=np.array(fps),
                    dmpls=np.zeros((poses.shape[0], 8)),
                )
                count += 1
    mano = folder / "mano"
    mano.mkdir(parents=True, exist_ok=True)
    for side in ("L", "R"):
        n = 240
        curl = rng.uniform(0.0, 2.0, (n, 5))  # per-finger curl factor
        poses = np.repeat(curl, 3, axis=1)[:, [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14]]
        base = _mano_mean(side).reshape(15, 3)
        finger = np.repeat(np.arange(5), 3)
        hands = base[None] * curl[:, finger][:, :, None] + rng.normal(0, 0.03, (n, 15, 3))
        del poses
        np.save(mano / f"handsOnly_REGISTRATIONS_r_lm___POSES___{side}.npy", hands.reshape(n, 45))
    expr = folder / "expressions"
    expr.mkdir(parents=True, exist_ok=True)
    f, k = 400, len(ARKIT_BLENDSHAPES)
    active = rng.random((f, k)) < 0.12
    weights = np.where(active, rng.beta(2, 3, (f, k)), 0.0)
    weights[: f // 10] = 0.0  # a neutral-face stretch, as real takes start
    jaw = np.zeros((f, 3))
    jaw[:, 0] = 0.4 * weights[:, ARKIT_BLENDSHAPES.index("JawOpen")]
    eye = rng.normal(0, 0.12, (f, 6))
    eye[:, 2::3] = 0.0
    np.savez(
        expr / "synthetic_expressions.npz", weights=weights, names=np.array(ARKIT_BLENDSHAPES), eye_pose=eye, jaw=jaw
    )
    _write_livelink_csv(expr / "livelink_take.csv", rng)
    return [amass, mano, expr]


def _write_livelink_csv(path: Path, rng: np.random.Generator) -> None:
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
    n = 120
    t = np.arange(n) / 60.0
    smile = 0.5 + 0.5 * np.sin(2 * np.pi * 0.5 * t)
    for i in range(n):
        w = np.zeros(len(ARKIT_BLENDSHAPES))
        w[ARKIT_BLENDSHAPES.index("MouthSmileLeft")] = smile[i]
        w[ARKIT_BLENDSHAPES.index("MouthSmileRight")] = smile[i]
        w[ARKIT_BLENDSHAPES.index("EyeBlinkLeft")] = float(i % 40 < 3)
        w[ARKIT_BLENDSHAPES.index("EyeBlinkRight")] = float(i % 40 < 3)
        yaw, pitch = 0.2 * np.sin(2 * np.pi * 0.3 * t[i]), 0.1 * np.cos(2 * np.pi * 0.2 * t[i])
        frame = f"10:00:{i // 60:02d}:{i % 60:02d}.000"
        vals = [
            frame,
            str(len(ARKIT_BLENDSHAPES)),
            *(f"{v:.6f}" for v in w),
            "0.0",
            "0.0",
            "0.0",
            f"{yaw:.6f}",
            f"{pitch:.6f}",
            "0.0",
            f"{yaw:.6f}",
            f"{pitch:.6f}",
            "0.0",
        ]
        lines.append(",".join(vals))
    path.write_text("\n".join(lines) + "\n")
