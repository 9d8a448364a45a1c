"""Strict ``asset.json`` validation: every key's type and range, unknown keys, category and
folder agreement, kind-specific keys, reading errors, and the extensible category list."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from assetkit.clothing import categories as C
from assetkit.clothing.sidecar import IDENTITY, Sidecar, parse_sidecar, read_sidecar
from assetkit.errors import BadSidecar
from tests.clothing_fixtures import accessory_sidecar, garment_sidecar


def problems(data, *folder) -> str:
    with pytest.raises(BadSidecar) as exc:
        parse_sidecar(data, *folder)
    return exc.value.message


def test_valid_garment_with_defaults():
    d = garment_sidecar()
    del d["tags"], d["gender_fit"]
    s = parse_sidecar(d, "top", "shirt")
    assert (s.asset_id, s.kind, s.tags, s.gender_fit, s.layer) == ("top/shirt", "garment", (), "unisex", 1)
    assert s.displacement_scale == 0.01 and s.normal_convention == "opengl" and s.side == "" and not s.one_piece
    assert s.attach == IDENTITY


def test_valid_accessory_with_attach():
    m = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0.0, 0.17, 0.02, 1]]
    s = parse_sidecar(accessory_sidecar(attach=m), "headwear", "cap")
    assert s.kind == "accessory" and s.attach[3] == (0.0, 0.17, 0.02, 1.0)


def test_unknown_key_is_rejected_and_allowed_keys_listed():
    msg = problems(garment_sidecar(colour="red"))
    assert "unknown key 'colour'" in msg and "allowed keys:" in msg and "displacement_scale" in msg


def test_every_problem_reported_at_once():
    msg = problems(
        garment_sidecar(
            layer="1",
            displacement_scale=True,
            tags=[1],
            gender_fit="kids",
            normal_convention="vulkan",
            displacement_midlevel=1.5,
        )
    )
    for key in (
        "'layer' must be an integer",
        "'displacement_scale' must be",
        "'tags' must be an array of strings",
        "'gender_fit' must be one of male, female, unisex",
        "'normal_convention' must be one of opengl",
        "'displacement_midlevel' must be a number in [0, 1]",
    ):
        assert key in msg, key


@pytest.mark.parametrize(
    "key", ["name", "licence", "displacement_scale", "displacement_midlevel", "normal_convention", "layer"]
)
def test_missing_required_key(key):
    d = garment_sidecar()
    del d[key]
    assert f"missing key {key!r}" in problems(d)


def test_centimetre_displacement_scale_hint():
    assert "is it in centimetres?" in problems(garment_sidecar(displacement_scale=2.0))


def test_non_finite_number_rejected():
    assert "'displacement_scale' must be" in problems(garment_sidecar(displacement_scale=float("nan")))


def test_unknown_category_lists_valid_ones():
    msg = problems(garment_sidecar(category="scarf"))
    assert "unknown category 'scarf'" in msg and "top, bottom, gloves" in msg


def test_category_and_name_must_match_the_folder():
    msg = problems(garment_sidecar("top", "shirt"), "bottom", "jeans")
    assert "category 'top' does not match the folder 'bottom'" in msg and "name 'shirt' does not match" in msg


def test_side_rules():
    assert "missing key 'side'" in problems(garment_sidecar("ring", "r", side=None))
    assert "'side' must be one of left, right, both" in problems(garment_sidecar("ring", "r", side="middle"))
    assert "key 'side' applies only to gloves, watch, bracelet, ring" in problems(garment_sidecar(side="left"))
    assert parse_sidecar(garment_sidecar("watch", "w", side="left")).side == "left"


def test_one_piece_only_on_tops():
    assert parse_sidecar(garment_sidecar(one_piece=True)).one_piece
    assert "applies only to category 'top'" in problems(garment_sidecar("bottom", "b", one_piece=True))
    assert "'one_piece' must be true or false" in problems(garment_sidecar(one_piece="yes"))


def test_kind_specific_keys():
    msg = problems(accessory_sidecar(displacement_scale=0.01, layer=2))
    assert "'displacement_scale' applies only to garments" in msg and "'layer' applies only to garments" in msg
    assert "'attach' applies only to mesh accessories" in problems(garment_sidecar(attach=IDENTITY))


@pytest.mark.parametrize(
    "attach",
    [
        [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
        [[1, 0, 0, 0.5], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
        "identity",
        [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, "x", 1]],
    ],
)
def test_bad_attach(attach):
    assert "'attach' must be a 4x4 array" in problems(accessory_sidecar(attach=attach))


def test_not_an_object():
    assert "must hold a JSON object, got array" in problems([1, 2])


@pytest.mark.parametrize(
    "content, expect",
    [
        ("{not json", "not valid JSON"),
        ('{"layer": NaN}', "not valid JSON"),
        (b"\xff\xfe{}", "not UTF-8"),
    ],
)
def test_read_sidecar_errors_name_the_file(tmp_path, content, expect):
    path = tmp_path / "asset.json"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(BadSidecar) as exc:
        read_sidecar(path)
    assert expect in exc.value.message and exc.value.path == str(path)


def test_read_sidecar_missing_and_bad_content(tmp_path):
    with pytest.raises(BadSidecar, match="missing"):
        read_sidecar(tmp_path / "asset.json")
    (tmp_path / "asset.json").write_text(json.dumps(garment_sidecar(extra=1)))
    with pytest.raises(BadSidecar) as exc:
        read_sidecar(tmp_path / "asset.json", "top", "shirt")
    assert "unknown key 'extra'" in str(exc.value) and str(tmp_path) in str(exc.value)


def test_category_list_is_extensible(monkeypatch):
    monkeypatch.setattr(C, "CATEGORIES", [*C.CATEGORIES, C.Category("scarf", C.GARMENT)])
    s = parse_sidecar(garment_sidecar("scarf", "wool"), "scarf", "wool")
    assert s.kind == "garment" and "scarf" in C.category_names(C.GARMENT)


names = st.text(alphabet="abcdefghij_0123456789", min_size=1, max_size=12)


@st.composite
def sidecars(draw):
    cat = draw(st.sampled_from(C.category_names()))
    spec = C.category(cat)
    d = {
        "category": cat,
        "name": draw(names),
        "licence": draw(names),
        "tags": draw(st.lists(names, max_size=3)),
        "gender_fit": draw(st.sampled_from(C.GENDER_FITS)),
    }
    if spec.kind == C.GARMENT:
        d.update(
            displacement_scale=draw(st.floats(1e-4, 0.2)),
            displacement_midlevel=draw(st.floats(0, 1)),
            normal_convention=draw(st.sampled_from(["opengl", "directx"])),
            layer=draw(st.integers(-100, 100)),
        )
        if spec.sided:
            d["side"] = draw(st.sampled_from(C.SIDES))
        if cat == "top":
            d["one_piece"] = draw(st.booleans())
    elif draw(st.booleans()):
        t = draw(st.lists(st.floats(-1, 1), min_size=3, max_size=3))
        d["attach"] = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [*t, 1]]
    return d


@settings(max_examples=60, deadline=None)
@given(sidecars())
def test_round_trip_through_catalog_json(d):
    s = parse_sidecar(d, d["category"], d["name"])
    back = Sidecar.from_dict(json.loads(json.dumps(s.to_dict(), sort_keys=True)))
    assert back == s
    # the stored form, minus the derived "kind" and defaulted keys, validates again to the same value
    stored = {k: v for k, v in s.to_dict().items() if k in d}
    assert parse_sidecar(stored) == s
