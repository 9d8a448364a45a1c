"""Hair library: strict asset.json, curve checks through pxr (with the messages a user sees),
ingest of good and bad assets per folder, the payload catalog, per-identity sampling."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from assetkit import usd
from assetkit.errors import BadCurves, BadSidecar
from assetkit.hair.catalog import read_catalog
from assetkit.hair.curves import make_strands, read_curves, write_curves_file
from assetkit.hair.sample import HairSampler
from assetkit.hair.sidecar import parse_sidecar
from assetkit.ingest import ingest
from assetkit.library import Library
from assetkit.recipes.scene import HairConfig

GOOD = {"gender_fit": "unisex", "melanin": 0.5, "redness": 0.2, "licence": "CC0"}


def strands(n: int = 50, seed: int = 0, scale: float = 1.0, **kw):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[:, 1] = np.abs(d[:, 1])
    pts, counts, widths = make_strands(np.array([0, 0.09, 0]) + 0.095 * d, d, 0.05, 0.01, rng, **kw)
    return pts * scale, counts, widths * scale


def write_asset(
    root: Path, kind: str, name: str, prims=None, sidecar: dict | str | None = None, file="hair.usda", **info
):
    folder = root / "hair" / kind / name
    folder.mkdir(parents=True, exist_ok=True)
    write_curves_file(folder / file, prims if prims is not None else {"Strands": strands()}, **info)
    meta = sidecar if sidecar is not None else {"kind": kind, "name": name, "length": "short", **GOOD}
    (folder / "asset.json").write_text(meta if isinstance(meta, str) else json.dumps(meta))
    return folder


def test_sidecar_is_strict_and_length_optional_for_brows():
    s = parse_sidecar({"kind": "eyebrows", "name": "a", **GOOD})
    assert (s.length, s.melanin) == ("", 0.5)
    with pytest.raises(BadSidecar) as exc:
        parse_sidecar({"kind": "scalp", "name": "a", "gender_fit": "any", "melanin": 2, "redness": 0.1, "colour": 1})
    msg = exc.value.message
    for part in (
        "unknown key 'colour'",
        "'gender_fit' must be one of",
        "'melanin' must be a number in [0, 1]",
        "missing key 'length'",
        "missing key 'licence'",
    ):
        assert part in msg
    with pytest.raises(BadSidecar, match="does not match the folder 'beard'"):
        parse_sidecar({"kind": "scalp", "name": "a", "length": "long", **GOOD}, "beard", "a")


def test_curve_checks(tmp_path):
    ok = tmp_path / "ok.usda"
    write_curves_file(ok, {"A": strands(30), "B": strands(20, seed=1)})
    hair = read_curves(ok)
    assert (hair.curves, hair.points) == (50, 300)
    assert 0.045 < hair.mean_length() < 0.07  # 5 cm strands, drooping a little, jittered
    cases = {
        "cm": ({"A": strands(scale=100.0)}, {}, "looks like centimetres"),
        "mpu": ({"A": strands()}, {"metersPerUnit": 0.01}, "metersPerUnit 0.01"),
        "nowidth": ({"A": (*strands()[:2], None)}, {}, "widths are missing"),
        "counts": ({"A": (strands()[0], strands()[1] + 1, strands()[2])}, {}, "curveVertexCounts sum to"),
        "nan": (
            {"A": (np.where(np.arange(900).reshape(300, 3) == 5, np.nan, strands()[0]), *strands()[1:])},
            {},
            "NaN",
        ),
        "far": ({"A": (strands()[0] + np.array([0, 0.5, 0]), *strands()[1:])}, {}, "outside the head region"),
        "empty": ({}, {}, "no BasisCurves prim"),
    }
    for name, (prims, info, text) in cases.items():
        path = tmp_path / f"{name}.usda"
        write_curves_file(path, prims, **info)
        with pytest.raises(BadCurves, match=text):
            read_curves(path)


def test_ingest_per_asset_messages_and_nothing_lost(tmp_path):
    src = tmp_path / "src"
    write_asset(src, "scalp", "crop", file="hair.usdc")
    write_asset(src, "eyebrows", "thin", sidecar={"kind": "eyebrows", "name": "thin", **GOOD})
    write_asset(src, "beard", "cm", prims={"A": strands(scale=100.0)})
    write_asset(src, "eyelashes", "badjson", sidecar="{not json")
    broken = write_asset(src, "scalp", "broken")
    (broken / "hair.usda").write_text("#usda 1.0\ndef BasisCurves (\n")
    (src / "hair" / "wigs").mkdir()
    lib = Library(tmp_path / "lib")
    report = ingest(lib, [src])
    by = {o.asset_id or Path(o.path).name: o for o in report.outcomes}
    assert by["scalp/crop"].status == "ingested" and by["eyebrows/thin"].status == "ingested"
    assert "centimetres" in by["beard/cm"].message
    assert "not valid JSON" in by["eyelashes/badjson"].message
    assert by["scalp/broken"].status == "rejected" and "parse" in by["scalp/broken"].message
    assert by["wigs"].status == "rejected" and "unknown hair kind" in by["wigs"].message
    cat = read_catalog(lib)
    assert sorted(cat.entries) == ["eyebrows/thin", "scalp/crop"]
    e = cat.entries["scalp/crop"]
    assert e.stats["curves"] == 50 and (lib.root / e.payload).is_file()
    assert ingest(lib, [src]).counts["unchanged"] == 2


def test_catalog_payloads_parent_joint_and_validation(tmp_path):
    from pxr import Usd, UsdGeom

    write_asset(tmp_path / "src", "scalp", "crop")
    lib = Library(tmp_path / "lib")
    ingest(lib, [tmp_path / "src"])
    stage = Usd.Stage.Open(str(lib.root_layer))
    prim = stage.GetPrimAtPath("/Library/Hair/Scalp/crop")
    assert prim.GetAttribute("assetkit:parentJoint").Get() == "head"
    curves = [p for p in Usd.PrimRange(prim) if p.IsA(UsdGeom.BasisCurves)]
    assert len(curves) == 1 and len(curves[0].GetAttribute("curveVertexCounts").Get()) == 50
    for layer in (lib.catalog("hair"), lib.root / read_catalog(lib).entries["scalp/crop"].payload):
        assert [f for f in usd.validate_usd(layer) if f.severity in ("error", "warning")] == []


def _sampler(**cfg) -> HairSampler:
    def ids(*names):
        return np.array(names, dtype=object)

    return HairSampler(
        ids={
            "scalp": ids("scalp/m", "scalp/f", "scalp/u"),
            "eyebrows": ids("eyebrows/u"),
            "eyelashes": ids("eyelashes/u"),
            "beard": ids("beard/m"),
        },
        fits={
            "scalp": ids("male", "female", "unisex"),
            "eyebrows": ids("unisex"),
            "eyelashes": ids("unisex"),
            "beard": ids("male"),
        },
        colour={
            "scalp": np.array([[0.9, 0.1], [0.2, 0.8], [0.5, 0.5]]),
            "eyebrows": np.array([[0.5, 0.5]]),
            "eyelashes": np.array([[0.9, 0.1]]),
            "beard": np.array([[0.5, 0.5]]),
        },
        prims={},
        config=HairConfig(**cfg),
    )


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_sampling_respects_gender_fit_and_always_gives_brows(seed):
    rng = np.random.default_rng(seed)
    genders = rng.choice(np.array(["male", "female", "neutral"], dtype=object), 300)
    d = _sampler(scalp_none=0.0).draw(genders, rng.random((300, 16)))
    scalp = d["scalp"]
    assert (scalp[genders == "male"] != 1).all() and (scalp[genders == "female"] != 0).all()
    assert (scalp[genders == "neutral"] == 2).all()  # unisex only
    assert (d["eyebrows"] == 0).all() and (d["eyelashes"] == 0).all()
    assert (d["beard"][genders != "male"] == -1).all()  # beards for male identities only by default
    assert ((d["melanin"] >= 0) & (d["melanin"] <= 1)).all()


def test_colour_follows_the_scalp_asset_and_probabilities_hold():
    rng = np.random.default_rng(1)
    n = 20000
    genders = np.array(["male"] * n, dtype=object)
    d = _sampler(colour_sd=0.0, part_jitter=0.0, beard_male=0.3, scalp_none=0.2).draw(genders, rng.random((n, 16)))
    ref = np.array([[0.9, 0.1], [0.2, 0.8], [0.5, 0.5]])
    has = d["scalp"] >= 0
    assert np.allclose(d["melanin"][has], ref[d["scalp"][has], 0])
    assert np.allclose(d["part_melanin"], d["melanin"][:, None])  # no jitter: every part shares the colour
    assert abs((~has).mean() - 0.2) < 0.015 and abs((d["beard"] >= 0).mean() - 0.3) < 0.015
    j = _sampler(colour_sd=0.0, part_jitter=0.03).draw(genders, rng.random((n, 16)))
    assert 0.02 < np.std(j["part_melanin"] - j["melanin"][:, None]) < 0.04
