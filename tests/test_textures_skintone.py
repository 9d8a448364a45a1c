"""Skin-tone statistics: ITA, Monk buckets, sRGB/linear/Lab conversions, masks, transfer."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from assetkit.errors import BadImage
from assetkit.textures import mask as M
from assetkit.textures.skintone import (
    MONK_SWATCHES_HEX,
    decoding_lut,
    encoded_to_linear,
    ita_degrees,
    lab_to_linear,
    linear_to_lab,
    linear_to_srgb8,
    monk_bucket,
    monk_swatches_lab,
    skin_tone_stats,
)
from assetkit.textures.transfer import apply_transfer, lab_transfer


def test_ita_hand_values():
    # atan2(L* - 50, b*): (60, ., 10) -> 45°, (50, ., 20) -> 0°, (30, ., 20) -> -45°
    lab = np.array([[60.0, 5.0, 10.0], [50.0, 0.0, 20.0], [30.0, 0.0, 20.0]])
    np.testing.assert_allclose(ita_degrees(lab), [45.0, 0.0, -45.0], atol=1e-12)


def test_monk_bucket_of_each_swatch_is_itself():
    np.testing.assert_array_equal(monk_bucket(monk_swatches_lab()), np.arange(1, 11))


def test_monk_swatch_values_are_the_published_ones():
    assert MONK_SWATCHES_HEX[0] == "#f6ede4" and MONK_SWATCHES_HEX[9] == "#292420" and len(MONK_SWATCHES_HEX) == 10


def test_srgb_decoding_reference_points():
    lut = decoding_lut(8)
    assert lut[0] == 0 and lut[255] == pytest.approx(1.0)
    # IEC 61966-2-1: 0.5 encoded -> ((0.5 + 0.055) / 1.055) ** 2.4 = 0.21404114
    assert float(encoded_to_linear(np.array([[[0.5, 0.5, 0.5]]], np.float32), "sRGB")[0, 0, 0]) == pytest.approx(
        0.21404114, abs=1e-6
    )
    assert lut[10] == pytest.approx(10 / 255 / 12.92, rel=1e-6)  # linear segment below 0.04045


def test_white_is_lab_100_0_0_and_round_trip():
    # sRGB's 4-digit matrix maps white to D65 to ~1e-4 in XYZ: a*, b* within 0.01
    np.testing.assert_allclose(linear_to_lab(np.ones(3)), [100.0, 0.0, 0.0], atol=1e-2)
    rgb = np.random.default_rng(0).uniform(0.01, 1.0, (50, 3))
    np.testing.assert_allclose(lab_to_linear(linear_to_lab(rgb)), rgb, atol=1e-4)


def test_stats_constant_colour():
    lin = np.tile([[0.5, 0.25, 0.125]], (100, 1))
    s = skin_tone_stats(lin)
    assert max(s.std_linear) < 1e-12 and max(s.lab_std) < 1e-9
    np.testing.assert_allclose(s.srgb8_mean, linear_to_srgb8(np.array([0.5, 0.25, 0.125])))
    assert s.pixel_count == 100 and 1 <= s.monk <= 10


def test_stats_reject_empty_and_nonfinite():
    with pytest.raises(BadImage, match="selects no pixels"):
        skin_tone_stats(np.zeros((0, 3)))
    with pytest.raises(BadImage, match="NaN"):
        skin_tone_stats(np.array([[np.nan, 0.1, 0.1]]))


def test_default_mask_excludes_gutter_and_transparent():
    px = np.full((2, 3, 4), 0.5, np.float32)
    px[0, 0, :3] = 0.0  # gutter black
    px[1, 2, 3] = 0.0  # transparent
    m = M.default_mask(px, alpha_channel=3)
    assert m.tolist() == [[False, True, True], [True, True, False]]


def test_resample_nearest_region_mask():
    mask = np.array([[True, False], [False, True]])
    # a 4x4 image at step 1 -> each mask pixel covers a 2x2 block
    out = M.resample_nearest(mask, 4, 4, 1, (4, 4))
    assert out.tolist() == [[True, True, False, False]] * 2 + [[False, False, True, True]] * 2


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(0.5, 3.0), min_size=3, max_size=3),
    st.lists(st.floats(-20, 20), min_size=3, max_size=3),
    st.integers(0, 2**31),
)
def test_transfer_matches_mean_and_std(scale_face, shift, seed):
    rng = np.random.default_rng(seed)
    body = rng.normal([60, 15, 20], [3, 2, 2], (500, 3))
    face = body[:200] * np.array(scale_face) + np.array(shift)
    s, o = lab_transfer(face.mean(0), face.std(0), body.mean(0), body.std(0))
    out = apply_transfer(body, s, o)
    np.testing.assert_allclose(out.mean(0), face.mean(0), atol=1e-9)
    np.testing.assert_allclose(out.std(0), face.std(0), rtol=1e-9)


def test_transfer_constant_body_channel_keeps_scale_one():
    s, o = lab_transfer(np.array([50.0, 10, 10]), np.array([2.0, 1, 1]), np.array([40.0, 5, 5]), np.array([0.0, 1, 1]))
    assert s[0] == 1.0 and o[0] == pytest.approx(10.0)


def test_partly_transparent_texels_are_read_with_straight_alpha(tmp_path):
    """OpenImageIO premultiplies by alpha unless asked not to; the stats must see stored colours."""
    import OpenImageIO as oiio

    from assetkit.textures.imageio import read_full

    px = np.zeros((4, 4, 4), np.uint8)
    px[...] = (201, 149, 123, 100)
    path = tmp_path / "a.png"
    spec = oiio.ImageSpec(4, 4, 4, "uint8")
    spec.attribute("oiio:UnassociatedAlpha", 1)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(px)
    out.close()
    _, arr = read_full(path, "albedo")
    assert arr.dtype == np.uint8
    assert arr.reshape(-1, 4)[0].tolist() == [201, 149, 123, 100]


def test_gutter_black_is_judged_in_the_pixels_encoding():
    from assetkit.textures.mask import default_mask

    dark = np.full((2, 2, 3), 0.005)  # linear 0.005 ~ sRGB 15/255: dark skin, not gutter
    dark[0, 0] = 0.0
    assert default_mask(dark, -1, 1.0, linear=True).tolist() == [[False, True], [True, True]]
    # The same values read as encoded would be below 2/255 and dropped.
    assert not default_mask(dark, -1, 1.0, linear=False).any()
    enc = np.array([[[1, 1, 1], [3, 0, 0]]], np.uint8)
    assert default_mask(enc, -1, 255.0).tolist() == [[False, True]]
