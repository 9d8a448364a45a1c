"""The identity commands through the CLI, and the embedded default library's planted identity truth."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from assetkit.cli import app
from assetkit.default_library import DEFAULT_SEED
from assetkit.default_library.identity import planted
from assetkit.identity.body_transfer import transfer_betas
from assetkit.identity.store import load_body_fit, load_face_fit
from assetkit.layout import ensure_layout
from assetkit.library import Library
from tests.conftest import make_tree
from tests.identity_fixtures import planted_models, write_models


def run(args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture
def empty_lib(tmp_path):
    lib = Library(tmp_path / "lib")
    with lib.lock():
        ensure_layout(lib)
    return lib


def test_default_library_recovers_planted_relation(default_lib):
    truth = planted(DEFAULT_SEED)
    fit = load_body_fit(default_lib).fit
    for g in ("male", "female"):
        t = fit.genders[g]
        np.testing.assert_allclose(t.offset, truth[f"o_{g}"], atol=1e-9)
        np.testing.assert_allclose(t.matrix, truth[f"M_{g}"], atol=1e-9)
        assert t.residuals["template_rms_mm"] == pytest.approx(2.0)  # the planted non-neutral part
        assert 2.0 < t.transfer_error["rms_mm"] < 3.0
    face = load_face_fit(default_lib).fit
    assert face.dims == 48 and face.fits["male"].method == "ledoit-wolf"
    gap = np.linalg.norm(face.fits["male"].mean - face.fits["female"].mean)
    assert gap > 1.0  # planted 1.6 apart


def test_fit_body_and_face_out_of_the_box(default_lib):
    before = load_body_fit(default_lib).fit_hash
    r = run(["identity", "fit-body", "-L", default_lib.root])
    assert r.exit_code == 0, r.output
    assert "mm RMS" in r.stdout and "male" in r.stdout and "female" in r.stdout
    assert load_body_fit(default_lib).fit_hash == before  # same inputs, same fit
    r = run(["identity", "fit-face", "-L", default_lib.root, "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["fits"]["female"]["method"] == "ledoit-wolf" and 0 < out["fits"]["female"]["shrinkage"] < 1
    assert out["table"]["label_counts"]["unspecified"] == 10


def test_transfer_betas_command(default_lib):
    r = run(["identity", "transfer-betas", "--gender", "female", "0.5", "-1.2", "-L", default_lib.root, "--json"])
    assert r.exit_code == 0, r.output
    t = load_body_fit(default_lib).fit.genders["female"]
    np.testing.assert_allclose(json.loads(r.stdout), transfer_betas(t.offset, t.matrix, [0.5, -1.2]))
    plain = run(["identity", "transfer-betas", "--gender", "MALE", "1", "-L", default_lib.root])
    assert plain.exit_code == 0 and len(plain.stdout.split()) == 16
    bad = run(["identity", "transfer-betas", "--gender", "robot", "1", "-L", default_lib.root])
    assert bad.exit_code == 2 and "'robot' is not one of 'male', 'female', 'neutral'" in bad.stderr and bad.stdout == ""
    many = run(["identity", "transfer-betas", "--gender", "male", *["0"] * 16, "0.2", "-L", default_lib.root])
    assert many.exit_code == 2 and "17 betas given" in many.stderr and "not zero" in many.stderr
    zeros = run(["identity", "transfer-betas", "--gender", "male", *["0"] * 17, "-L", default_lib.root])
    assert zeros.exit_code == 0 and "17 betas truncated to the model's 16" in zeros.stderr


def test_sample_identities_command(default_lib, tmp_path):
    args = ["sample-identities", "--n", "90", "--seed", "7", "-L", default_lib.root]
    a = run([*args, "--out", tmp_path / "a.parquet"])
    b = run([*args, "--out", tmp_path / "b.parquet", "--json"])
    assert a.exit_code == 0 and b.exit_code == 0, a.output + b.output
    assert "90 identities (male 30, female 30, neutral 30)" in a.stdout
    assert json.loads(b.stdout)["counts"] == {"male": 30, "female": 30, "neutral": 30}
    assert (tmp_path / "a.parquet").read_bytes() == (tmp_path / "b.parquet").read_bytes()
    c = run([*args, "--out", tmp_path / "c.jsonl", "--gender-mix", "1,1,0", "--body-sd", "0.5"])
    assert c.exit_code == 0, c.output
    rows = [json.loads(line) for line in (tmp_path / "c.jsonl").read_text().splitlines()]
    assert len(rows) == 90 and {r["gender"] for r in rows} == {"male", "female"}
    assert len(rows[0]["body_betas"]) == 16 and len(rows[0]["face_identity"]) == 48


def test_fit_body_with_files_into_user_library(empty_lib, tmp_path):
    arrays, truth = planted_models(v=20, k_n=4)
    paths = write_models(tmp_path / "models", arrays)
    r = run(
        [
            "identity",
            "fit-body",
            "--male",
            paths["male"],
            "--female",
            paths["female"],
            "--neutral",
            paths["neutral"],
            "--samples",
            "10",
            "-L",
            empty_lib.root,
            "--json",
        ]
    )
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["inputs"]["neutral"]["name"] == "neutral.npz" and out["error_samples"] == 10
    np.testing.assert_allclose(load_body_fit(empty_lib).fit.genders["male"].offset, truth["male"]["o"], atol=1e-9)


def test_errors_exit_2_and_write_nothing(empty_lib, tmp_path):
    make_tree(tmp_path, {"model.pkl": b"\x80\x02}q\x00.", "faces.csv": "gender,a,name\nmale,1,x\nfemale,2,y\n"})
    pkl = tmp_path / "model.pkl"
    r = run(["identity", "fit-body", "--male", pkl, "--female", pkl, "--neutral", pkl, "-L", empty_lib.root])
    assert r.exit_code == 2 and "chumpy" in r.stderr and "model.pkl" in r.stderr and r.stdout == ""
    r = run(["identity", "fit-face", tmp_path / "faces.csv", "-L", empty_lib.root])
    assert r.exit_code == 2 and "column 'name'" in r.stderr and "faces.csv" in r.stderr
    assert not (empty_lib.root / "data" / "identity").exists()
    r = run(["identity", "fit-body", "-L", empty_lib.root])
    assert r.exit_code == 2 and "--male, --female and --neutral" in r.stderr
    r = run(["identity", "fit-face", "-L", empty_lib.root])
    assert r.exit_code == 2 and "pass TABLE" in r.stderr
    r = run(["sample-identities", "--n", "5", "-L", empty_lib.root, "--out", tmp_path / "x.parquet"])
    assert r.exit_code == 2 and "fit-body" in r.stderr and not (tmp_path / "x.parquet").exists()
    r = run(["sample-identities", "--n", "5", "--gender-mix", "1,1", "-L", empty_lib.root])
    assert r.exit_code == 2 and "gender mix" in r.stderr


def test_info_reports_fits(default_lib, empty_lib):
    r = run(["info", "-L", default_lib.root, "--json"])
    assert r.exit_code == 0, r.output
    ident = json.loads(r.stdout)["identity"]
    assert ident["body_fit"].startswith("sha256:") and ident["face_dims"] == 48
    assert ident["neutral_betas"] == 16 and ident["male_transfer_rms_mm"] > 2.0
    r = run(["info", "-L", empty_lib.root])
    assert r.exit_code == 0 and "identity: body_fit none" in r.stdout


def test_transfer_betas_from_amass_file_and_neutral(default_lib, tmp_path):
    betas = np.linspace(-1, 1, 16)
    make_tree(
        tmp_path,
        {
            "S1/shape.npz": {"gender": np.array("female"), "betas": betas},
            "S2/shape.npz": {"gender": np.array("male"), "betas": np.zeros(0)},
        },
    )
    r = run(["identity", "transfer-betas", "--from-file", tmp_path / "S1/shape.npz", "-L", default_lib.root, "--json"])
    assert r.exit_code == 0, r.output
    t = load_body_fit(default_lib).fit.genders["female"]
    np.testing.assert_allclose(json.loads(r.stdout), transfer_betas(t.offset, t.matrix, betas))
    # --gender overrides the file's; neutral betas pass through, zero-padded to K_n.
    r = run(["identity", "transfer-betas", "--gender", "neutral", "1", "-2", "-L", default_lib.root, "--json"])
    assert json.loads(r.stdout) == [1.0, -2.0] + [0.0] * 14
    r = run(["identity", "transfer-betas", "--from-file", tmp_path / "S1/shape.npz", "1", "-L", default_lib.root])
    assert r.exit_code == 2 and "not both" in r.stderr
    r = run(["identity", "transfer-betas", "--from-file", tmp_path / "S2/shape.npz", "-L", default_lib.root])
    assert r.exit_code == 2 and "no betas" in r.stderr
    r = run(["identity", "transfer-betas", "1", "-L", default_lib.root])
    assert r.exit_code == 2 and "--gender is required" in r.stderr
    r = run(["identity", "transfer-betas", "--gender", "neutral", *["0"] * 17, "1", "-L", default_lib.root])
    assert r.exit_code == 2 and "18 betas given but the model has 16" in r.stderr
