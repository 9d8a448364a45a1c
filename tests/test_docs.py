"""The documentation is tested: docs/api.md's examples run (doctest) against the embedded default
library, docs/formats.md names every column of every sampler's table and every table's schema
version, and the README stays short and keeps the two quick-start commands."""

from __future__ import annotations

import doctest
import re
from pathlib import Path

import pytest

import assetkit
from assetkit.schema import CATALOG_SCHEMA_VERSION, TABLE_SCHEMA_VERSIONS

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"
SAMPLERS = ("sample_poses", "sample_textures", "sample_clothing", "sample_identities", "sample_recipes")


def test_api_examples_run(default_lib, tmp_path, monkeypatch):
    """Every ``>>>`` example of docs/api.md, run in a fresh folder (they write small files)."""
    monkeypatch.chdir(tmp_path)
    result = doctest.testfile(
        str(DOCS / "api.md"),
        module_relative=False,
        optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
        raise_on_error=False,
        verbose=False,
    )
    assert result.attempted >= 30
    assert result.failed == 0, f"{result.failed} example(s) of docs/api.md failed (run it with doctest to see)"


def test_formats_names_every_column_and_version(default_lib):
    text = (DOCS / "formats.md").read_text(encoding="utf-8")
    lib = assetkit.open_library()
    names = set(re.findall(r"`([a-z0-9_<>]+)`", text))
    # A documented pattern such as `outfit_<slot>_<role>` covers the columns it spells out.
    patterns = [re.compile(re.sub(r"<[a-z_]+>", "[a-z0-9_]+", n)) for n in names if "<" in n]
    for method in SAMPLERS:
        table = getattr(lib, method)(n=2)
        missing = [c for c in table.column_names if c not in names and not any(p.fullmatch(c) for p in patterns)]
        assert not missing, f"docs/formats.md does not document {method}'s columns {missing}"
    rows = dict(re.findall(r"\| [^|]*\(`?(?:table = )?\"?(\w+)\"?`?\)[^|]*\| [^|]* \| (\d+) \|", text))
    for kind, version in TABLE_SCHEMA_VERSIONS.items():
        assert rows.get(kind) == str(version), f"docs/formats.md: schema version of {kind!r} is not {version}"
    assert f"| {CATALOG_SCHEMA_VERSION} |" in text
    for phrase in ("flat_hand_mean=True", "MANO mean", "flat hand", "polars_schema"):
        assert phrase in text, phrase


def test_readme_is_short_and_keeps_the_quick_start():
    text = (REPO / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    assert "bash scripts/quickstart.sh" in text and "bash scripts/test.sh" in text
    for page in re.findall(r"\]\((docs/[\w.-]+\.md)\)", text):
        assert (REPO / page).is_file(), page
    assert (REPO / "scripts" / "quickstart.sh").is_file() and (REPO / "scripts" / "test.sh").is_file()


@pytest.mark.parametrize("page", sorted(p.name for p in DOCS.glob("*.md")))
def test_doc_links_resolve(page):
    text = (DOCS / page).read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([\w.-]+\.md)(?:#[\w-]+)?\)", text):
        assert (DOCS / target).is_file(), f"{page} links to missing {target}"
