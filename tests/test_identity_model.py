"""Reading SMPL-H model files: the shape members, validation, and refusal of pickles."""

from __future__ import annotations

import io
import pickle

import numpy as np
import pytest

from assetkit.errors import (
    BadShape,
    EmptyFile,
    MissingKey,
    NonFiniteValues,
    NotAFile,
    UnreadableFile,
    UnsupportedFormat,
)
from assetkit.hashing import sha256_file
from assetkit.identity.smplh_model import check_same_vertices, read_shape_model
from tests.conftest import make_tree
from tests.identity_fixtures import model_arrays


def _model(v=5, k=3, seed=0, **overrides):
    rng = np.random.default_rng(seed)
    return model_arrays(rng.normal(size=(v, 3)), rng.normal(size=(v, 3, k)), **overrides)


def test_reads_template_and_basis(tmp_path):
    arrays = _model(v=7, k=4)
    make_tree(tmp_path, {"model.npz": arrays})
    m = read_shape_model(tmp_path / "model.npz")
    assert (m.vertices, m.betas) == (7, 4)
    np.testing.assert_array_equal(m.v_template, arrays["v_template"])
    # Flattening is vertex-major: row 3*v + axis of the basis is shapedirs[v, axis].
    np.testing.assert_array_equal(m.basis_flat()[3 * 2 + 1], arrays["shapedirs"][2, 1])
    np.testing.assert_array_equal(m.template_flat()[3 * 6 + 2], arrays["v_template"][6, 2])
    assert m.sha256 == sha256_file(tmp_path / "model.npz")
    assert m.info() == {"name": "model.npz", "sha256": m.sha256, "vertices": 7, "betas": 4}


def test_only_required_members_needed(tmp_path):
    make_tree(tmp_path, {"m.npz": {"v_template": np.zeros((3, 3)), "shapedirs": np.ones((3, 3, 2))}})
    assert read_shape_model(tmp_path / "m.npz").betas == 2


@pytest.mark.parametrize(
    "name,data",
    [
        ("model.pkl", pickle.dumps({"v_template": np.zeros((3, 3))}, protocol=2)),
        ("model_no_suffix", pickle.dumps({"a": 1}, protocol=4)),  # recognised by the pickle opcode
    ],
)
def test_pickled_models_refused_with_advice(tmp_path, name, data):
    make_tree(tmp_path, {name: data})
    with pytest.raises(UnsupportedFormat) as exc:
        read_shape_model(tmp_path / name)
    msg = str(exc.value)
    assert name in msg and "chumpy" in msg and ".npz" in msg


def test_missing_key_named(tmp_path):
    make_tree(tmp_path, {"m.npz": _model(shapedirs=None)})
    with pytest.raises(MissingKey, match="'shapedirs'") as exc:
        read_shape_model(tmp_path / "m.npz")
    assert exc.value.path == str(tmp_path / "m.npz")


def test_nan_vertex_reported(tmp_path):
    arrays = _model(v=6)
    arrays["shapedirs"][4, 1, 2] = np.nan
    make_tree(tmp_path, {"m.npz": arrays})
    with pytest.raises(NonFiniteValues, match="shapedirs .*first at vertex 4"):
        read_shape_model(tmp_path / "m.npz")


@pytest.mark.parametrize(
    "override,pattern",
    [
        ({"shapedirs": np.zeros((4, 3, 2))}, "shapedirs has 4 vertices but v_template has 5"),
        ({"v_template": np.zeros((5, 2))}, r"v_template has shape \(5, 2\)"),
        ({"shapedirs": np.zeros((5, 3))}, r"expected \(V, 3, K\)"),
        ({"weights": np.zeros((6, 4))}, "weights has shape"),
        ({"J_regressor": np.zeros((4, 9))}, "J_regressor has shape"),
        ({"posedirs": np.zeros((2, 3, 9))}, "posedirs has shape"),
        ({"f": np.zeros((4, 4), dtype=np.int32)}, r"f \(faces\) has shape"),
        ({"v_template": np.array([["a", "b", "c"]] * 5)}, "expected numbers"),
    ],
)
def test_shape_errors(tmp_path, override, pattern):
    make_tree(tmp_path, {"m.npz": _model(**override)})
    with pytest.raises(BadShape, match=pattern):
        read_shape_model(tmp_path / "m.npz")


def test_mismatched_vertex_counts_between_files_name_the_file(tmp_path):
    make_tree(tmp_path, {"n.npz": _model(v=5), "m.npz": _model(v=6)})
    models = {"neutral": read_shape_model(tmp_path / "n.npz"), "male": read_shape_model(tmp_path / "m.npz")}
    with pytest.raises(BadShape, match="male model has 6 vertices but the neutral model") as exc:
        check_same_vertices(models)
    assert exc.value.path == str(tmp_path / "m.npz")


def test_object_array_refused(tmp_path):
    buf = io.BytesIO()
    np.savez(buf, v_template=np.array([{"x": 1}], dtype=object), shapedirs=np.zeros((1, 3, 1)))
    make_tree(tmp_path, {"m.npz": buf.getvalue()})
    with pytest.raises(UnreadableFile, match="object array"):
        read_shape_model(tmp_path / "m.npz")


def test_unreadable_inputs(tmp_path):
    make_tree(tmp_path, {"empty.npz": b"", "text.npz": "hello", "trunc.npz": b"PK\x03\x04garbage", "dir/x": "x"})
    with pytest.raises(EmptyFile):
        read_shape_model(tmp_path / "empty.npz")
    with pytest.raises(UnsupportedFormat, match="not an .npz"):
        read_shape_model(tmp_path / "text.npz")
    with pytest.raises(UnreadableFile, match="corrupt"):
        read_shape_model(tmp_path / "trunc.npz")
    with pytest.raises(NotAFile):
        read_shape_model(tmp_path / "dir")
    with pytest.raises(UnreadableFile, match="does not exist"):
        read_shape_model(tmp_path / "absent.npz")


def test_pickled_unused_member_is_ignored_not_loaded(tmp_path):
    # Converted releases sometimes keep a scipy-sparse J_regressor as a pickled object.
    buf = io.BytesIO()
    arrays = _model(v=4, J_regressor=None)
    np.savez(buf, **arrays, J_regressor=np.array([{"sparse": True}], dtype=object))
    make_tree(tmp_path, {"m.npz": buf.getvalue()})
    assert read_shape_model(tmp_path / "m.npz").vertices == 4
