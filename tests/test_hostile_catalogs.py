"""Malformed catalogs: one missing attribute in an otherwise valid catalog, or a layer that
does not parse. QA reports them as findings carrying the prim/attribute or the parser's own
text; every other command exits 2 naming the prim and attribute, without a traceback."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from assetkit.cli import app
from assetkit.errors import LibraryError
from assetkit.ingest import IngestOptions, ingest
from assetkit.library import Library
from assetkit.poses.catalog import read_catalog
from assetkit.qa.run import run_qa
from assetkit.usd import tf_error_text
from tests.conftest import make_tree, smplh_npz

MISSING = "catalog prim </Library/Poses/DS/S1/a_poses> lacks the attribute assetkit:store:segment"


def run(args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture
def lib(tmp_path) -> Library:
    lib = Library(tmp_path / "lib")
    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": smplh_npz(30), "DS/S1/b_poses.npz": smplh_npz(30, seed=2)})
    assert ingest(lib, [src], IngestOptions(workers=1)).ok
    return lib


def _drop_attribute(lib: Library, sequence: str, attr: str) -> None:
    path = lib.catalog("poses")
    lines = path.read_text().splitlines(keepends=True)
    start = next(i for i, ln in enumerate(lines) if f'def Scope "{sequence}"' in ln)
    drop = next(i for i in range(start, len(lines)) if f" assetkit:{attr} = " in lines[i])
    path.write_text("".join(lines[:drop] + lines[drop + 1 :]))


def test_missing_attribute_names_prim_and_attribute(lib, tmp_path):
    _drop_attribute(lib, "a_poses", "store:segment")
    with pytest.raises(LibraryError, match=MISSING):
        read_catalog(lib)
    src = make_tree(tmp_path / "more", {"DS/S2/c_poses.npz": smplh_npz(30, seed=3)})
    for args in (
        ["info", "-L", lib.root],
        ["sample-poses", "-L", lib.root, "--n", "5", "--out", tmp_path / "p.parquet"],
        ["ingest", "-L", lib.root, src],
    ):
        result = run(args)
        assert result.exit_code == 2, (args, result.output)
        assert MISSING in " ".join(result.stderr.split()), result.stderr
        assert "Traceback" not in result.output and "KeyError" not in result.output


def test_qa_reports_a_missing_attribute_as_a_finding(lib):
    _drop_attribute(lib, "a_poses", "store:segment")
    report = run_qa(lib, ["integrity", "poses"])
    texts = [f.message for f in report.findings if f.catalog == "poses"]
    assert texts and all(MISSING in t for t in texts if "cannot be read" in t), texts
    assert any(MISSING in t for t in texts)
    result = run(["qa", "-L", lib.root, "--rules", "integrity"])
    assert result.exit_code == 1 and "Traceback" not in result.output


def test_unparsable_layer_keeps_the_parser_text(lib):
    path = lib.catalog("poses")
    text = path.read_text()
    path.write_text(
        text.replace("custom uniform int assetkit:store:count = ", "custom uniform int assetkit:store:count = [", 1)
    )
    with pytest.raises(LibraryError, match="does not parse as USD: .*parse error"):
        read_catalog(lib)
    result = run(["info", "-L", lib.root])
    assert result.exit_code == 2 and "parse error" in result.stderr and "Traceback" not in result.output
    report = run_qa(lib, ["integrity"])
    assert any("parse error" in f.message for f in report.findings), [f.message for f in report.findings]


def test_tf_error_text_strips_namespaces_and_the_lone_quote():
    class Tf(Exception):
        pass

    exc = Tf(
        "\n\tError in 'pxrInternal_v0_26_11__pxrReserved__::Sdf_TextFileFormatParser::_RaiseErrorPEGTL' at line 48 "
        "in file textParserHelpers.h : ':4:1: parse error matching pxrInternal_v0_26_11__pxrReserved___pegtl::pad "
        "at '}' in </A.x>\n'"
    )
    assert tf_error_text(exc) == ":4:1: parse error matching pegtl::pad at '}' in </A.x>"
    assert tf_error_text(Tf("")) == "Tf"
