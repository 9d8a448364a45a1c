"""Benchmark of identity fitting and sampling at SMPL-H scale.

::

    python bench/bench_identity.py [OUT_DIR]     # default /tmp/akbench-identity

Builds synthetic SMPL-H-size model files (6,890 vertices, 16 betas, full-size float64
``posedirs`` (6890, 3, 459), which the reader does not load) and a 260-dimensional face table,
then prints: model read time; ``fit-body`` (least squares + 1,000-shape error report) time;
face fits from 100 rows (Ledoit-Wolf) and 20,000 rows; and ``assetkit sample-identities`` for
100,000 and 1,000,000 rows, each as a separate process with its peak RSS.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from timing import ASSETKIT, timed  # noqa: E402

from assetkit.layout import ensure_layout

V, K, FACE_D = 6890, 16, 260


def make_models(folder: Path) -> dict[str, Path]:
    """Male/female/neutral model files: gendered = linear in the neutral basis + small residual."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    t_n = rng.normal(0, 0.3, (V, 3))
    s_n = rng.normal(0, 0.002, (3 * V, K))
    paths = {}
    for g in ("male", "female", "neutral"):
        if g == "neutral":
            t, s = t_n.reshape(-1), s_n
        else:
            t = t_n.reshape(-1) + s_n @ rng.normal(size=K) + rng.normal(0, 0.001, 3 * V)
            s = s_n @ rng.normal(size=(K, K)) + rng.normal(0, 1e-5, (3 * V, K))
        path = folder / f"{g}.npz"
        if not path.exists():
            np.savez(
                path,
                v_template=t.reshape(V, 3),
                shapedirs=s.reshape(V, 3, K),
                posedirs=np.zeros((V, 3, 459)),
                J_regressor=np.zeros((52, V)),
                weights=np.zeros((V, 52)),
                kintree_table=np.zeros((2, 52), dtype=np.int64),
                f=np.zeros((13776, 3), dtype=np.uint32),
            )
        paths[g] = path
    return paths


def main() -> None:
    from assetkit.identity.body_transfer import fit_body_transfer
    from assetkit.identity.face_gaussians import fit_gaussian
    from assetkit.identity.fits import fit_body_into, fit_face_into
    from assetkit.identity.smplh_model import read_shape_model
    from assetkit.library import Library

    out = Path(sys.argv[1] if len(sys.argv) > 1 else "/tmp/akbench-identity")
    paths = make_models(out / "models")
    size = sum(p.stat().st_size for p in paths.values()) / 2**20
    t = time.perf_counter()
    models = {g: read_shape_model(p) for g, p in paths.items()}
    print(f"read 3 SMPL-H-size model files ({size:.0f} MiB in all, posedirs unread): {time.perf_counter() - t:.2f} s")
    t = time.perf_counter()
    fit = fit_body_transfer(models)
    print(
        f"fit-body ({V} vertices, {K} betas, 1,000-shape error report): {time.perf_counter() - t:.2f} s; "
        + "; ".join(
            f"{g} transfer {tr.transfer_error['rms_mm']:.2f} mm RMS, {tr.transfer_error['max_mm']:.2f} max"
            for g, tr in fit.genders.items()
        )
    )
    rng = np.random.default_rng(1)
    for n in (100, 20_000):
        x = rng.normal(size=(n, FACE_D)) * np.linspace(2, 0.1, FACE_D)
        t = time.perf_counter()
        g = fit_gaussian(x)
        print(
            f"face Gaussian {n} rows × {FACE_D} dims: {time.perf_counter() - t:.2f} s ({g.method}, "
            f"shrinkage {g.shrinkage:.3f}, min eigenvalue {g.min_eigenvalue:.3g})"
        )

    import pyarrow as pa
    import pyarrow.parquet as pq

    lib = Library(out / "lib")
    with lib.lock():
        ensure_layout(lib)
    fit_body_into(lib, paths)
    x = rng.normal(size=(600, FACE_D))
    labels = ["male"] * 300 + ["female"] * 300
    cols = {"gender": pa.array(labels), **{f"c{j:03d}": pa.array(x[:, j]) for j in range(FACE_D)}}
    pq.write_table(pa.table(cols), str(out / "faces.parquet"))
    fit_face_into(lib, out / "faces.parquet")
    for n in (100_000, 1_000_000):
        target = out / f"identities-{n}.parquet"
        wall, rss = timed([*ASSETKIT, "sample-identities", "--n", str(n), "-L", str(lib.root), "--out", str(target)])
        print(
            f"sample-identities --n {n:,} ({K} betas, {FACE_D} face dims): {wall:.2f} s, peak RSS {rss:.0f} MiB, "
            f"{target.stat().st_size / 2**20:.0f} MiB file"
        )


if __name__ == "__main__":
    main()
