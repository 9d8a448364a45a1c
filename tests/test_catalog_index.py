"""The JSON index of the asset domains' catalog layers (assetkit.catalog_index): the same
entries as the layer, used only for the exact bytes it was made from, ignored when damaged."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from assetkit import catalog_index, usd
from assetkit.clothing import catalog as clothing
from assetkit.environments import catalog as environments
from assetkit.errors import LibraryError
from assetkit.hair import catalog as hair
from assetkit.library import Library
from assetkit.textures import catalog as textures

ROOT = Path(__file__).resolve().parent.parent

# (domain, its catalog module): each has read_catalog / write_catalog and an ``entries`` dict
DOMAINS = [("textures", textures), ("clothing", clothing), ("environments", environments), ("hair", hair)]


@pytest.fixture
def lib(default_lib, tmp_path) -> Library:
    """The default library's catalog layers (what the readers parse), without any index."""
    dest = tmp_path / "lib"
    shutil.copytree(default_lib.root / "catalogs", dest / "catalogs")
    return Library(dest)


def _no_parse(*_a, **_k):
    raise AssertionError("the layer was parsed")


@pytest.mark.parametrize("domain, module", DOMAINS, ids=[d for d, _ in DOMAINS])
def test_the_index_gives_the_entries_the_layer_gives(lib, domain, module, monkeypatch):
    index = catalog_index.index_path(lib, domain)
    assert not index.exists()
    parsed = module.read_catalog(lib)  # parses the layer, writes the index
    assert len(parsed.entries) >= 1 and index.is_file()
    monkeypatch.setattr(usd, "open_layer", _no_parse)
    assert module.read_catalog(lib) == parsed


@pytest.mark.parametrize("domain, module", DOMAINS, ids=[d for d, _ in DOMAINS])
def test_a_changed_layer_is_parsed_again(lib, domain, module):
    before = module.read_catalog(lib)
    dropped = sorted(before.entries)[0]
    changed = module.read_catalog(lib)
    del changed.entries[dropped]
    module.write_catalog(lib, changed)  # a new layer: its index is refreshed by the writer
    stale = json.loads(catalog_index.index_path(lib, domain).read_text())
    after = module.read_catalog(lib)
    assert dropped not in after.entries and sorted(after.entries) == sorted(changed.entries)
    # An index left from the old bytes is not used for the new ones.
    lib.catalog(domain).write_bytes(lib.catalog(domain).read_bytes() + b"\n")
    assert json.loads(catalog_index.index_path(lib, domain).read_text()) == stale
    assert sorted(module.read_catalog(lib).entries) == sorted(changed.entries)
    assert json.loads(catalog_index.index_path(lib, domain).read_text())["catalog_sha256"] != stale["catalog_sha256"]


def _damages():
    def truncated(text: str) -> str:
        return text[: len(text) // 2]

    def other_version(text: str) -> str:
        return json.dumps({**json.loads(text), "version": -1})

    def other_walk(text: str) -> str:
        return json.dumps({**json.loads(text), "walk": "other"})

    def bad_entry(text: str) -> str:
        obj = json.loads(text)
        obj["entries"][0] = ["/Library/X"]
        return json.dumps(obj)

    def root_not_a_dict(text: str) -> str:
        return json.dumps({**json.loads(text), "root": []})

    return [lambda _t: "", lambda _t: "[]", truncated, other_version, other_walk, bad_entry, root_not_a_dict]


@pytest.mark.parametrize("damage", _damages(), ids=["empty", "a-list", "truncated", "version", "walk", "entry", "root"])
def test_a_damaged_index_is_ignored_and_rewritten(lib, damage):
    parsed = environments.read_catalog(lib)
    index = catalog_index.index_path(lib, "environments")
    good = index.read_text()
    index.write_text(damage(good))
    assert environments.read_catalog(lib) == parsed
    assert json.loads(index.read_text()) == json.loads(good)


def test_an_entry_without_an_attribute_is_a_clear_error(lib):
    hair.read_catalog(lib)
    index = catalog_index.index_path(lib, "hair")
    obj = json.loads(index.read_text())
    prim, attrs = obj["entries"][0]
    del attrs["sidecarJson"]
    index.write_text(json.dumps(obj))
    with pytest.raises(LibraryError, match=r"lacks the attribute assetkit:sidecarJson") as err:
        hair.read_catalog(lib)
    assert prim in err.value.message and str(lib.catalog("hair")) in str(err.value)


def test_an_unwritable_index_only_costs_the_parse(lib):
    index = catalog_index.index_path(lib, "textures")
    index.mkdir(parents=True)  # a folder where the file would go: every write fails
    first = textures.read_catalog(lib)
    assert textures.read_catalog(lib) == first and index.is_dir()


def test_no_layer_no_entries_and_a_bad_walk_is_refused(tmp_path):
    lib = Library(tmp_path / "empty")
    got = catalog_index.read_entries(lib, "hair", "assetId", hair.PRIM)
    assert got.entries == [] and dict(got.root) == {}
    assert not catalog_index.index_path(lib, "hair").exists()
    with pytest.raises(ValueError, match="walk"):
        catalog_index.read_entries(lib, "hair", "assetId", hair.PRIM, walk="breadth")


def test_usd_values_become_plain_python():
    from pxr import Gf, Vt

    assert catalog_index._plain(Gf.Vec3d(0.1, -2.5, 3.0)) == [0.1, -2.5, 3.0]
    assert catalog_index._plain(Gf.Vec2i(3, 4)) == [3, 4]
    assert catalog_index._plain(list(Vt.StringArray(["a", "b"]))) == ["a", "b"]
    assert catalog_index._plain(True) is True and catalog_index._plain("x") == "x"
    assert not catalog_index._is_plain({"v": float("nan")})  # JSON cannot hold it: no index written
    assert not catalog_index._is_plain({"v": object()})


def test_orphans_check_knows_the_index(default_lib, tmp_path):
    from assetkit.qa import run_qa

    dest = tmp_path / "lib"
    shutil.copytree(default_lib.root, dest, ignore=shutil.ignore_patterns("sources"))
    lib = Library(dest)
    for domain, module in DOMAINS:
        module.read_catalog(lib)
        assert catalog_index.index_path(lib, domain).is_file()
    stray = lib.domain_data("hair") / "stray.json"  # the control: an unknown file is reported
    stray.write_text("{}")
    files = {f.file for f in run_qa(lib, rules=["integrity.orphans"]).findings}
    assert "data/hair/stray.json" in files
    assert not [f for f in files if f.endswith(catalog_index.INDEX_NAME)]


def test_sampling_recipes_from_indexed_catalogs_does_not_load_usd(default_lib, tmp_path):
    """With the indexes written, `sample` reads no USD layer: usd-core is never imported."""
    for domain, module in DOMAINS:
        module.read_catalog(default_lib)
        assert catalog_index.index_path(default_lib, domain).is_file()
    code = (
        "import sys\n"
        "from assetkit.api import open_library\n"
        f"open_library({str(default_lib.root)!r}).sample_recipes(50, seed=1, out={str(tmp_path / 'out')!r})\n"
        "print(sorted(m for m in sys.modules if m == 'pxr' or m.startswith('pxr.')))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=_env(), timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip().splitlines()[-1] == "[]"


def _env() -> dict:
    import os

    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    return env


def test_a_textures_ingest_keeps_the_index_its_writer_made(default_lib, tmp_path):
    from assetkit.textures.index import remove_unreferenced

    dest = tmp_path / "lib"
    shutil.copytree(default_lib.root, dest, ignore=shutil.ignore_patterns("sources"))
    lib = Library(dest)
    catalog = textures.read_catalog(lib)
    textures.write_catalog(lib, catalog)  # what a textures ingest does, then its clean-up
    stray = lib.domain_data("textures") / "stray.bin"  # the control: unreferenced, so removed
    stray.write_bytes(b"x")
    removed = remove_unreferenced(lib, catalog)
    assert removed == [stray] and catalog_index.index_path(lib, "textures").is_file()
