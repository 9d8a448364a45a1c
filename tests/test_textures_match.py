"""Matching, filtered sampling, the sampling table, baking and the texture CLI commands."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from assetkit.errors import BadArgument, EmptyLibrary, LibraryError
from assetkit.ingest import ingest
from assetkit.library import Library
from assetkit.textures.index import load_index
from assetkit.textures.match import filtered_choice, gender_compatible, match_skin
from assetkit.textures.sample import sample_skin, write_samples
from tests.texture_fixtures import make_root, skin8, write_image

FACES = {
    "fm": ((200, 150, 120), "male"),
    "ff": ((198, 148, 118), "female"),
    "fn": ((120, 80, 60), "neutral"),
    "fu": ((60, 45, 35), None),
}
BODIES = {
    "bm": ((202, 151, 121), "male"),
    "bf": ((188, 140, 110), "female"),
    "bn": ((125, 82, 62), "neutral"),
    "bdark": ((40, 30, 25), "female"),
}


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    base = tmp_path_factory.mktemp("texmatch")
    root = make_root(base / "src", FACES, BODIES)
    lib = Library(base / "lib")
    assert ingest(lib, [root]).ok
    return lib


@pytest.fixture(scope="module")
def index(lib):
    return load_index(lib)


def test_gender_compatibility_table():
    f = np.array(["male", "female", "neutral", "unknown"])
    b = np.array(["male", "female", "neutral", "unknown"])
    expected = [[1, 0, 1, 1], [0, 1, 1, 1], [1, 1, 1, 1], [1, 1, 1, 1]]
    assert gender_compatible(f, b).astype(int).tolist() == expected


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 6), st.integers(1, 8), st.floats(0, 60), st.integers(0, 2**31))
def test_filtered_choice_invariants(n, m, bound, seed):
    rng = np.random.default_rng(seed)
    dist = rng.uniform(0, 50, (n, m))
    allowed = rng.random((n, m)) < 0.6
    choice, within, gmatch = filtered_choice(dist, allowed, bound, rng.random(n))
    for i in range(n):
        ok = allowed[i] if allowed[i].any() else np.ones(m, bool)
        assert gmatch[i] == allowed[i].any()
        assert ok[choice[i]]
        cand = ok & (dist[i] <= bound)
        assert within[i] == cand.any()
        if cand.any():
            assert dist[i, choice[i]] <= bound
        else:  # nearest allowed
            assert dist[i, choice[i]] == dist[i][ok].min()


def test_filtered_choice_is_uniform_among_candidates():
    n = 30_000
    dist = np.tile([1.0, 50.0, 2.0, 3.0, 9.0], (n, 1))
    allowed = np.tile([True, True, True, True, False], (n, 1))
    choice, within, _ = filtered_choice(dist, allowed, 5.0, np.random.default_rng(0).random(n))
    counts = np.bincount(choice, minlength=5) / n
    np.testing.assert_allclose(counts[[0, 2, 3]], 1 / 3, atol=0.015)
    assert counts[1] == 0 and counts[4] == 0 and within.all()


def test_match_skin_nearest_first_with_gender_flags(index):
    r = match_skin(index, "fm", max_delta=40)
    assert r.face_texture == "face/fm"
    assert [m.body_texture for m in r.matches] == ["body/bm", "body/bf"]  # bm is nearer
    assert r.matches[0].delta < r.matches[1].delta
    assert [m.gender_compatible for m in r.matches] == [True, False]
    none = match_skin(index, "face/fu", max_delta=1)
    assert none.matches == [] and none.nearest.body_texture == "body/bdark"


def test_match_skin_errors(index):
    with pytest.raises(LibraryError, match="no texture 'face/nope'"):
        match_skin(index, "nope")
    with pytest.raises(BadArgument, match="is a body texture"):
        match_skin(index, "body/bm")
    with pytest.raises(BadArgument, match="max-delta"):
        match_skin(index, "fm", max_delta=-1)
    with pytest.raises(BadArgument, match="expected one of"):
        match_skin(index, "fm", metric="euclid")


def test_sample_is_deterministic_and_coherent(index):
    a = sample_skin(index, 2000, rng=5, max_delta=40)
    b = sample_skin(index, 2000, rng=np.random.default_rng(5), max_delta=40)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert set(a["face_texture"]) == {f"face/{k}" for k in FACES}
    male = a["face_texture"] == "face/fm"
    assert set(a["body_texture"][male]) == {"body/bm"}  # bf is within 40 but the other gender
    female = a["face_texture"] == "face/ff"
    assert set(a["body_texture"][female]) == {"body/bf"}
    unknown = a["face_texture"] == "face/fu"
    assert set(a["body_texture"][unknown]) == {"body/bdark"}
    assert a["gender_match"].all()
    # The adjustment maps the body's Lab mean onto the face's.
    ix = {t: i for i, t in enumerate(index.ids)}
    fi = np.array([ix[t] for t in a["face_texture"]])
    bi = np.array([ix[t] for t in a["body_texture"]])
    np.testing.assert_allclose(
        a["adjust_scale"] * index.lab_mean[bi] + a["adjust_offset"], index.lab_mean[fi], atol=1e-9
    )
    assert (a["delta_c"][a["within_bound"]] <= 40).all()


def test_sample_flags_rows_outside_bound(index):
    s = sample_skin(index, 200, rng=1, max_delta=0.0)
    assert not s["within_bound"].any()
    assert (s["body_texture"][s["face_texture"] == "face/fn"] == "body/bn").all()  # the nearest


def test_sample_with_identity_genders_and_monk_strata(index):
    g = np.array(["female"] * 500 + ["male"] * 500 + ["neutral"] * 500)
    s = sample_skin(index, face_genders=g, rng=2)
    assert not np.isin(s["face_texture"][:500], ["face/fm"]).any()
    assert not np.isin(s["face_texture"][500:1000], ["face/ff"]).any()
    assert not np.isin(s["body_texture"][:500], ["body/bm"]).any()  # female identity, never a male body
    strat = sample_skin(index, 6000, rng=3, stratify="monk")
    monks = np.unique(index.monk[index.rows("face")])
    counts = np.array([(strat["face_monk"] == m).sum() for m in monks]) / 6000
    np.testing.assert_allclose(counts, 1 / monks.size, atol=0.03)
    positional = sample_skin(index, g, rng=2)  # genders in place of n
    np.testing.assert_array_equal(positional["face_texture"], s["face_texture"])
    with pytest.raises(BadArgument, match="stratification"):
        sample_skin(index, 5, rng=0, stratify="ita")
    with pytest.raises(BadArgument):
        sample_skin(index, 3, face_genders=np.array(["male"]), rng=0)


def test_sample_needs_faces_and_bodies(tmp_path):
    lib = Library(tmp_path / "lib")
    assert ingest(lib, [make_root(tmp_path / "src", {"f": ((200, 150, 120), None)}, {})]).ok
    with pytest.raises(EmptyLibrary, match="0 body"):
        sample_skin(lib, 3, rng=0)
    with pytest.raises(EmptyLibrary):
        load_index(Library(tmp_path / "nothing"))


def test_write_samples_byte_identical_with_metadata(lib, tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from assetkit.tables import read_metadata

    p1, p2 = tmp_path / "a.parquet", tmp_path / "b.parquet"
    write_samples(lib, p1, n=300, seed=9, max_delta=25)
    write_samples(lib, p2, n=300, seed=9, max_delta=25)
    assert p1.read_bytes() == p2.read_bytes()
    write_samples(lib, tmp_path / "c.parquet", n=300, seed=10, max_delta=25)
    assert (tmp_path / "c.parquet").read_bytes() != p1.read_bytes()
    meta = read_metadata(p1)
    assert meta["table"] == "texture_samples" and meta["seed"] == 9 and meta["schema_version"] == 2
    assert meta["parameters"]["max_delta"] == 25 and meta["library_content_hash"] == lib.content_hash()
    t = pq.read_table(p1)
    assert t.schema.field("adjust_scale").type == pa.list_(pa.float32(), 3)
    assert t.num_rows == 300 and set(t.column("face_albedo").to_pylist()) <= set(load_index(lib).files["albedo"])
    with pytest.raises(BadArgument):
        write_samples(lib, tmp_path / "d.parquet", n=0)


def _bake_lib(tmp_path, fmt):
    root = tmp_path / "src"
    rng = np.random.default_rng(4)
    face = np.clip(np.array([0.55, 0.32, 0.22]) * (1 + rng.normal(0, 0.08, (24, 24, 3))), 0.02, 0.95)
    body = np.clip(np.array([0.30, 0.20, 0.12]) * (1 + rng.normal(0, 0.04, (24, 24, 3))), 0.02, 0.95)
    if fmt == "png8":

        def enc(x):
            return np.rint(255 * np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055))

        write_image(root / "face" / "f_albedo.png", enc(face).astype(np.uint8))
        alpha = np.full((24, 24, 1), 255, np.uint8)
        alpha[:3] = 0  # transparent rows: excluded from the mask and kept as they are
        write_image(root / "body" / "b_albedo.png", np.concatenate([enc(body).astype(np.uint8), alpha], -1))
    else:
        write_image(root / "face" / "f_albedo.exr", face.astype(np.float32))
        write_image(root / "body" / "b_albedo.exr", body.astype(np.float16))
    lib = Library(tmp_path / "lib")
    assert ingest(lib, [root]).ok
    return lib


@pytest.mark.parametrize("fmt", ["png8", "exr"])
def test_bake_meets_target_and_keeps_format(tmp_path, fmt):
    from assetkit.textures import imageio
    from assetkit.textures.bake import bake_skin

    lib = _bake_lib(tmp_path, fmt)
    out = tmp_path / ("baked.png" if fmt == "png8" else "baked.exr")
    r = bake_skin(lib, "face/f", "b", out)
    assert r.delta_e2000_before > 5
    assert r.delta_e2000_after <= 1.0 and max(r.std_rel_error_after) <= 0.05 and r.meets_target
    src_info = imageio.read_info(lib.root / load_index(lib).files["albedo"][0], "albedo")
    info = imageio.read_info(out, "albedo")
    assert (info.width, info.height, info.channels, info.pixel_format) == (
        src_info.width,
        src_info.height,
        src_info.channels,
        src_info.pixel_format,
    )
    assert info.tagged_colour_space == src_info.tagged_colour_space
    if fmt == "png8":
        _, px = imageio.read_full(out, "albedo")
        assert (px[:3, :, 3] == 0).all() and (px[3:, :, 3] == 255).all()


def test_bake_errors(tmp_path):
    from assetkit.textures.bake import bake_skin

    lib = _bake_lib(tmp_path, "png8")
    with pytest.raises(BadArgument, match="expected a face texture"):
        bake_skin(lib, "body/b", "body/b", tmp_path / "x.png")
    with pytest.raises(BadArgument, match="no texture 'body/zz'"):
        bake_skin(lib, "f", "zz", tmp_path / "x.png")
    with pytest.raises(BadArgument, match="--out must end"):
        bake_skin(lib, "f", "b", tmp_path / "x.bmp")
    with pytest.raises(BadArgument, match="cannot keep that bit depth"):
        bake_skin(lib, "f", "b", tmp_path / "x.exr")
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "x.exr").exists()


# --- CLI -----------------------------------------------------------------------------------
def _run(*args):
    from assetkit.cli import app

    return CliRunner().invoke(app, list(args))


@pytest.mark.parametrize("cmd", ["match-skin", "bake-skin", "sample-textures"])
def test_commands_have_help(cmd):
    res = _run(cmd, "--help")
    assert res.exit_code == 0 and len(res.stdout) > 200


def test_cli_match_skin(lib):
    res = _run("match-skin", "fm", "--library", str(lib.root), "--max-delta", "30")
    assert res.exit_code == 0 and "body/bm" in res.stdout
    js = _run("match-skin", "face/fn", "--library", str(lib.root), "--metric", "ciede2000", "--json")
    assert js.exit_code == 0 and json.loads(js.stdout)["metric"] == "ciede2000"
    none = _run("match-skin", "fu", "--library", str(lib.root), "--max-delta", "0.5")
    assert none.exit_code == 1 and "nearest is body/bdark" in none.stderr
    bad = _run("match-skin", "fm", "--library", str(lib.root), "--metric", "nope")
    assert bad.exit_code == 2 and "'nope' is not one of 'redmean', 'ciede2000'" in bad.stderr
    missing = _run("match-skin", "zz", "--library", str(lib.root))
    assert missing.exit_code == 2 and "no texture" in missing.stderr


def test_cli_sample_and_bake(lib, tmp_path):
    out = tmp_path / "s.parquet"
    res = _run(
        "sample-textures",
        "--library",
        str(lib.root),
        "--n",
        "50",
        "--seed",
        "1",
        "--out",
        str(out),
        "--stratify",
        "monk",
        "--json",
    )
    assert res.exit_code == 0, res.stderr
    assert json.loads(res.stdout)["rows"] == 50 and out.is_file()
    csv = tmp_path / "s.csv"
    assert _run("sample-textures", "--library", str(lib.root), "--n", "5", "--out", str(csv)).exit_code == 0
    assert csv.read_text().splitlines()[0].startswith("sample_id,face_texture,body_texture")
    assert _run("sample-textures", "--library", str(lib.root), "--stratify", "x").exit_code == 2
    baked = tmp_path / "b.png"
    res = _run("bake-skin", "fm", "bm", "--out", str(baked), "--library", str(lib.root))
    assert res.exit_code in (0, 1) and baked.is_file() and "ΔE2000" in res.stdout


def test_info_summary(lib):
    from assetkit.textures.info import summarise

    s = summarise(lib)
    assert s["face"]["sets"] == 4 and s["body"]["sets"] == 4
    assert s["face"]["genders"] == {"female": 1, "male": 1, "neutral": 1, "unknown": 1}
    assert sum(s["body"]["monk"].values()) == 4 and s["stats_table"].startswith("data/textures/stats-")


def test_skin8_fixture_has_gutter():
    a = skin8((100, 100, 100), 8)
    assert (a[0] == 0).all() and (a[4, 4] > 0).all()


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31), st.sampled_from([None, "monk"]), st.integers(0, 39))
def test_explicit_uniforms_make_rows_regenerable(index, seed, stratify, k):
    from assetkit.textures.sample import N_UNIFORMS

    rng = np.random.default_rng(seed)
    u = rng.random((40, N_UNIFORMS))
    g = rng.choice(np.array(["male", "female", "neutral"]), 40)
    full = sample_skin(index, face_genders=g, uniforms=u, stratify=stratify, max_delta=40)
    one = sample_skin(index, face_genders=g[k : k + 1], uniforms=u[k : k + 1], stratify=stratify, max_delta=40)
    for key in ("face_texture", "body_texture", "delta_c", "within_bound", "adjust_scale"):
        np.testing.assert_array_equal(one[key][0], full[key][k])
    with pytest.raises(BadArgument, match="uniforms must have shape"):
        sample_skin(index, 3, uniforms=u[:2])


def test_quantisation_variance_lab_reference():
    """For mid grey (L* 50) one 8-bit step moves L* by ~0.4: variance ~ 0.4^2/12 per step."""
    from assetkit.textures.bake import quantisation_variance_lab

    v8 = quantisation_variance_lab(np.array([50.0, 0.0, 0.0]), "sRGB", 8)
    v16 = quantisation_variance_lab(np.array([50.0, 0.0, 0.0]), "sRGB", 16)
    assert 0.005 < v8[0] < 0.03  # dL*/dcode ~0.39 at L* 50 -> ~0.013 (all three channels add in L*)
    assert np.allclose(v16 / v8, (255 / 65535) ** 2, rtol=1e-3)  # scales with the step squared
    assert (v8 > 0).all()


@pytest.mark.parametrize(
    "face, body",
    [
        ("face/f08_0", "body/b08_0"),
        ("face/f10_1", "body/b10_0"),
        ("face/f01_0", "body/b10_1"),
        ("face/f10_0", "body/b01_0"),
    ],
)
def test_bake_meets_the_target_for_dark_and_extreme_pairs(default_lib, tmp_path, face, body):
    """Dark tones vary by about one 8-bit code: rounding must be part of the adjustment."""
    from assetkit.textures.bake import bake_skin

    r = bake_skin(default_lib, face, body, tmp_path / "baked.png")
    assert r.delta_e2000_after <= 1.0
    assert max(r.std_rel_error_after) <= 0.05, r.std_rel_error_after
    assert r.meets_target
