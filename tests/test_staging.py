"""The staging area of cluster ingests (assetkit.staging): folders below it, never it."""

from __future__ import annotations

import pytest

from assetkit.library import Library
from assetkit.staging import staged_parent, staging_area


def test_staged_parent_creates_below_the_area_but_never_the_area(tmp_path):
    lib = Library(tmp_path / "lib")
    with staging_area(lib) as staging:
        folder = staged_parent(staging, "data/textures/face/f1/albedo-0123.png")
        assert folder == staging / "data/textures/face/f1" and folder.is_dir()
        assert staged_parent(staging, "data/textures/face/f1/normal.png") == folder  # exists: fine
    assert not staging.exists()
    # a worker still running after the committer removed the area must not recreate it
    with pytest.raises(FileNotFoundError):
        staged_parent(staging, "data/textures/face/f2/albedo.png")
    assert not staging.exists()
