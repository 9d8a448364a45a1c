"""Benchmark of ``assetkit qa``; prints figures, asserts nothing.

A hard-linked copy (``cp -al``) of the paper-scale pose library (2,000,000 frames, built by
``bench/paper_library.py`` / ``bench/bench_sample_poses.py``) gets 1,000 synthetic skin
texture sets (500 face, 500 body, 64x64) and 500 synthetic garments (64x64 maps), ingested
once and kept. Then QA runs twice: cold (no hash cache, no USD validation cache: every file is
hashed, every layer validated) and warm (both caches in ``data/qa/``). Target: within 60 s.

    python bench/bench_qa.py [--poses /tmp/akbench/sampling-library] [--dir /tmp/akbench/qa-library]
                             [--textures 1000] [--garments 500] [--html /tmp/akbench/qa.html]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("COLOUR_SCIENCE__FILTER_USAGE_WARNINGS", "True")
RES = 64
CATEGORIES = ("top", "bottom", "gloves")


def _write(path: Path, px: np.ndarray) -> None:
    import OpenImageIO as oiio

    path.parent.mkdir(parents=True, exist_ok=True)
    if px.ndim == 2:
        px = px[..., None]
    fmt = "uint16" if px.dtype == np.uint16 else "uint8"
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(px.shape[1], px.shape[0], px.shape[2], fmt))
    out.write_image(np.ascontiguousarray(px))
    out.close()


def make_textures(root: Path, n: int, seed: int = 1) -> None:
    """``n`` texture sets, half face half body, tones spread from very light to very dark."""
    rng = np.random.default_rng(seed)
    for i in range(n):
        region = "face" if i % 2 == 0 else "body"
        t = rng.uniform(0, 1)
        rgb = np.array([246, 237, 228]) * (1 - t) + np.array([41, 36, 32]) * t
        px = np.clip(rgb + rng.normal(0, 4, (RES, RES, 3)), 3, 255).astype(np.uint8)
        px[:2] = 0  # a gutter row, like real UV layouts
        name = f"t{i:05d}"
        _write(root / region / f"{name}_albedo.png", px)
        gender = ("male", "female", "neutral")[i % 3]
        (root / region / f"{name}.json").write_text(json.dumps({"gender": gender, "source": "bench", "licence": "CC0"}))


def make_garments(root: Path, n: int, seed: int = 2) -> None:
    rng = np.random.default_rng(seed)
    for i in range(n):
        cat = CATEGORIES[i % len(CATEGORIES)]
        folder = root / cat / f"g{i:05d}"
        mask = np.zeros((RES, RES), bool)
        r0, c0 = rng.integers(0, RES // 2, 2)
        mask[r0 : r0 + RES // 2, c0 : c0 + RES // 2] = True
        maps = {
            "albedo": np.broadcast_to(rng.integers(20, 235, 3).astype(np.uint8), (RES, RES, 3)).copy(),
            "displacement": np.rint(np.where(mask, 0.8, 0.5) * 65535).astype(np.uint16),
            "normal": np.broadcast_to(np.array([128, 128, 255], np.uint8), (RES, RES, 3)).copy(),
            "roughness": np.full((RES, RES), 178, np.uint8),
            "metallic": np.zeros((RES, RES), np.uint8),
        }
        for role, px in maps.items():
            _write(folder / f"{role}.png", px)
        side = {
            "category": cat,
            "name": f"g{i:05d}",
            "licence": "CC0-1.0",
            "tags": ["bench"],
            "gender_fit": "unisex",
            "displacement_scale": 0.01,
            "displacement_midlevel": 0.5,
            "normal_convention": "opengl",
            "layer": 1,
        }
        if cat == "gloves":
            side["side"] = "both"
        (folder / "asset.json").write_text(json.dumps(side))


def build(args) -> None:
    from assetkit.ingest import IngestOptions, ingest
    from assetkit.library import Library

    dest = Path(args.dir)
    marker = dest / "qa-bench.json"
    if marker.exists():
        return
    if dest.exists():
        shutil.rmtree(dest)
    subprocess.run(["cp", "-al", str(args.poses), str(dest)], check=True)
    src = dest.parent / (dest.name + "-sources")
    shutil.rmtree(src, ignore_errors=True)
    t0 = time.perf_counter()
    make_textures(src / "textures", args.textures)
    make_garments(src / "clothing", args.garments)
    t1 = time.perf_counter()
    report = ingest(Library(dest), [src / "textures", src / "clothing"], IngestOptions(workers=2))
    t2 = time.perf_counter()
    marker.write_text(
        json.dumps(
            {
                "textures": args.textures,
                "garments": args.garments,
                "counts": report.counts,
                "make_seconds": round(t1 - t0, 1),
                "ingest_seconds": round(t2 - t1, 1),
            },
            indent=1,
            sort_keys=True,
        )
    )
    print(f"built {dest}: {report.counts} (sources {t1 - t0:.1f} s, ingest {t2 - t1:.1f} s)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", default="/tmp/akbench/sampling-library")
    ap.add_argument("--dir", default="/tmp/akbench/qa-library")
    ap.add_argument("--textures", type=int, default=1000)
    ap.add_argument("--garments", type=int, default=500)
    ap.add_argument("--html", default="/tmp/akbench/qa-report.html")
    args = ap.parse_args()
    if not Path(args.poses, "catalogs", "library.usda").exists():
        print(f"no pose library at {args.poses}; run bench/bench_sample_poses.py first", file=sys.stderr)
        return 2
    build(args)
    from assetkit.library import Library
    from assetkit.poses.frames import FrameIndex
    from assetkit.qa.hashcache import cache_path
    from assetkit.qa.report_html import write_html_report
    from assetkit.qa.report_json import report_to_json

    lib = Library(Path(args.dir))
    print(f"library: {FrameIndex.open(lib).n_frames:,} frames, {json.loads((lib.root / 'qa-bench.json').read_text())}")
    cache_path(lib).unlink(missing_ok=True)
    (lib.data_dir / "qa" / "usd-cache.json").unlink(missing_ok=True)
    from assetkit.qa import run_qa

    for label in ("cold (no caches)", "warm (hash and USD caches)"):
        t0 = time.perf_counter()
        report = run_qa(lib)
        t1 = time.perf_counter()
        write_html_report(report, args.html)
        t2 = time.perf_counter()
        js = report_to_json(report)
        print(
            f"\nQA {label}: {t1 - t0:.1f} s (+ HTML {t2 - t1:.1f} s, {Path(args.html).stat().st_size / 1e6:.1f} MB); "
            f"hashed {report.hashed_files:,} files / {report.hashed_bytes / 1e9:.2f} GB; "
            f"{len(report.findings):,} findings; JSON {len(js) / 1e6:.2f} MB"
        )
        for rule, sec in sorted(report.timings.items(), key=lambda kv: -kv[1])[:8]:
            print(f"  {rule:24s} {sec:6.2f} s")
        print("  target: <= 60 s", "(met)" if t1 - t0 <= 60 else "(NOT met)")
    # Libraries ingested before column hashes were recorded (like the paper library) make
    # integrity.sha256 "could not check" the store; time hashing its columns directly.
    from assetkit.qa.hashcache import HashCache

    cols = sorted(p.relative_to(lib.root).as_posix() for p in (lib.root / "data/poses/store").glob("seg-*/*.npy"))
    hc = HashCache(lib, use_cache=False)
    t0 = time.perf_counter()
    hc.hashes(cols)
    dt = time.perf_counter() - t0
    print(
        f"\nframe-store columns hashed in parallel ({hc.workers} threads): {hc.hashed_bytes / 1e9:.2f} GB in "
        f"{dt:.1f} s ({hc.hashed_bytes / 1e9 / dt:.2f} GB/s)"
    )
    summary = report.summary
    print("\nfindings per catalog:", {c: {k: v for k, v in s.items() if v} for c, s in summary.items()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
