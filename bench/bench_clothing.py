"""Clothing benchmarks: outfit sampling throughput, the conflict matrix, and map checks per
garment at production resolutions. Prints figures; asserts nothing.

    /work/venv/bin/python bench/bench_clothing.py [--rows 100000] [--garments 400] [--res 1024]
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # for tests.clothing_fixtures

from assetkit.clothing import coverage as cov
from assetkit.clothing.catalog import ClothingCatalog, ClothingEntry
from assetkit.clothing.categories import category_names
from assetkit.clothing.maps import check_garment_maps
from assetkit.clothing.outfits import OutfitSampler
from assetkit.clothing.sidecar import parse_sidecar


def synthetic_catalog(n: int, rng: np.random.Generator):
    """``n`` garments spread over the garment categories plus 30 accessories, random
    rectangular coverage, layers 0-3, a third gender-specific."""
    cats = category_names("garment")
    entries, covs = {}, {}
    for i in range(n):
        c = cats[i % len(cats)]
        d = {
            "category": c,
            "name": f"g{i}",
            "licence": "x",
            "displacement_scale": 0.01,
            "displacement_midlevel": 0.5,
            "normal_convention": "opengl",
            "layer": int(rng.integers(0, 4)),
            "gender_fit": str(rng.choice(["unisex", "unisex", "male", "female"])),
        }
        if c in ("gloves", "watch", "bracelet", "ring"):
            d["side"] = str(rng.choice(["left", "right", "both"]))
        if c == "top" and rng.random() < 0.15:
            d["one_piece"] = True
        s = parse_sidecar(d)
        entries[s.asset_id] = ClothingEntry(s.asset_id, s, "sha256:x", "")
        m = np.zeros((64, 64), np.uint8)
        r0, c0 = rng.integers(0, 48, 2)
        m[r0 : r0 + rng.integers(4, 16), c0 : c0 + rng.integers(4, 16)] = 255
        covs[s.asset_id] = m
    for i in range(30):
        c = ("headwear", "facewear", "glasses")[i % 3]
        s = parse_sidecar({"category": c, "name": f"a{i}", "licence": "x"})
        entries[s.asset_id] = ClothingEntry(s.asset_id, s, "sha256:x", "")
    return ClothingCatalog(entries), covs


def bench_sampling(rows: int, garments: int) -> dict:
    rng = np.random.default_rng(0)
    cat, covs = synthetic_catalog(garments, rng)
    t = time.perf_counter()
    sampler = OutfitSampler(cat, covs)
    build = time.perf_counter() - t
    genders = rng.choice(np.array(["male", "female", "neutral"], dtype=object), rows)
    import pyarrow  # noqa: F401  (its ~0.5 s import is not sampling time)

    t = time.perf_counter()
    table = sampler.sample(rows, np.random.default_rng(1), genders)
    dt = time.perf_counter() - t
    return {
        "garments": garments,
        "rows": rows,
        "build_s": round(build, 3),
        "sample_s": round(dt, 3),
        "rows_per_s": int(rows / dt),
        "table_mb": round(table.nbytes / 2**20, 1),
    }


def bench_conflicts(n: int) -> dict:
    rng = np.random.default_rng(2)
    fr = np.where(rng.random((n, 64, 64)) < 0.1, 255, 0).astype(np.uint8)
    t = time.perf_counter()
    m = cov.conflict_matrix(fr, rng.integers(0, 4, n))
    return {"garments": n, "conflict_matrix_s": round(time.perf_counter() - t, 3), "pairs": int(m.sum() // 2)}


def bench_maps(res: int) -> dict:
    from tests.clothing_fixtures import garment_sidecar, make_garment, region

    with tempfile.TemporaryDirectory() as tmp:
        mask = region(slice(0, res // 2), slice(0, res // 2), res=res)
        yy, xx = np.mgrid[0:res, 0:res]
        disp = np.where(mask, 0.8 + 0.05 * np.sin(xx / 7.0), 0.5)
        maps = {
            "albedo": np.full((res, res, 3), 180, np.uint8),
            "displacement": np.rint(disp * 65535).astype(np.uint16),
            "normal": np.broadcast_to(np.array([128, 128, 255], np.uint8), (res, res, 3)).copy(),
            "roughness": np.full((res, res), 170, np.uint8),
            "metallic": np.zeros((res, res), np.uint8),
        }
        folder = make_garment(Path(tmp), maps=maps)
        s = parse_sidecar(garment_sidecar())
        t = time.perf_counter()
        r = check_garment_maps(folder, s)
        dt = time.perf_counter() - t
    errors = [f.message for f in r.findings if f.severity == "error"]
    return {"resolution": res, "check_s": round(dt, 3), "errors": errors}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=100_000)
    ap.add_argument("--garments", type=int, default=400)
    ap.add_argument("--res", type=int, default=1024)
    args = ap.parse_args()
    out = {
        "sampling": bench_sampling(args.rows, args.garments),
        "conflicts": bench_conflicts(args.garments * 5),
        "maps": bench_maps(args.res),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
