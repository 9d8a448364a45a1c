"""The public API's costs, measured in one run: ``import assetkit`` against ``import
assetkit.cli`` (the typer app and every command module), and a sampler's in-memory table against
the same rows written to Parquet (the in-memory path skips the file, keeps the provenance).
Prints figures; asserts nothing.

    python bench/bench_api.py [--n 100000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def import_seconds(module: str, repeat: int) -> float:
    """Best wall time of ``python -c 'import <module>'`` in a fresh interpreter."""
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", f"import {module}"], check=True, cwd=REPO)
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    import assetkit

    bare = import_seconds("sys", args.repeat)
    light = import_seconds("assetkit", args.repeat)
    cli = import_seconds("assetkit.cli", args.repeat)
    print(f"python startup {bare:.3f} s; import assetkit {light:.3f} s; import assetkit.cli {cli:.3f} s")

    lib = assetkit.open_library()
    lib.sample_poses(n=1000)  # pose classes fitted and cached before timing
    mem = parquet = float("inf")
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeat):
            t = time.perf_counter()
            lib.sample_poses(n=args.n, seed=0)
            mem = min(mem, time.perf_counter() - t)
            t = time.perf_counter()
            lib.sample_poses(n=args.n, seed=0, out=Path(tmp) / "p.parquet")
            parquet = min(parquet, time.perf_counter() - t)
    print(
        f"sample_poses n={args.n:,}: in memory {mem:.3f} s, to Parquet {parquet:.3f} s "
        f"(ratio {parquet / mem:.2f}); best of {args.repeat}"
    )


if __name__ == "__main__":
    main()
