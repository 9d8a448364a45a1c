"""Garment map checks (presence, resolution, bit depth, colour space by role, normal decode,
scalar channels and range, coverage) and the coverage masks and conflicts."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from assetkit.clothing import coverage as cov
from assetkit.clothing.maps import check_garment_maps, decode_normals, read_map, write_opengl_normal_map
from assetkit.clothing.sidecar import parse_sidecar
from assetkit.errors import UnreadableFile
from tests.clothing_fixtures import RES, garment_sidecar, good_maps, make_garment, region, write_image


def run(tmp_path, sidecar=None, **kw):
    folder = make_garment(tmp_path, **kw)
    s = parse_sidecar(sidecar or garment_sidecar())
    return check_garment_maps(folder, s, "top/shirt")


def by_severity(result, severity):
    return [(f.check, f.file, f.message) for f in result.findings if f.severity == severity]


def test_good_maps_pass_and_coverage_matches_hand_count(tmp_path):
    r = run(tmp_path)
    assert by_severity(r, "error") == [] and by_severity(r, "warning") == []
    assert r.resolution == (RES, RES)
    assert r.covered_share == 0.25  # a 32x32 block of 64x64 texels
    assert r.coverage.shape == (64, 64) and r.coverage.dtype == np.uint8
    assert (r.coverage[:32, :32] == 255).all() and (r.coverage[32:] == 0).all() and (r.coverage[:, 32:] == 0).all()


@pytest.mark.parametrize("role", ["albedo", "displacement", "normal", "roughness", "metallic"])
def test_each_required_map_missing(tmp_path, role):
    errs = by_severity(run(tmp_path, drop=(role,)), "error")
    assert any(c == "maps.present" and f"required {role} map is missing" in m for c, _, m in errs), errs


def test_two_files_for_one_role(tmp_path):
    folder = make_garment(tmp_path)
    write_image(folder / "albedo.tif", good_maps()["albedo"])
    r = check_garment_maps(folder, parse_sidecar(garment_sidecar()), "top/shirt")
    assert any("2 files for the albedo map (albedo.png, albedo.tif)" in m for _, _, m in by_severity(r, "error"))


def test_mismatched_resolution_lists_each_map(tmp_path):
    r = run(tmp_path, maps={"roughness": np.full((128, 128), 178, dtype=np.uint8)})
    msg = [m for c, _, m in by_severity(r, "error") if c == "maps.resolution"]
    assert len(msg) == 1 and "roughness.png 128x128" in msg[0] and "albedo.png 64x64" in msg[0]


def test_resolution_below_coverage_grid(tmp_path):
    small = {k: v[:32, :32] for k, v in good_maps().items()}
    r = run(tmp_path, maps=small)
    assert any("32x32 is below the minimum 64x64" in m for _, _, m in by_severity(r, "error"))


def test_8bit_displacement_is_a_warning_16bit_and_float_are_not(tmp_path):
    disp8 = np.where(region(), 204, 128).astype(np.uint8)
    r = run(tmp_path / "a", maps={"displacement": disp8})
    assert by_severity(r, "error") == []
    assert [c for c, _, _ in by_severity(r, "warning")] == ["maps.displacement_depth"]
    assert r.covered_share == 0.25  # 128 is 0.502, within 1.5 codes of the midlevel 0.5
    half = np.where(region(), 0.8, 0.5).astype(np.float16)
    r = run(tmp_path / "b", maps={"displacement": half}, exts={"displacement": ".exr"})
    assert by_severity(r, "error") == [] and by_severity(r, "warning") == [] and r.covered_share == 0.25


def test_albedo_must_be_srgb_encoded(tmp_path):
    lin = np.full((RES, RES, 3), 0.4, dtype=np.float16)
    r = run(tmp_path, maps={"albedo": lin}, exts={"albedo": ".exr"})
    assert any(c == "maps.colour_space" and "linear half" in m for c, _, m in by_severity(r, "error"))


def test_data_map_colour_space_follows_role_not_png_tag(tmp_path):
    # OIIO tags every 8-bit PNG as sRGB; a roughness PNG is still read raw, without a finding.
    r = run(tmp_path)
    assert read_map(tmp_path / "top/shirt/roughness.png", "roughness").tag.lower().startswith("srgb")
    assert not [f for f in r.findings if f.check == "maps.colour_space"]


def test_icc_profile_on_a_data_map_is_a_warning(tmp_path):
    folder = make_garment(tmp_path)
    write_image(folder / "metallic.tif", good_maps()["metallic"], icc=b"\0" * 132)
    (folder / "metallic.png").unlink()
    r = check_garment_maps(folder, parse_sidecar(garment_sidecar()), "top/shirt")
    assert any(c == "maps.colour_space" and "ICC profile" in m for c, _, m in by_severity(r, "warning"))


def test_normal_decode_reference_values(tmp_path):
    px = np.array([[[128, 128, 255], [255, 128, 128]]], dtype=np.uint8).repeat(2, axis=0)
    write_image(tmp_path / "n.png", px)
    img = read_map(tmp_path / "n.png", "normal")
    gl = decode_normals(img, "opengl")
    np.testing.assert_allclose(gl[0, 0], [1 / 255, 1 / 255, 1.0], atol=1e-6)  # 2*128/255 - 1
    np.testing.assert_allclose(gl[0, 1], [1.0, 1 / 255, 1 / 255], atol=1e-6)
    dx = decode_normals(img, "directx")
    np.testing.assert_allclose(dx[..., 1], -gl[..., 1]) and np.testing.assert_allclose(dx[..., 0], gl[..., 0])


def test_signed_float_normals_are_not_re_decoded(tmp_path):
    n = np.zeros((4, 4, 3), dtype=np.float32)
    n[..., 0], n[..., 2] = -0.6, 0.8
    write_image(tmp_path / "n.exr", n)
    np.testing.assert_allclose(
        decode_normals(read_map(tmp_path / "n.exr", "normal"), "opengl")[0, 0], [-0.6, 0, 0.8], atol=1e-6
    )


def test_flipped_normal_map_is_an_error(tmp_path):
    flipped = np.broadcast_to(np.array([128, 128, 0], dtype=np.uint8), (RES, RES, 3)).copy()
    r = run(tmp_path, maps={"normal": flipped})
    assert any("z <= 0 on average" in m for _, _, m in by_severity(r, "error"))


def test_non_normal_map_is_an_error(tmp_path):
    r = run(tmp_path, maps={"normal": good_maps()["albedo"]})  # a skin colour is not a unit vector
    assert any("does not decode to unit vectors" in m for _, _, m in by_severity(r, "error"))


def test_directx_normal_map_passes(tmp_path):
    r = run(tmp_path, sidecar=garment_sidecar(normal_convention="directx"))
    assert by_severity(r, "error") == []


def test_opengl_conversion_flips_green_exactly(tmp_path):
    px = np.random.default_rng(0).integers(0, 256, (8, 8, 3)).astype(np.uint8)
    px[..., 2] = 255
    write_image(tmp_path / "n.png", px)
    write_opengl_normal_map(tmp_path / "n.png", tmp_path / "gl.png")
    out = np.rint(read_map(tmp_path / "gl.png", "normal").pixels * 255).astype(int)
    np.testing.assert_array_equal(out[..., 1], 255 - px[..., 1].astype(int))
    np.testing.assert_array_equal(out[..., [0, 2]], px[..., [0, 2]])


def test_scalar_maps_one_or_identical_channels(tmp_path):
    grey3 = np.repeat(good_maps()["roughness"][..., None], 3, axis=2)
    rgba = np.concatenate([grey3, np.full((RES, RES, 1), 255, np.uint8)], axis=2)
    r = run(tmp_path / "a", maps={"roughness": grey3, "metallic": rgba})
    assert by_severity(r, "error") == []
    mixed = np.stack([np.full((RES, RES), v, np.uint8) for v in (10, 200, 30)], axis=2)
    r = run(tmp_path / "b", maps={"metallic": mixed})
    assert any(c == "maps.channels" and "3 different channels" in m for c, _, m in by_severity(r, "error"))


def test_albedo_and_normal_channel_counts(tmp_path):
    r = run(tmp_path / "a", maps={"albedo": np.full((RES, RES), 100, np.uint8)})
    assert any("albedo has 1 channel(s)" in m for _, _, m in by_severity(r, "error"))
    n4 = np.concatenate([good_maps()["normal"], np.full((RES, RES, 1), 7, np.uint8)], axis=2)
    r = run(tmp_path / "b", maps={"normal": n4})
    assert any("normal map has 4 channel(s)" in m for _, _, m in by_severity(r, "error"))


def test_float_roughness_out_of_range_and_nan(tmp_path):
    r = run(tmp_path / "a", maps={"roughness": np.full((RES, RES), 1.5, np.float32)}, exts={"roughness": ".exr"})
    assert any(c == "maps.range" and "[1.5, 1.5]" in m for c, _, m in by_severity(r, "error"))
    nan = np.full((RES, RES), 0.5, np.float32)
    nan[3, 3] = np.nan
    r = run(tmp_path / "b", maps={"metallic": nan}, exts={"metallic": ".exr"})
    assert any(c == "maps.finite" for c, _, _ in by_severity(r, "error"))


@pytest.mark.parametrize("content", [b"", b"\x89PNG\r\n\x1a\n garbage", b"not an image at all"])
def test_unreadable_image_is_an_error_naming_the_file(tmp_path, content):
    r = run(tmp_path, maps={"metallic": content})
    errs = by_severity(r, "error")
    assert any(c == "maps.readable" and f == "metallic.png" for c, f, _ in errs), errs


def test_truncated_image(tmp_path):
    write_image(tmp_path / "full.png", np.random.default_rng(1).integers(0, 255, (RES, RES, 3)).astype(np.uint8))
    data = (tmp_path / "full.png").read_bytes()
    r = run(tmp_path / "t", maps={"albedo": data[: len(data) // 2]})
    assert any(f == "albedo.png" for _, f, _ in by_severity(r, "error"))
    with pytest.raises(UnreadableFile):
        read_map(tmp_path / "missing.png", "albedo")


def test_empty_coverage_is_an_error_opacity_alone_is_coverage(tmp_path):
    flat = np.full((RES, RES), 32768, np.uint16)  # 0.50000763: within tolerance of 0.5
    r = run(tmp_path / "a", maps={"displacement": flat})
    assert any(c == "maps.coverage" and "coverage is empty" in m for c, _, m in by_severity(r, "error"))
    opacity = np.where(region(slice(0, 16), slice(0, 64)), 255, 0).astype(np.uint8)
    r = run(tmp_path / "b", maps={"displacement": flat, "opacity": opacity})
    assert by_severity(r, "error") == [] and r.covered_share == 0.25


# --- coverage ----------------------------------------------------------------------------------
def test_tolerances():
    assert cov.displacement_tolerance(8) == 1.5 / 255 and cov.displacement_tolerance(16) == 1.5 / 65535
    assert cov.displacement_tolerance(None) == cov.FLOAT_TOLERANCE


def test_downsample_reference():
    mask = np.zeros((128, 96), dtype=bool)
    mask[:, :48] = True  # left half
    mask[0, 95] = True
    frac = cov.downsample(mask)
    assert (frac[:, :32] == 255).all() and (frac[1:, 32:] == 0).all()
    # 96 columns -> 64 cells of 1.5 columns: column c goes to cell 64c // 96, so cell 63 holds
    # column 95 alone, over rows 0-1: 1 of 2 texels covered -> rint(127.5) = 128.
    assert frac[0, 63] == 128 and frac[0, 62] == 0
    with pytest.raises(ValueError):
        cov.downsample(np.zeros((32, 64), dtype=bool))


def test_conflicts_need_four_shared_cells_and_the_same_layer():
    a = np.zeros((64, 64), np.uint8)
    a[:10, :10] = 255
    b = np.zeros_like(a)
    b[9, 6:10] = 200  # four cells shared with a
    c = np.zeros_like(a)
    c[9, 7:10] = 200  # three cells: seam bleed, not a conflict
    fr = np.stack([a, b, c])
    np.testing.assert_array_equal(cov.overlap_counts(fr), [[100, 4, 3], [4, 4, 3], [3, 3, 3]])
    m = cov.conflict_matrix(fr, np.array([1, 1, 1]))
    assert m[0, 1] and m[1, 0] and not m[0, 2] and not m.diagonal().any()
    assert not cov.conflict_matrix(fr, np.array([1, 2, 1]))[0, 1]  # layer orders them
    assert cov.conflict_matrix(np.zeros((0, 64, 64), np.uint8), np.array([])).shape == (0, 0)


@settings(max_examples=30, deadline=None)
@given(
    hnp.arrays(np.uint8, (5, 64, 64), elements=st.sampled_from([0, 127, 128, 255])),
    st.lists(st.integers(0, 2), min_size=5, max_size=5),
)
def test_conflict_matrix_symmetric_and_hollow(fr, layers):
    m = cov.conflict_matrix(fr, np.array(layers))
    assert (m == m.T).all() and not m.diagonal().any()
    counts = cov.overlap_counts(fr)
    assert (counts.diagonal() == (fr >= 128).reshape(5, -1).sum(axis=1)).all()


@settings(max_examples=30, deadline=None)
@given(st.integers(64, 130), st.integers(64, 130), st.booleans())
def test_downsample_of_constant_masks(h, w, value):
    frac = cov.downsample(np.full((h, w), value))
    assert (frac == (255 if value else 0)).all()


def test_large_maps_are_checked_on_a_subsample_but_nan_anywhere_is_found(tmp_path):
    from assetkit.clothing.maps import check_finite, read_map

    px = np.full((1024, 2048, 1), 0.5, np.float32)
    px[513, 1027, 0] = np.nan  # an odd row and column: outside any stride-2 or stride-4 subsample
    path = write_image(tmp_path / "displacement.exr", px)
    img = read_map(path, "displacement", max_pixels=1 << 18)
    assert (img.width, img.height) == (2048, 1024)
    assert img.step == 3 and img.pixels.shape[:2] == (342, 683)
    assert np.isfinite(img.pixels).all()  # the subsample missed it ...
    assert img.nonfinite == 1
    assert [f.check for f in check_finite(img)] == ["maps.finite"]  # ... the full count did not
    small = read_map(path, "displacement")
    assert small.pixels.shape[:2] == (1024, 2048) and small.step == 1


def test_signed_integer_maps_are_refused(tmp_path):
    from assetkit.clothing.maps import read_map
    from assetkit.errors import BadImage

    path = write_image(tmp_path / "normal.tif", np.zeros((8, 8, 3), np.int16), fmt="int16")
    with pytest.raises(BadImage, match="signed integers"):
        read_map(path, "normal")
