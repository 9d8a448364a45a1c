"""Every on-disk format version lives in assetkit/schema.py, and the checks there hold."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from assetkit import schema
from assetkit.errors import SchemaVersionError

PACKAGE = Path(__file__).resolve().parents[1] / "assetkit"


def test_no_module_defines_a_format_version_of_its_own():
    """No ``*VERSION* = <int or str literal>`` outside schema.py, and no ``"version": <literal>``
    written into a file: a version is a name imported from schema.py."""
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "schema.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant):
                names = [t.id for t in node.targets if isinstance(t, ast.Name)]
                if any(re.search(r"VERSION", n) for n in names):
                    offenders.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {names}")
            if isinstance(node, ast.Dict):
                for k, v in zip(node.keys, node.values, strict=True):
                    key = k.value if isinstance(k, ast.Constant) else None
                    if key in ("version", "schema_version", "schemaVersion") and isinstance(v, ast.Constant):
                        offenders.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {key!r}: {v.value!r}")
    assert not offenders, offenders


def test_every_version_is_a_positive_int():
    for name in dir(schema):
        if name.endswith("VERSION"):
            value = getattr(schema, name)
            assert isinstance(value, int) and value >= 1, name
    assert all(isinstance(v, int) and v >= 1 for v in schema.TABLE_SCHEMA_VERSIONS.values())


def test_check_version_names_what_and_where():
    assert schema.check_version("1", frozenset({1}), "thing") == 1
    with pytest.raises(SchemaVersionError, match="carries no assetkit schema version"):
        schema.check_version(None, frozenset({1}), "thing", "/x")
    with pytest.raises(SchemaVersionError, match="malformed schema version 'one'"):
        schema.check_version("one", frozenset({1}), "thing")
    with pytest.raises(SchemaVersionError, match=r"thing has schema version 3; this assetkit reads \[1\]"):
        schema.check_version(3, frozenset({1}), "thing")
    assert schema.table_readable("identities") == frozenset({schema.TABLE_SCHEMA_VERSIONS["identities"]})
    assert schema.TABLE_SCHEMA_VERSIONS["poses"] in schema.table_readable("poses")
