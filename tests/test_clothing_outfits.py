"""Outfit sampling: every rule checked over many rows, rates, gender fit, conflicts,
determinism (same seed, same bytes; longer samples extend shorter ones), configs, errors and
the ``sample-clothing`` CLI. Most tests use an in-memory catalog, so they touch no file."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from assetkit.cli import app
from assetkit.clothing.catalog import ClothingCatalog, ClothingEntry
from assetkit.clothing.outfits import (
    DEFAULT_PROBABILITIES,
    SLOTS,
    OutfitConfig,
    OutfitSampler,
    gender_codes,
    write_outfit_table,
)
from assetkit.clothing.sidecar import parse_sidecar
from assetkit.errors import BadArgument, EmptyLibrary, UnknownGender
from assetkit.ingest import IngestOptions, ingest
from assetkit.library import Library
from assetkit.tables import read_metadata
from tests.clothing_fixtures import accessory_sidecar, garment_sidecar, good_root

# Coverage regions on the 64x64 grid: (rows, cols)
R = {
    "torso": (slice(0, 20), slice(0, 30)),
    "pelvis": (slice(20, 30), slice(0, 30)),
    "legs": (slice(30, 60), slice(0, 30)),
    "hand_l": (slice(0, 10), slice(40, 50)),
    "hand_r": (slice(10, 20), slice(40, 50)),
    "wrist_l": (slice(0, 10), slice(52, 56)),
    "wrist_r": (slice(10, 20), slice(52, 56)),
    "finger_l": (slice(0, 10), slice(58, 62)),
    "finger_r": (slice(10, 20), slice(58, 62)),
}
SIDE_REGIONS = {"gloves": ("hand", "finger"), "watch": ("wrist",), "bracelet": ("wrist",), "ring": ("finger",)}
LAYERS = {"gloves": 2, "watch": 3, "bracelet": 4, "ring": 3}

GARMENTS = [  # (category, name, regions, layer, gender_fit, extra)
    ("top", "plain", ["torso"], 1, "unisex", {}),
    ("top", "blouse", ["torso"], 1, "female", {}),
    ("top", "tucked", ["torso", "pelvis"], 1, "unisex", {}),  # conflicts with trousers, not the skirt
    ("top", "dress", ["torso", "pelvis", "legs"], 1, "female", {"one_piece": True}),
    ("top", "overall", ["torso", "pelvis", "legs"], 1, "male", {"one_piece": True}),
    ("bottom", "trousers", ["pelvis", "legs"], 1, "unisex", {}),
    ("bottom", "skirt", ["pelvis", "legs"], 2, "female", {}),
    ("bottom", "shorts", ["pelvis", "legs"], 1, "male", {}),
]
for cat in ("gloves", "watch", "bracelet", "ring"):
    for side in ("left", "right", "both"):
        regions = [f"{r}_{s}" for r in SIDE_REGIONS[cat] for s in (("l", "r") if side == "both" else (side[0],))]
        GARMENTS.append((cat, side, regions, LAYERS[cat], "unisex", {"side": side}))
ACCESSORIES = [
    ("headwear", "cap", "unisex"),
    ("headwear", "bonnet", "female"),
    ("facewear", "mask", "unisex"),
    ("facewear", "patch", "male"),
    ("glasses", "round", "unisex"),
]


def mem_catalog(garments=GARMENTS, accessories=ACCESSORIES):
    entries, covs = {}, {}
    for cat, name, regions, layer, fit, extra in garments:
        s = parse_sidecar(
            garment_sidecar(
                cat,
                name,
                layer=layer,
                gender_fit=fit,
                side=extra.get("side"),
                **{k: v for k, v in extra.items() if k != "side"},
            )
        )
        entries[s.asset_id] = ClothingEntry(s.asset_id, s, "sha256:x", "")
        mask = np.zeros((64, 64), np.uint8)
        for r in regions:
            mask[R[r]] = 255
        covs[s.asset_id] = mask
    for cat, name, fit in accessories:
        s = parse_sidecar(accessory_sidecar(cat, name, gender_fit=fit))
        entries[s.asset_id] = ClothingEntry(s.asset_id, s, "sha256:x", "")
    return ClothingCatalog(entries), covs


@pytest.fixture(scope="module")
def sampler():
    return OutfitSampler(*mem_catalog())


@pytest.fixture(scope="module")
def many(sampler):
    n = 20_000
    genders = np.random.default_rng(7).choice(np.array(["male", "female", "neutral", None], dtype=object), n)
    cfg = OutfitConfig().with_overrides({"gloves": 0.4, "ring": 0.6, "bracelet": 0.6, "watch": 0.6, "facewear": 0.5})
    s = OutfitSampler(*mem_catalog(), cfg)
    idx = s.sample_indices(n, np.random.default_rng(1), genders)
    return s, idx, genders


def ids(s, col):
    return np.append(s.ids, None).astype(object)[col]


def test_exactly_one_base(many):
    s, idx, _ = many
    two = (idx["top"] >= 0) & (idx["bottom"] >= 0) & (idx["one_piece"] < 0)
    one = (idx["one_piece"] >= 0) & (idx["top"] < 0) & (idx["bottom"] < 0)
    assert (two ^ one).all()
    assert s.one_piece[idx["one_piece"][one]].all() and not s.one_piece[idx["top"][two]].any()


def test_slot_categories(many):
    s, idx, _ = many
    for slot in SLOTS:
        worn = idx[slot][idx[slot] >= 0]
        want = {"one_piece": "top"}.get(slot, slot.rsplit("_", 1)[0] if slot.endswith(("_left", "_right")) else slot)
        assert set(s.category[worn]) <= {want}, slot


def test_sided_assets_fill_their_sides(many):
    s, idx, _ = many
    for cat in ("gloves", "watch", "bracelet", "ring"):
        left, right = idx[f"{cat}_left"], idx[f"{cat}_right"]
        both = (left >= 0) & (left == right)
        assert (s.side[left[both]] == 3).all()
        only_l = (left >= 0) & (right < 0)
        only_r = (right >= 0) & (left < 0)
        assert (s.side[left[only_l]] == 1).all() and (s.side[right[only_r]] == 2).all()
        assert not ((left >= 0) & (right >= 0) & (left != right)).any()  # one asset per category


def test_no_ring_or_bracelet_on_a_gloved_hand(many):
    _, idx, _ = many
    for side in ("left", "right"):
        gloved = idx[f"gloves_{side}"] >= 0
        assert gloved.sum() > 500  # the rule is exercised
        assert (idx[f"ring_{side}"][gloved] < 0).all() and (idx[f"bracelet_{side}"][gloved] < 0).all()
    bare = idx["gloves_left"] < 0
    assert (idx["ring_left"][bare] >= 0).mean() > 0.3  # bare hands do get rings


def test_no_coverage_conflicts(many):
    s, idx, _ = many
    worn = np.stack([idx[k] for k in SLOTS if k not in ("headwear", "facewear", "glasses")], axis=1)
    a, b = worn[:, :, None], worn[:, None, :]
    valid = (a >= 0) & (b >= 0)
    assert not s.conflict[np.maximum(a, 0), np.maximum(b, 0)][valid].any()
    tucked = s.ids.tolist().index("top/tucked")
    rows = idx["top"] == tucked
    assert rows.sum() > 100 and set(ids(s, idx["bottom"][rows])) == {"bottom/skirt"}


def test_gender_fit(many):
    s, idx, genders = many
    fits = np.array([e.sidecar.gender_fit for e in mem_catalog()[0].sorted_entries()], dtype=object)
    assert len(fits) == len(s.ids)
    for g, allowed in (("male", {"male", "unisex"}), ("female", {"female", "unisex"}), ("neutral", {"unisex"})):
        rows = genders == g
        for slot in SLOTS:
            worn = idx[slot][rows]
            assert set(fits[worn[worn >= 0]]) <= allowed, (g, slot)
    unknown = genders == None  # noqa: E711  (object array)
    assert {"male", "female"} <= set(fits[idx["one_piece"][unknown & (idx["one_piece"] >= 0)]])


def test_optional_rate_matches_probability(sampler):
    n, p = 20_000, DEFAULT_PROBABILITIES["glasses"]
    idx = sampler.sample_indices(n, np.random.default_rng(3))
    rate = (idx["glasses"] >= 0).mean()
    assert abs(rate - p) < 4 * np.sqrt(p * (1 - p) / n)
    op = (idx["one_piece"] >= 0).mean()
    p1 = DEFAULT_PROBABILITIES["one_piece"]
    assert abs(op - p1) < 4 * np.sqrt(p1 * (1 - p1) / n)


def test_probability_zero_and_one():
    cat, covs = mem_catalog()
    zero = OutfitSampler(cat, covs, OutfitConfig({k: 0.0 for k in DEFAULT_PROBABILITIES}))
    idx = zero.sample_indices(2000, np.random.default_rng(0))
    assert all((idx[s] < 0).all() for s in SLOTS if s not in ("top", "bottom"))
    one = OutfitSampler(cat, covs, OutfitConfig({**DEFAULT_PROBABILITIES, "glasses": 1.0, "headwear": 1.0}))
    idx = one.sample_indices(2000, np.random.default_rng(0), "neutral")
    assert (idx["glasses"] >= 0).all() and set(ids(one, idx["headwear"])) == {"headwear/cap"}


def test_uniform_choice_among_allowed():
    cat, covs = mem_catalog()
    s = OutfitSampler(cat, covs, OutfitConfig({**DEFAULT_PROBABILITIES, "one_piece": 0.0}))
    idx = s.sample_indices(30_000, np.random.default_rng(5), "male")
    tops = ids(s, idx["top"])
    # blouse is female-fit; tucked conflicts with both bottoms a man may wear (trousers and
    # shorts, layer 1 over the pelvis), so it is never drawn: every male top is plain
    assert set(tops) == {"top/plain"}
    bottoms = ids(s, idx["bottom"])  # plain fits both: uniform
    assert set(bottoms) == {"bottom/trousers", "bottom/shorts"}
    assert abs(np.mean(bottoms == "bottom/trousers") - 0.5) < 4 * np.sqrt(0.25 / 30_000)


def test_same_seed_same_table_different_seed_differs(sampler):
    a = sampler.sample(500, np.random.default_rng(11), "female")
    b = sampler.sample(500, np.random.default_rng(11), "female")
    c = sampler.sample(500, np.random.default_rng(12), "female")
    assert a.equals(b) and not a.equals(c)
    assert a.schema.names == ["outfit", "gender", *SLOTS] and set(a.column("gender").to_pylist()) == {"female"}


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 60), st.integers(0, 60), st.integers(0, 2**32 - 1))
def test_longer_sample_extends_shorter(n1, extra, seed):
    s = OutfitSampler(*mem_catalog())
    a = s.sample_indices(n1, np.random.default_rng(seed))
    b = s.sample_indices(n1 + extra, np.random.default_rng(seed))
    for slot in SLOTS:
        np.testing.assert_array_equal(a[slot], b[slot][:n1])


def test_chunking_does_not_change_results(monkeypatch):
    import assetkit.clothing.outfits as O

    s = OutfitSampler(*mem_catalog())
    whole = s.sample_indices(1000, np.random.default_rng(2))
    monkeypatch.setattr(O, "CHUNK", 37)
    chunked = s.sample_indices(1000, np.random.default_rng(2))
    for slot in SLOTS:
        np.testing.assert_array_equal(whole[slot], chunked[slot])


def test_no_fitting_garments_for_a_gender():
    only_female = [g for g in GARMENTS if g[4] == "female"]
    s = OutfitSampler(*mem_catalog(only_female, []))
    with pytest.raises(EmptyLibrary, match="gender 'male'"):
        s.sample_indices(5, np.random.default_rng(0), "male")
    assert (s.sample_indices(5, np.random.default_rng(0), "female")["top"] >= -1).all()


def test_empty_catalog_and_zero_rows():
    s = OutfitSampler(ClothingCatalog(), {})
    with pytest.raises(EmptyLibrary):
        s.sample_indices(3, np.random.default_rng(0))
    full = OutfitSampler(*mem_catalog())
    assert full.sample(0, np.random.default_rng(0)).num_rows == 0


def test_bad_arguments(sampler):
    with pytest.raises(BadArgument, match="one entry per outfit"):
        sampler.sample_indices(3, np.random.default_rng(0), ["male", "female"])
    with pytest.raises(UnknownGender, match="'robot'"):
        sampler.sample_indices(2, np.random.default_rng(0), ["male", "robot"])
    with pytest.raises(BadArgument):
        sampler.sample_indices(-1, np.random.default_rng(0))
    np.testing.assert_array_equal(gender_codes(["male", None, "", "neutral", "female"], 5), [0, 3, 3, 2, 1])


# --- config --------------------------------------------------------------------------------
def test_config_files(tmp_path):
    (tmp_path / "c.json").write_text(json.dumps({"probabilities": {"gloves": 0.5}}))
    (tmp_path / "c.toml").write_text("[probabilities]\nring = 0.0\nglasses = 1\n")
    assert OutfitConfig.from_file(tmp_path / "c.json").probabilities["gloves"] == 0.5
    t = OutfitConfig.from_file(tmp_path / "c.toml").probabilities
    assert (t["ring"], t["glasses"], t["watch"]) == (0.0, 1.0, DEFAULT_PROBABILITIES["watch"])


@pytest.mark.parametrize(
    "content, expect",
    [
        ('{"probabilities": {"scarf": 0.1}}', "unknown outfit probability 'scarf'"),
        ('{"probabilities": {"ring": 1.5}}', "must be a number in [0, 1]"),
        ('{"probabilities": {"ring": true}}', "must be a number in [0, 1]"),
        ('{"probability": {}}', "unknown key(s) ['probability']"),
        ('{"probabilities": [1]}', "must be an object"),
        ("[1]", "unknown key(s)"),
        ("{nope", "does not parse"),
    ],
)
def test_bad_config(tmp_path, content, expect):
    (tmp_path / "c.json").write_text(content)
    with pytest.raises(BadArgument) as exc:
        OutfitConfig.from_file(tmp_path / "c.json")
    assert expect in exc.value.message and exc.value.path == str(tmp_path / "c.json")


def test_missing_config_file(tmp_path):
    with pytest.raises(BadArgument, match="cannot be read"):
        OutfitConfig.from_file(tmp_path / "none.json")


# --- on-disk library, table and CLI -----------------------------------------------------------
@pytest.fixture(scope="module")
def disk_lib(tmp_path_factory):
    base = tmp_path_factory.mktemp("outfits")
    lib = Library(base / "lib")
    assert ingest(lib, [good_root(base / "src")], IngestOptions()).ok
    return lib


def run(args):
    return CliRunner().invoke(app, [str(a) for a in args])


def test_table_provenance_and_byte_stability(disk_lib, tmp_path):
    r1 = write_outfit_table(disk_lib, 300, 9, tmp_path / "a.parquet", gender="male")
    r2 = write_outfit_table(disk_lib, 300, 9, tmp_path / "b.parquet", gender="male")
    assert (tmp_path / "a.parquet").read_bytes() == (tmp_path / "b.parquet").read_bytes()
    meta = read_metadata(tmp_path / "a.parquet")
    assert meta["table"] == "clothing" and meta["schema_version"] == 1 and meta["seed"] == 9
    assert meta["library_content_hash"] == disk_lib.content_hash()
    assert meta["parameters"]["n"] == 300 and meta["parameters"]["gender"] == "male"
    assert meta["slot_counts"] == r1.slot_counts == r2.slot_counts
    t = pq.read_table(tmp_path / "a.parquet")
    assert set(t.column("top").to_pylist()) == {"top/shirt"} and set(t.column("bottom").to_pylist()) == {"bottom/jeans"}
    # gloves/pair overlaps the shirt on the same layer: never worn with it
    assert t.column("gloves_left").null_count == 300


def test_cli_sample_clothing(disk_lib, tmp_path):
    cfg = tmp_path / "c.json"
    cfg.write_text(json.dumps({"probabilities": {"headwear": 1.0}}))
    out = tmp_path / "o.csv"
    result = run(
        [
            "sample-clothing",
            "-L",
            disk_lib.root,
            "--n",
            50,
            "--seed",
            4,
            "--out",
            out,
            "--config",
            cfg,
            "--prob",
            "headwear=0.0",
            "--json",
        ]
    )
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    assert payload["rows"] == 50 and payload["slot_counts"]["headwear"] == 0  # --prob wins over --config
    assert payload["metadata"]["parameters"]["probabilities"]["headwear"] == 0.0
    lines = out.read_text().splitlines()
    assert lines[0].split(",") == ["outfit", "gender", *SLOTS] and len(lines) == 51
    text = run(["sample-clothing", "-L", disk_lib.root, "--n", 20, "--out", tmp_path / "o.parquet"])
    assert text.exit_code == 0 and text.stdout.startswith(f"{tmp_path / 'o.parquet'}: 20 outfits")


@pytest.mark.parametrize(
    "args, expect",
    [
        (["--prob", "gloves"], "--prob expects NAME=P"),
        (["--prob", "gloves=x"], "--prob expects NAME=P"),
        (["--prob", "scarf=0.1"], "unknown outfit probability 'scarf'"),
        (["--gender", "robot"], "Invalid value for '--gender': Value error, 'robot' is not one of 'male'"),
        (["--n", "-3"], "--n must be >= 0"),
    ],
)
def test_cli_bad_arguments_exit_2(disk_lib, tmp_path, args, expect):
    result = run(["sample-clothing", "-L", disk_lib.root, "--out", tmp_path / "o.parquet", *args])
    assert result.exit_code == 2 and result.stdout == ""
    # Values outside a choice are usage errors (click's "Error: Invalid value"), the others assetkit's.
    assert result.stderr.startswith(("error: ", "Usage: ")) and expect in result.stderr
    assert not (tmp_path / "o.parquet").exists()


def test_one_outfit_per_identity(disk_lib, tmp_path):
    import pyarrow as pa

    ident = tmp_path / "identities.parquet"
    pq.write_table(pa.table({"identity": [0, 1, 2, 3], "gender": ["male", "female", "neutral", "female"]}), ident)
    r = write_outfit_table(disk_lib, None, 1, tmp_path / "o.parquet", identities=ident)
    assert r.rows == 4 and r.metadata["parameters"]["identities_sha256"].startswith("sha256:")
    t = pq.read_table(tmp_path / "o.parquet")
    assert t.column("gender").to_pylist() == ["male", "female", "neutral", "female"]
    (tmp_path / "ids.csv").write_text("identity,gender\n0,male\n1,\n")
    cli = run(
        [
            "sample-clothing",
            "-L",
            disk_lib.root,
            "--identities",
            tmp_path / "ids.csv",
            "--out",
            tmp_path / "c.parquet",
            "--json",
        ]
    )
    assert cli.exit_code == 0, cli.output
    assert json.loads(cli.stdout)["rows"] == 2
    assert pq.read_table(tmp_path / "c.parquet").column("gender").to_pylist() == ["male", None]


@pytest.mark.parametrize(
    "setup, args, expect",
    [
        ("nogender", [], "no 'gender' column"),
        ("missing", [], "identity table does not exist"),
        ("ok", ["--n", "7"], "--n 7 differs from the 2 rows"),
        ("ok", ["--gender", "male"], "not both"),
    ],
)
def test_identity_table_errors(disk_lib, tmp_path, setup, args, expect):
    import pyarrow as pa

    ident = tmp_path / "i.parquet"
    if setup == "nogender":
        pq.write_table(pa.table({"identity": [0]}), ident)
    elif setup == "ok":
        pq.write_table(pa.table({"gender": ["male", "female"]}), ident)
    result = run(
        ["sample-clothing", "-L", disk_lib.root, "--identities", ident, "--out", tmp_path / "o.parquet", *args]
    )
    assert result.exit_code == 2 and expect in result.stderr, result.stderr


def test_explicit_uniforms_match_the_generator_path(sampler):
    from assetkit.clothing.outfits import N_UNIFORMS

    u = np.random.default_rng(21).random((300, N_UNIFORMS))
    a = sampler.sample_indices(300, np.random.default_rng(21))
    b = sampler.sample_indices(300, None, uniforms=u)
    for slot in SLOTS:
        np.testing.assert_array_equal(a[slot], b[slot])
    # one row regenerated alone from its own uniforms gives the same outfit
    row = sampler.sample_indices(1, None, uniforms=u[17:18])
    assert all(row[s][0] == a[s][17] for s in SLOTS)
    with pytest.raises(BadArgument, match="shape"):
        sampler.sample_indices(3, None, uniforms=np.zeros((3, 2)))
    with pytest.raises(BadArgument, match=r"\[0, 1\)"):
        sampler.sample_indices(1, None, uniforms=np.full((1, N_UNIFORMS), 1.0))
