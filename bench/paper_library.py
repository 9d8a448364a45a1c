"""A paper-scale synthetic AMASS-format source tree (>= 2,000,000 frames at 30 fps), and its
ingested library, built deterministically from a seed and cached.

::

    python bench/paper_library.py [OUT_DIR] [--seed N] [--frames N] [--no-ingest]

``OUT_DIR`` (default ``/tmp/akbench``) receives::

    sources/amass/<dataset>/<subject>/<name>_poses.npz    SMPL+H, float64, as AMASS ships them
    sources/amass/<dataset>/<subject>/<name>_stageii.npz  SMPL-X split keys (one dataset)
    sources/amass/<dataset>/<subject>/shape.npz           subject shape (some subjects)
    sources/manifest.json                                 written last: parameters + totals
    library/                                              the ingested library (ensure_paper_library)

Source rates are mixed 30/60/120 fps with a few 50 and 59.94 fps takes; every take starts and
ends in a held T-pose (the rest pose plus a per-subject offset and frame jitter, never exact
zeros) as real capture sessions do, then blends into motion about a standing stance with the
arms down (each shoulder about 1.1 rad from the T-pose, elbows a little bent, per-take style),
as real mocap stands; some takes raise an arm now and then. Hands are captured (varying), a
constant MANO-mean-like pose, or zeros. Each file is written atomically, so an
interrupted build resumes where it stopped; a complete tree with the same parameters is reused.

Other benchmarks use :func:`ensure_paper_library` (returns the ingested ``Library``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from assetkit.poses.layout import BODY_JOINTS

DEFAULT_OUT = Path("/tmp/akbench")
DEFAULT_SEED = 20240613
DEFAULT_FRAMES = 2_000_000  # stored frames after resampling to TARGET_FPS
TARGET_FPS = 30.0
# Bump when the generated content changes (every paper library then rebuilds): 2 = motion about
# an arms-down stance and per-subject T-pose holds (version 1 moved within 0.46 rad of rest).
GENERATOR_VERSION = 2

# (rate, weight): mostly AMASS's common rates, a few 50 / 59.94 fps takes.
RATES = ((30.0, 0.34), (60.0, 0.34), (120.0, 0.24), (50.0, 0.04), (59.94, 0.04))
DATASETS = (
    "PaperCMU",
    "PaperKIT",
    "PaperBMLmovi",
    "PaperHDM05",
    "PaperEyesJapan",
    "PaperTotalCapture",
    "PaperSFU",
    "PaperGRAB",
)
SMPLX_DATASET = "PaperGRAB"  # written as SMPL-X *_stageii.npz with split keys
SEQS_PER_SUBJECT = 40
HANDS = (("captured", 0.3), ("mean", 0.6), ("zeros", 0.1))


def _mano_mean(side: str) -> np.ndarray:
    """A relaxed, slightly curled hand (stand-in for MANO's mean pose), (45,) radians."""
    curl = np.zeros((15, 3))
    curl[:12, 2] = np.tile([0.25, 0.35, 0.2], 4)
    curl[12:, :] = [[0.3, 0.1, 0.2], [0.1, 0.0, 0.15], [0.0, 0.0, 0.1]]
    if side == "R":
        curl[:, 1:] *= -1
    return curl.reshape(45)


def stored_frames(n_source: int, fps: float, target: float = TARGET_FPS) -> int:
    """Frames a sequence keeps after nearest-frame resampling (same formula as assetkit)."""
    return int(np.floor((n_source - 1) * target / fps + 1e-7)) + 1


def plan(seed: int = DEFAULT_SEED, frames: int = DEFAULT_FRAMES) -> list[dict]:
    """The sequences to generate (no arrays): path, rate, source frame count, hand kind, gender."""
    rng = np.random.default_rng([seed, 0])
    rates = np.array([r for r, _ in RATES])
    rate_p = np.array([w for _, w in RATES])
    hand_kinds = [h for h, _ in HANDS]
    hand_p = np.array([w for _, w in HANDS])
    out: list[dict] = []
    total = 0
    i = 0
    while total < frames:
        d = DATASETS[i % len(DATASETS)]
        subj = f"S{(i // (len(DATASETS) * SEQS_PER_SUBJECT)):03d}"
        fps = float(rates[rng.choice(len(rates), p=rate_p)])
        seconds = float(rng.uniform(4.0, 30.0))
        n = int(round(seconds * fps)) + 1
        smplx = d == SMPLX_DATASET
        name = f"{subj}_take{i:05d}" + ("_stageii.npz" if smplx else "_poses.npz")
        out.append(
            {
                "index": i,
                "rel": f"amass/{d}/{subj}/{name}",
                "dataset": d,
                "subject": subj,
                "fps": fps,
                "frames": n,
                "hands": hand_kinds[rng.choice(3, p=hand_p)],
                "smplx": smplx,
                "gender": ("male", "female", "neutral")[(i // len(DATASETS)) % 3],
                "bytes_gender": bool(i % 2),
            }
        )
        total += stored_frames(n, fps)
        i += 1
    return out


def _joint(name: str, axis: int) -> int:
    """Column of body joint ``name``'s axis-angle component ``axis`` within the 63 body values."""
    return 3 * (BODY_JOINTS.index(name) - 1) + axis


def _stance(rng: np.random.Generator, t: np.ndarray) -> np.ndarray:
    """(F, 63) body offset of one take's standing stance: arms down and per-take style.

    SMPL's zero pose is the T-pose; standing with the arms down rotates each shoulder about z
    by about 1.1 rad (left negative, right positive: the arms point along +x and -x in the rest
    pose), with the elbows a little bent. Subjects differ (shoulders 1.1 rad with sd 0.08, 0.04
    rad style on every joint); about one take in four raises an arm toward the side or front now
    and then (up to 0.6-1.3 rad back toward the T-pose), so arm heights spread as in real capture.
    """
    stance = rng.normal(0.0, 0.04, 63)
    stance[_joint("left_shoulder", 2)] -= rng.normal(1.1, 0.08)
    stance[_joint("right_shoulder", 2)] += rng.normal(1.1, 0.08)
    stance[_joint("left_elbow", 1)] -= rng.uniform(0.1, 0.4)
    stance[_joint("right_elbow", 1)] += rng.uniform(0.1, 0.4)
    out = np.broadcast_to(stance, (t.size, 63)).copy()
    if rng.random() < 0.25:
        side, sgn = ("left", 1.0) if rng.random() < 0.5 else ("right", -1.0)
        lift = 0.5 - 0.5 * np.cos(2 * np.pi * rng.uniform(0.1, 0.5) * t + rng.uniform(0, 2 * np.pi))
        out[:, _joint(f"{side}_shoulder", 2)] += sgn * rng.uniform(0.6, 1.3) * lift
        out[:, _joint(f"{side}_shoulder", 1)] -= sgn * rng.uniform(0.0, 0.8) * lift
        out[:, _joint(f"{side}_elbow", 1)] -= sgn * rng.uniform(0.0, 0.8) * lift
    return out


def _subject_hold(seed: int, spec: dict) -> np.ndarray:
    """(63,) a subject's T-pose calibration hold: the rest pose plus a per-subject offset (sd
    0.05 rad per component; real subjects never hold the T-pose exactly), the same in each take."""
    key = sum(ord(c) for c in spec["dataset"] + spec["subject"])
    return np.random.default_rng([seed, 3, key]).normal(0.0, 0.05, 63)


def _poses(spec: dict, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(F,156) float64 SMPL+H poses and (F,3) trans of one planned sequence, vectorised."""
    rng = np.random.default_rng([seed, 1, spec["index"]])
    n, fps = spec["frames"], spec["fps"]
    t = np.arange(n) / fps
    hold = rng.uniform(0.5, 1.2)  # T-pose hold at each end, s
    inside = np.clip(np.minimum(t - hold, t[-1] - hold - t) / 0.5, 0.0, 1.0)
    blend = 0.5 - 0.5 * np.cos(np.pi * inside)  # 0 in the T-pose holds, 1 in the motion
    amp = rng.uniform(0.05, 0.6, 63) * (rng.random(63) < 0.6)
    freq = rng.uniform(0.3, 2.0, 63)
    phase = rng.uniform(0, 2 * np.pi, 63)
    poses = np.zeros((n, 156))
    body = np.sin(np.multiply.outer(2 * np.pi * t, freq) + phase)
    body *= amp
    body += _stance(rng, t)
    body *= blend[:, None]
    hold_pose = _subject_hold(seed, spec) + rng.normal(0, 0.01, (n, 63))  # T-pose holds: never exact zeros
    body += (1.0 - blend)[:, None] * hold_pose
    poses[:, 3:66] = body
    yaw0 = rng.uniform(-np.pi, np.pi)
    poses[:, 1] = yaw0 + 0.4 * blend * np.sin(0.2 * t)
    if spec["hands"] == "captured":
        for sl, side in ((slice(66, 111), "L"), (slice(111, 156), "R")):
            curl = 0.5 + 0.5 * np.sin(2 * np.pi * rng.uniform(0.3, 1.0) * t + rng.uniform(0, 2 * np.pi))
            poses[:, sl] = _mano_mean(side)[None] * (0.5 + 1.5 * curl[:, None])
    elif spec["hands"] == "mean":
        poses[:, 66:111] = _mano_mean("L")
        poses[:, 111:156] = _mano_mean("R")
    heading = np.array([np.sin(yaw0), 0.0, np.cos(yaw0)])
    trans = np.zeros((n, 3))
    trans[:, 1] = 0.93
    trans += heading[None] * (rng.uniform(0.0, 1.4) * np.cumsum(blend) / fps)[:, None]
    return poses, trans


def _write_npz(path: Path, arrays: dict) -> None:
    tmp = path.with_name(f".tmp-{path.name}")
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    os.replace(tmp, path)


def _write_sequence(root: Path, spec: dict, seed: int, betas: np.ndarray) -> None:
    path = root / spec["rel"]
    if path.exists():
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    poses, trans = _poses(spec, seed)
    gender = np.array(spec["gender"].encode() if spec["bytes_gender"] else spec["gender"])
    if spec["smplx"]:
        full = np.zeros((poses.shape[0], 165))
        full[:, :66] = poses[:, :66]
        full[:, 75:165] = poses[:, 66:156]
        arrays = {
            "gender": gender,
            "surface_model_type": np.array("smplx"),
            "mocap_frame_rate": np.array(spec["fps"]),
            "trans": trans,
            "poses": full,
            "betas": betas,
            "num_betas": np.array(betas.size),
            "root_orient": full[:, 0:3],
            "pose_body": full[:, 3:66],
            "pose_jaw": full[:, 66:69],
            "pose_eye": full[:, 69:75],
            "pose_hand": full[:, 75:165],
        }
    else:
        arrays = {
            "poses": poses,
            "trans": trans,
            "betas": betas,
            "gender": gender,
            "mocap_framerate": np.array(spec["fps"]),
            "dmpls": np.zeros((poses.shape[0], 8)),
        }
    _write_npz(path, arrays)


def _params(seed: int, frames: int) -> dict:
    return {"generator_version": GENERATOR_VERSION, "seed": seed, "frames": frames, "target_fps": TARGET_FPS}


def _check_same_size(where: Path, found: dict, wanted: dict) -> None:
    """Refuse to replace a tree of another seed or size: a benchmark asking for the default
    size must not silently delete (and spend minutes rebuilding) a 4 M-frame library someone
    built in that folder. Only a generator bump rebuilds in place."""
    keys = ("seed", "frames", "target_fps")
    if any(found.get(k) != wanted[k] for k in keys):
        have = ", ".join(f"{k} {found.get(k)}" for k in keys)
        ask = ", ".join(f"{k} {wanted[k]}" for k in keys)
        raise SystemExit(
            f"{where}: this folder holds a paper library of {have}, not {ask}; pass the same --frames/--seed "
            "or use another folder (one folder per size)"
        )


def ensure_sources(
    out_dir: str | Path = DEFAULT_OUT, seed: int = DEFAULT_SEED, frames: int = DEFAULT_FRAMES, log=None
) -> tuple[Path, dict]:
    """Build (or reuse) the source tree under ``out_dir/sources``; returns (folder, manifest)."""
    out_dir = Path(out_dir).absolute()
    root = out_dir / "sources"
    manifest_path = root / "manifest.json"
    params = _params(seed, frames)
    if manifest_path.is_file():
        manifest = json.loads(manifest_path.read_text())
        if manifest.get("parameters") == params:
            return root / "amass", manifest
        _check_same_size(manifest_path, manifest.get("parameters") or {}, params)
        # an older generator: start over (file names are keyed by index, so files of the old
        # content would otherwise be reused). Unlinking is safe in a hard-linked copy.
        manifest_path.unlink()
        shutil.rmtree(root / "amass", ignore_errors=True)
    building = root / "building.json"  # parameters of a build in progress (for resuming it)
    if building.is_file() and (found := json.loads(building.read_text())) != params:
        _check_same_size(building, found, params)
        shutil.rmtree(root / "amass", ignore_errors=True)
    root.mkdir(parents=True, exist_ok=True)
    building.write_text(json.dumps(params, sort_keys=True))
    t0 = time.perf_counter()
    specs = plan(seed, frames)
    subjects: dict[tuple[str, str], np.ndarray] = {}
    for k, spec in enumerate(specs):
        key = (spec["dataset"], spec["subject"])
        if key not in subjects:
            srng = np.random.default_rng([seed, 2, len(subjects)])
            subjects[key] = srng.normal(0, 0.8, 16)
            if len(subjects) % 2 == 0:  # half the subjects carry a shape.npz beside their takes
                shape = root / "amass" / key[0] / key[1] / "shape.npz"
                if not shape.exists():
                    shape.parent.mkdir(parents=True, exist_ok=True)
                    _write_npz(shape, {"gender": np.array(spec["gender"]), "betas": subjects[key]})
        _write_sequence(root, spec, seed, subjects[key])
        if log and (k + 1) % 500 == 0:
            log(f"[paper-library] {k + 1}/{len(specs)} files ({time.perf_counter() - t0:.0f} s)")
    by_rate: dict[str, int] = {}
    for s in specs:
        by_rate[f"{s['fps']:g}"] = by_rate.get(f"{s['fps']:g}", 0) + 1
    manifest = {
        "parameters": params,
        "files": len(specs),
        "source_frames": int(sum(s["frames"] for s in specs)),
        "stored_frames": int(sum(stored_frames(s["frames"], s["fps"]) for s in specs)),
        "files_by_rate": by_rate,
        "bytes": int(sum((root / s["rel"]).stat().st_size for s in specs)),
        "build_seconds": round(time.perf_counter() - t0, 1),
    }
    tmp = manifest_path.with_name(".tmp-manifest.json")
    tmp.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, manifest_path)
    building.unlink()
    return root / "amass", manifest


def ensure_paper_library(
    out_dir: str | Path = DEFAULT_OUT, seed: int = DEFAULT_SEED, frames: int = DEFAULT_FRAMES, log=None
):
    """The ingested paper-scale library at ``out_dir/library`` (built and ingested once)."""
    from assetkit.ingest import IngestOptions, ingest
    from assetkit.library import Library

    out_dir = Path(out_dir).absolute()
    sources, manifest = ensure_sources(out_dir, seed, frames, log=log)
    lib = Library(out_dir / "library")
    stamp = lib.root / "paper-library.json"
    if lib.exists() and stamp.is_file() and json.loads(stamp.read_text()).get("manifest") == manifest:
        return lib
    if lib.root.exists():  # built from other sources, or interrupted: ingest is additive, so start over
        shutil.rmtree(lib.root)
    t0 = time.perf_counter()
    report = ingest(lib, [sources], IngestOptions(fps=TARGET_FPS, workers=2, lock_timeout=3600))
    if not report.ok:
        bad = "; ".join(f"{o.path}: {o.message}" for o in report.rejected[:3])
        raise RuntimeError(f"paper library ingest rejected files: {bad}")
    tmp = stamp.with_name(".tmp-paper-library.json")
    tmp.write_text(
        json.dumps(
            {"manifest": manifest, "counts": report.counts, "ingest_seconds": round(time.perf_counter() - t0, 1)},
            indent=1,
            sort_keys=True,
        )
    )
    os.replace(tmp, stamp)
    return lib


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Build the paper-scale synthetic AMASS source tree (and ingest it).")
    ap.add_argument("out_dir", nargs="?", type=Path, default=DEFAULT_OUT, help="output folder (default /tmp/akbench)")
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED)
    ap.add_argument("--frames", type=int, default=DEFAULT_FRAMES, help="stored frames at 30 fps (default 2,000,000)")
    ap.add_argument("--no-ingest", action="store_true", help="build the source tree only")
    args = ap.parse_args(argv)

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    sources, manifest = ensure_sources(args.out_dir, args.seed, args.frames, log=log)
    print(f"sources: {sources}")
    print(
        f"  files {manifest['files']:,}, source frames {manifest['source_frames']:,}, stored frames at 30 fps "
        f"{manifest['stored_frames']:,}, {manifest['bytes'] / 2**30:.2f} GiB, built in {manifest['build_seconds']} s"
    )
    print(f"  files by rate: {manifest['files_by_rate']}")
    if not args.no_ingest:
        lib = ensure_paper_library(args.out_dir, args.seed, args.frames, log=log)
        print(f"library: {lib.root}  ({time.perf_counter() - t0:.1f} s in this run)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
