"""Shared fixtures. Everything a test reads is built here or inside the test, under tmp_path;
nothing outside the repo is read. The embedded default library is built once per session in
a private cache folder."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("COLOUR_SCIENCE__FILTER_USAGE_WARNINGS", "True")


def make_tree(root: Path, spec: dict) -> Path:
    """Create files under ``root`` from ``{relative path: bytes | str | dict-of-arrays | callable}``.

    A dict value is written with ``np.savez`` (an npz in the real key layout); a callable
    is called with the target path.
    """
    for rel, value in spec.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(value, bytes):
            path.write_bytes(value)
        elif isinstance(value, str):
            path.write_text(value)
        elif isinstance(value, dict):
            with open(path, "wb") as fh:
                np.savez(fh, **value)
        elif callable(value):
            value(path)
        else:
            raise TypeError(f"unsupported fixture value for {rel}: {type(value)}")
    return root


def smplh_npz(
    frames: int = 40, fps: float = 60.0, gender="male", hands: str = "varying", seed: int = 0, **overrides
) -> dict:
    """Keys of an AMASS SMPL+H ``*_poses.npz`` (``poses`` (F,156), ``trans``, ``betas`` (16,), ...)."""
    rng = np.random.default_rng(seed)
    poses = rng.normal(0, 0.2, (frames, 156))
    if hands == "constant":
        poses[:, 66:] = rng.normal(0, 0.2, 90)[None]
    elif hands == "zeros":
        poses[:, 66:] = 0.0
    d = {
        "poses": poses,
        "trans": rng.normal(0, 1, (frames, 3)),
        "betas": rng.normal(0, 1, 16),
        "gender": None if gender is None else np.array(gender),
        "mocap_framerate": np.array(fps),
        "dmpls": np.zeros((frames, 8)),
    }
    d.update(overrides)
    return {k: v for k, v in d.items() if v is not None}


def smplx_npz(
    frames: int = 30, fps: float = 120.0, gender="female", split: bool = True, seed: int = 1, **overrides
) -> dict:
    """Keys of an AMASS SMPL-X ``*_stageii.npz``."""
    rng = np.random.default_rng(seed)
    poses = rng.normal(0, 0.2, (frames, 165))
    d = {
        "gender": np.array(gender),
        "surface_model_type": np.array("smplx"),
        "mocap_frame_rate": np.array(fps),
        "mocap_time_length": np.array(frames / fps),
        "markers_latent": np.zeros((10, 3)),
        "latent_labels": np.array(["a"] * 10),
        "markers_latent_vids": np.zeros(10, dtype=np.int64),
        "trans": rng.normal(0, 1, (frames, 3)),
        "poses": poses,
        "betas": rng.normal(0, 1, 16),
        "num_betas": np.array(16),
    }
    if split:
        d.update(
            root_orient=poses[:, 0:3],
            pose_body=poses[:, 3:66],
            pose_jaw=poses[:, 66:69],
            pose_eye=poses[:, 69:75],
            pose_hand=poses[:, 75:165],
        )
    d.update(overrides)
    return {k: v for k, v in d.items() if v is not None}


@pytest.fixture(scope="session")
def default_cache(tmp_path_factory) -> Path:
    """A private cache folder for the embedded default library, shared by the session."""
    cache = tmp_path_factory.mktemp("assetkit-cache")
    os.environ["ASSETKIT_CACHE"] = str(cache)
    return cache


@pytest.fixture(scope="session")
def default_lib(default_cache):
    from assetkit.default_library import default_library

    return default_library()


@pytest.fixture(autouse=True)
def _no_library_env(monkeypatch):
    monkeypatch.delenv("ASSETKIT_LIBRARY", raising=False)


# --- headless Chromium for the browser tests (pytest-playwright's ``page`` fixture) -------------
CHROMIUM = "/usr/bin/chromium"  # Debian's package (.ci/run installs it); no Playwright browser download
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


@pytest.fixture(scope="session")
def browser_type_launch_args():
    """pytest-playwright's launch arguments: Debian's Chromium, headless, no sandbox (containers)."""
    if not Path(CHROMIUM).is_file():
        pytest.skip(f"Chromium is not installed at {CHROMIUM} (Debian: apt-get install chromium); .ci/run installs it")
    return {"executable_path": CHROMIUM, "args": CHROMIUM_ARGS, "headless": True}


try:
    import pytest_playwright  # noqa: F401  (the plugin provides ``page``)
except ImportError:  # without the plugin the browser tests skip, saying what to install

    @pytest.fixture
    def page():
        pytest.skip("pytest-playwright is not installed (pip install pytest-playwright); .ci/run installs it")
