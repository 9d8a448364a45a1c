"""GMM pose classes: the T-pose class found by the model (not by a rule), storage, refit."""

from __future__ import annotations

import numpy as np
import pytest

from assetkit.errors import BadArgument
from assetkit.poses.classify import ensure_classes, fit_classes, load_classes
from tests.sampling_fixtures import build_library, known_tpose_mask


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return build_library(tmp_path_factory.mktemp("classify"))


def test_tpose_class_recognises_held_tpose_frames(lib):
    with lib.lock():
        classes = fit_classes(lib, components=6, seed=0)
    truth = known_tpose_mask(lib)
    found = classes.is_tpose
    assert found.shape == truth.shape
    recall = found[truth].mean()
    precision = truth[found].mean()
    assert recall > 0.95, recall
    assert precision > 0.9, precision
    assert classes.tpose_prob[truth].mean() > 0.9
    assert sum(classes.counts().values()) == truth.size


def test_stored_and_reloaded(lib):
    with lib.lock():
        fitted = fit_classes(lib, components=5, seed=3)
    again = load_classes(lib)
    assert again is not None
    assert np.array_equal(again.klass, fitted.klass)
    assert again.meta["components"] == 5 and again.meta["seed"] == 3
    assert again.meta["poses_content_hash"] == lib.content_hash(("poses",))


def test_deterministic(lib):
    with lib.lock():
        a = fit_classes(lib, components=4, seed=1).klass.copy()
        b = fit_classes(lib, components=4, seed=1).klass.copy()
    assert np.array_equal(a, b)


def test_ensure_refits_when_catalog_changes(tmp_path):
    from assetkit.ingest import IngestOptions, ingest
    from tests.sampling_fixtures import motion_sequence

    lib = build_library(tmp_path, n_seq=3)
    _, refit = ensure_classes(lib, components=4)
    assert refit
    _, refit = ensure_classes(lib, components=4)
    assert not refit
    extra = tmp_path / "more" / "DSC" / "s" / "x_poses.npz"
    extra.parent.mkdir(parents=True)
    np.savez(extra, **motion_sequence(120, seed=99, captured=False))
    assert ingest(lib, [tmp_path / "more"], IngestOptions()).ok
    assert load_classes(lib) is None  # stale: fitted on another catalog
    classes, refit = ensure_classes(lib, components=4)
    assert refit and classes.klass.size == sum(
        e.frame_count
        for e in __import__("assetkit.poses.catalog", fromlist=["read_catalog"]).read_catalog(lib).sequences.values()
    )


@pytest.mark.parametrize("kwargs, text", [({"components": 1}, "at least 2"), ({"subsample": 5}, "subsample")])
def test_bad_arguments(lib, kwargs, text):
    with pytest.raises(BadArgument, match=text):
        fit_classes(lib, **kwargs)


def test_stored_fit_with_other_seed_or_subsample_is_not_reused(lib):
    with lib.lock():
        fit_classes(lib, components=4, seed=7)
    c, refit = ensure_classes(lib, components=4, seed=0)
    assert refit and c.meta["seed"] == 0
    c, refit = ensure_classes(lib, components=4, seed=0)
    assert not refit
    c, refit = ensure_classes(lib, components=4, seed=0, subsample=500)
    assert refit and c.meta["subsample_requested"] == 500


@pytest.mark.parametrize("seed", [-1, 2**32, 10**30])
def test_bad_seed(lib, seed):
    with pytest.raises(BadArgument, match="seed"):
        fit_classes(lib, components=4, seed=seed)


def test_fit_does_not_depend_on_the_thread_count(lib, tmp_path):
    """The same classes with 1 and 2 OpenMP/BLAS threads (KMeans' reductions are thread-sensitive)."""
    import os
    import shutil
    import subprocess
    import sys

    outs = []
    for threads in ("1", "2"):
        copy = tmp_path / f"lib{threads}"
        shutil.copytree(lib.root, copy)
        env = {**os.environ, "OMP_NUM_THREADS": threads, "OPENBLAS_NUM_THREADS": threads}
        code = (
            "import sys; from assetkit.library import Library; from assetkit.poses.classify import fit_classes; "
            "L = Library(sys.argv[1]); L.lock().acquire(); fit_classes(L, components=5, seed=2)"
        )
        subprocess.run([sys.executable, "-c", code, str(copy)], check=True, env=env)
        folder = copy / "data" / "poses" / "classes"
        outs.append([(folder / f).read_bytes() for f in ("class.npy", "tpose_prob.npy", "model.npz")])
    assert outs[0] == outs[1]
