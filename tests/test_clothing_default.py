"""The embedded default library's clothing part: every category present, everything ingests
without a warning, the catalog validates with zero findings, and the sources are byte-stable."""

from __future__ import annotations

import numpy as np
import pytest

from assetkit.clothing.catalog import read_catalog
from assetkit.clothing.categories import category_names
from assetkit.clothing.outfits import OutfitSampler
from assetkit.default_library import clothing as part
from assetkit.hashing import sha256_file
from assetkit.ingest import IngestOptions, ingest
from assetkit.library import Library
from assetkit.usd import validate_usd


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    base = tmp_path_factory.mktemp("default-clothing")
    roots = part.make_sources(base / "sources", seed=123)
    lib = Library(base / "lib")
    report = ingest(lib, roots, IngestOptions())
    return lib, roots[0], report


def test_everything_ingests_without_warnings(built):
    lib, _, report = built
    assert report.ok and report.counts == {"ingested": len(part.GARMENTS) + len(part.ACCESSORIES)}
    cat = read_catalog(lib)
    assert {e.category for e in cat.entries.values()} == set(category_names())
    assert [e.asset_id for e in cat.sorted_entries() if e.warnings] == []
    assert sum(e.sidecar.one_piece for e in cat.entries.values()) == 2
    for e in cat.sorted_entries("accessory"):
        assert 0.05 < e.mesh_stats["size_m"] < 0.3, e.asset_id


def test_catalog_and_payloads_validate_clean(built):
    lib, _, _ = built
    assert validate_usd(lib.catalog("clothing")) == []
    for e in read_catalog(lib).sorted_entries("accessory"):
        assert validate_usd(lib.root / e.payload) == [], e.asset_id


def test_tunic_only_with_the_layered_skirt(built):
    lib, _, _ = built
    s = OutfitSampler.from_library(lib)
    idx = s.sample_indices(5000, np.random.default_rng(0))
    names = np.append(s.ids, None).astype(object)
    tunic = names[idx["top"]] == "top/tunic"
    assert tunic.sum() > 100 and set(names[idx["bottom"][tunic]]) == {"bottom/skirt_boots"}
    male = s.sample_indices(2000, np.random.default_rng(0), "male")
    assert "top/tunic" not in set(names[male["top"]])  # no male-fit bottom is layered over it


def test_sources_are_byte_stable(built, tmp_path):
    _, root, _ = built
    again = part.make_sources(tmp_path, seed=123)[0]
    files = sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(again) for p in again.rglob("*") if p.is_file())
    assert all(sha256_file(root / f) == sha256_file(again / f) for f in files)


def test_cap_is_worn_crown_up_visor_forward(built):
    # in the head joint's frame (Y up, +Z forward) after the sidecar's attach transform: the
    # crown rises from the brim to an apex over the head, nothing hangs below the brim, and the
    # visor sticks out in front (an upside-down cap has its dome below the brim, in the head)
    import json

    _, root, _ = built
    folder = root / "headwear" / "baseball_cap"
    attach = np.array(json.loads((folder / "asset.json").read_text())["attach"])
    lines = (folder / "mesh.obj").read_text().splitlines()
    v = np.array([[float(x) for x in ln.split()[1:4]] for ln in lines if ln.startswith("v ")])
    head = np.c_[v, np.ones(len(v))] @ attach  # row vectors; the translation is the last row
    brim_y = attach[3, 1]
    assert head[:, 1].min() >= brim_y - 1e-6
    apex = head[np.argmax(head[:, 1])]
    assert apex[1] - brim_y > 0.05 and np.hypot(apex[0], apex[2] - attach[3, 2]) < 0.01
    at_brim = head[np.abs(head[:, 1] - brim_y) < 1e-6]
    forward = at_brim[:, 2] - attach[3, 2]
    assert forward.max() > 0.14 and forward.min() > -0.1  # a visor in front, no brim behind
