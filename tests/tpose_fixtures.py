"""Pose libraries with realistic T-pose holds, or none, for the T-pose class tests.

Built the way real AMASS takes look, not with planted exact zeros:

- every subject has its own calibration hold: the rest pose plus a per-subject offset drawn
  with sigma up to 0.15 rad on each axis-angle component of each body joint (real subjects
  never hold the T-pose exactly), plus 0.01 rad frame jitter;
- holds have random lengths at the start and end of a take, with a half-second cosine ramp
  into the motion (ramp frames are neither hold nor motion in the ground truth);
- motion starts from standing with the arms down (shoulders ~1.1 rad from the T-pose, elbows
  a little bent) and walks, reaches, squats or idles, each joint with its own amplitude.

``hold_sources`` writes such takes; ``no_tpose_sources`` writes takes with no hold and a
good share of plain standing with the arms down. Both return ground-truth labels per stored
frame in the library's global frame order (sequence ids sorted).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from assetkit.ingest import IngestOptions, ingest
from assetkit.library import Library
from assetkit.poses.layout import BODY_JOINTS

FPS = 30.0
HOLD, MOTION, RAMP = 1, 0, -1  # ground-truth labels


def _j(name: str) -> slice:
    i = BODY_JOINTS.index(name)  # joint index 1..21 in the body; columns of poses (F, 156)
    return slice(3 * i, 3 * i + 3)


def arms_down(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 66) root + body: standing with the arms down, per-take style variation."""
    p = np.zeros((n, 66))
    style = rng.normal(0, 0.08, 63)
    p[:, 3:] += style
    p[:, _j("left_shoulder")] += [0.0, 0.0, -1.1 + rng.normal(0, 0.06)]
    p[:, _j("right_shoulder")] += [0.0, 0.0, 1.1 + rng.normal(0, 0.06)]
    p[:, _j("left_elbow")] += [0.0, -0.25, 0.0]
    p[:, _j("right_elbow")] += [0.0, 0.25, 0.0]
    return p


def motion(kind: str, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(n, 66) root + body of one kind of movement from the arms-down stance."""
    p = arms_down(rng, t.size)
    w = 2 * np.pi * rng.uniform(0.4, 1.2) * t + rng.uniform(0, 2 * np.pi)

    def add(joint: str, axis: int, values: np.ndarray) -> None:
        p[:, _j(joint).start + axis] += values

    if kind == "walk":
        for side, sgn in (("left", 1.0), ("right", -1.0)):
            add(f"{side}_hip", 0, sgn * rng.uniform(0.3, 0.5) * np.sin(w))
            add(f"{side}_knee", 0, rng.uniform(0.4, 0.8) * (1 + np.sin(w + sgn * np.pi / 2)) / 2)
            add(f"{side}_shoulder", 1, -sgn * rng.uniform(0.2, 0.4) * np.sin(w))
    elif kind == "reach":
        side = "left" if rng.random() < 0.5 else "right"
        sgn = 1.0 if side == "left" else -1.0
        lift = 0.5 * (1 - np.cos(w))  # raises one arm from down to forward/up and back
        add(f"{side}_shoulder", 2, sgn * rng.uniform(0.6, 1.4) * lift)
        add(f"{side}_shoulder", 1, -sgn * rng.uniform(0.3, 0.9) * lift)
        add(f"{side}_elbow", 1, -sgn * rng.uniform(0.2, 0.9) * lift)
        add("spine2", 1, 0.2 * np.sin(0.5 * w))
    elif kind == "squat":
        depth = 0.5 * (1 - np.cos(w))
        for side in ("left", "right"):
            add(f"{side}_hip", 0, -rng.uniform(0.9, 1.4) * depth)
            add(f"{side}_knee", 0, rng.uniform(1.4, 2.0) * depth)
            add(f"{side}_ankle", 0, -0.3 * depth)
        add("spine1", 0, 0.3 * depth)
    else:  # idle: sway and look around, arms stay down
        add("spine1", 2, 0.08 * np.sin(w))
        add("neck", 1, 0.3 * np.sin(0.7 * w))
        add("head", 0, 0.15 * np.sin(1.3 * w))
    return p


def _take(
    rng: np.random.Generator, kind: str, seconds: float, offset: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """(F, 156) poses and (F,) labels: holds at both ends when ``offset`` (63,) is given."""
    n = int(seconds * FPS)
    t = np.arange(n) / FPS
    body = motion(kind, t, rng)
    labels = np.full(n, MOTION)
    if offset is not None:
        h0, h1 = rng.integers(int(0.4 * FPS), int(2.5 * FPS), 2)  # random hold lengths, frames
        ramp = int(0.5 * FPS)
        k = np.arange(n)
        inside = np.clip(np.minimum(k - h0, n - 1 - h1 - k) / ramp, 0.0, 1.0)
        blend = 0.5 - 0.5 * np.cos(np.pi * inside)  # 0 in the holds, 1 in the motion
        hold = np.zeros((n, 66))
        hold[:, 3:] = offset
        body = hold + blend[:, None] * (body - hold)
        labels = np.where(blend == 0, HOLD, np.where(blend == 1, MOTION, RAMP))
    body[:, 3:] += rng.normal(0, 0.01, (n, 63))  # capture jitter
    body[:, 0:3] = [0.0, rng.uniform(-np.pi, np.pi), 0.0]
    poses = np.zeros((n, 156))
    poses[:, :66] = body
    poses[:, 66:] = rng.normal(0, 0.1, 90)[None]  # constant hands, as subsets without finger capture
    return poses, labels


def _write(root: Path, name: str, poses: np.ndarray, rng: np.random.Generator) -> None:
    root.parent.mkdir(parents=True, exist_ok=True)
    np.savez(
        root,
        poses=poses,
        trans=rng.normal(0, 0.3, (poses.shape[0], 3)),
        betas=rng.normal(0, 1, 16),
        gender=np.array("male"),
        mocap_framerate=np.array(FPS),
    )


def hold_sources(folder: Path, seed: int = 0, subjects: int = 8, takes: int = 2, sigma_max: float = 0.15):
    """Takes with per-subject T-pose holds; returns ``{sequence id: labels (F,)}``."""
    rng = np.random.default_rng([seed, 12])
    truth = {}
    kinds = ("walk", "reach", "squat", "idle")
    for s in range(subjects):
        sigma = rng.uniform(0.5 * sigma_max, sigma_max)
        offset = rng.normal(0, sigma, 63)  # this subject's idea of the T-pose
        for k in range(takes):
            kind = kinds[(s + k) % len(kinds)]
            poses, labels = _take(rng, kind, rng.uniform(5.0, 9.0), offset)
            name = f"s{s:02d}_{kind}{k}_poses"
            _write(folder / "Holds" / f"s{s:02d}" / f"{name}.npz", name, poses, rng)
            truth[f"Holds/s{s:02d}/{name}"] = labels
    return truth


def no_tpose_sources(folder: Path, seed: int = 0, takes: int = 16):
    """Takes with no T-pose at all, about half of them plain standing with the arms down."""
    rng = np.random.default_rng([seed, 13])
    truth = {}
    kinds = ("idle", "walk", "idle", "reach", "idle", "squat")
    for k in range(takes):
        kind = kinds[k % len(kinds)]
        poses, labels = _take(rng, kind, rng.uniform(5.0, 9.0), None)
        name = f"t{k:02d}_{kind}_poses"
        _write(folder / "Plain" / f"p{k % 4}" / f"{name}.npz", name, poses, rng)
        truth[f"Plain/p{k % 4}/{name}"] = labels
    return truth


def build(tmp: Path, truth_fn, **kwargs) -> tuple[Library, np.ndarray]:
    """Ingest the takes ``truth_fn`` writes; returns the library and labels in global frame order."""
    src = tmp / "src"
    truth = truth_fn(src, **kwargs)
    lib = Library(tmp / "lib")
    report = ingest(lib, [src], IngestOptions(fps=FPS, workers=1))
    assert report.ok, report.rejected
    return lib, np.concatenate([truth[k] for k in sorted(truth)])
