"""The static catalog browser: files on disk, and the site in headless Chromium via Playwright."""

from __future__ import annotations

import hashlib
import re
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from assetkit.browse.site import MARKER, build_site, slug
from assetkit.cli import app
from assetkit.errors import BadArgument

SRC = re.compile(r"""(?:src|href)='([^']+)'""")


@pytest.fixture(scope="module")
def site(default_lib, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("browse") / "site"
    build_site(default_lib, out)
    return out


def _tree_hashes(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_site_layout_and_every_reference_resolves(site):
    assert (site / "index.html").is_file() and (site / MARKER).is_file()
    assert (site / "assets" / "browse.js").is_file() and (site / "assets" / "browse.css").is_file()
    pages = sorted((site / "assets" / "pages").glob("*.html"))
    assert len(pages) > 50
    for html_file in [site / "index.html", *pages]:
        text = html_file.read_text()
        assert "http://" not in text and "https://" not in text, html_file  # nothing from a network
        for ref in SRC.findall(text):
            target = ref.split("#", 1)[0]
            if target:
                assert (html_file.parent / target).resolve().is_file(), (html_file.name, ref)


def test_textures_sorted_by_ita_with_buckets(site, default_lib):
    from assetkit.textures.catalog import read_catalog

    entries = read_catalog(default_lib).entries
    index = (site / "index.html").read_text()
    section = index.split("<section id='textures'>", 1)[1].split("</section>", 1)[0]
    keys = re.findall(r"data-key='textures/([^']+)'", section)
    assert sorted(keys) == sorted(entries)
    itas = [entries[k].stats.ita_deg for k in keys]
    assert itas == sorted(itas)
    buckets = re.findall(r"data-bucket='(\d+)'", section)
    assert [int(b) for b in buckets] == [entries[k].stats.monk for k in keys]


def test_asset_page_shows_attributes_and_files(site, default_lib):
    from assetkit.clothing.catalog import read_catalog

    entry = read_catalog(default_lib).sorted_entries("garment")[0]
    page = (site / "assets" / "pages" / f"{slug('clothing/' + entry.asset_id)}.html").read_text()
    assert f"<h1>{entry.asset_id}</h1>" in page
    assert "<th>gender fit</th><td>" + entry.sidecar.gender_fit in page
    for rel, sha in entry.files.items():
        assert rel in page and sha in page
    assert page.count("<img ") >= 3  # albedo, displacement, coverage


def test_rebuild_is_byte_identical_and_replaces(site, default_lib, tmp_path):
    copy = tmp_path / "site"
    shutil.copytree(site, copy)
    (copy / "stale.html").write_text("old")
    build_site(default_lib, copy)
    assert not (copy / "stale.html").exists()
    assert _tree_hashes(copy) == _tree_hashes(site)


def test_refuses_a_folder_that_is_not_a_site(default_lib, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    with pytest.raises(BadArgument, match="not an assetkit site"):
        build_site(default_lib, out)
    assert (out / "notes.txt").read_text() == "keep me"
    r = CliRunner().invoke(app, ["browse", "-L", str(default_lib.root), "--out", str(out)])
    assert r.exit_code == 2 and "not an assetkit site" in r.stderr


def test_empty_library(tmp_path):
    from assetkit.layout import ensure_layout
    from assetkit.library import Library

    lib = Library(tmp_path / "lib")
    ensure_layout(lib)
    result = build_site(lib, tmp_path / "site")
    index = (tmp_path / "site" / "index.html").read_text()
    assert result.sections == {"identity": 0} and "holds no assets" in index
    assert "render recipes cannot be made" in index  # the identity section says what is missing


# --- in the browser ------------------------------------------------------------------------------


def _open(page, url: str) -> dict:
    """Load ``url``, recording console errors, page errors and any request not to a file."""
    seen: dict = {"errors": [], "remote": []}
    page.on("console", lambda m: seen["errors"].append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: seen["errors"].append(str(e)))

    def route(r):
        if not r.request.url.startswith("file://"):
            seen["remote"].append(r.request.url)
            return r.abort()
        return r.continue_()

    page.route("**/*", route)
    page.goto(url)
    page.wait_for_load_state("load")
    return seen


def _broken_images(page) -> list[str]:
    return page.evaluate("Array.from(document.images).filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src)")


def _visible_keys(page, grid: str) -> list[str]:
    return page.eval_on_selector_all(
        f"#{grid} .card", "cs => cs.filter(c => c.offsetParent !== null).map(c => c.dataset.key)"
    )


@pytest.mark.browser
def test_index_in_chromium_loads_every_image_without_errors(site, page):
    seen = _open(page, (site / "index.html").as_uri())
    assert seen["errors"] == [] and seen["remote"] == []
    assert page.evaluate("document.images.length") > 50
    assert _broken_images(page) == []


@pytest.mark.browser
def test_filters_change_what_is_shown(site, page, default_lib):
    from assetkit.textures.catalog import read_catalog

    entries = read_catalog(default_lib).entries
    _open(page, (site / "index.html").as_uri())
    everything = _visible_keys(page, "grid-textures")
    assert len(everything) == len(entries)
    page.select_option("select[data-grid='grid-textures'][data-facet='gender']", "female")
    female = _visible_keys(page, "grid-textures")
    want = sorted(f"textures/{k}" for k, e in entries.items() if e.gender == "female")
    assert sorted(female) == want and 0 < len(female) < len(everything)
    assert page.inner_text("#shown-textures") == f"{len(want)} of {len(entries)} shown"
    bucket = str(entries[female[0].split("/", 1)[1]].stats.monk)
    page.select_option("select[data-grid='grid-textures'][data-facet='bucket']", bucket)
    both = _visible_keys(page, "grid-textures")
    assert both and set(both) <= set(female)
    assert all(entries[k.split("/", 1)[1]].stats.monk == int(bucket) for k in both)
    page.select_option("select[data-grid='grid-textures'][data-facet='gender']", "")
    page.select_option("select[data-grid='grid-textures'][data-facet='bucket']", "")
    assert _visible_keys(page, "grid-textures") == everything
    # Clothing: a category filter hides the other categories' cards and their group headings.
    page.select_option("select[data-grid='grid-clothing'][data-facet='category']", "top")
    shown = _visible_keys(page, "grid-clothing")
    assert shown and all(k.startswith("clothing/top/") for k in shown)
    headings = page.eval_on_selector_all(
        "#grid-clothing h3.group", "hs => hs.filter(h => h.offsetParent !== null).map(h => h.textContent)"
    )
    assert headings == ["garments: top"]


@pytest.mark.browser
def test_asset_page_from_a_card(site, page):
    seen = _open(page, (site / "index.html").as_uri())
    page.click("#grid-poses .card >> nth=0")
    page.wait_for_load_state("load")
    assert "/assets/pages/" in page.url
    assert page.locator("table.attrs th", has_text="stored fps").count() == 1
    assert page.locator("table.files code").count() >= 2
    assert _broken_images(page) == [] and page.evaluate("document.images.length") >= 1
    page.click("text=← Poses")
    page.wait_for_load_state("load")
    assert page.url.endswith("index.html#poses")
    assert seen["errors"] == [] and seen["remote"] == []


def test_environments_and_hair_sections(site, default_lib):
    from assetkit.environments.catalog import read_catalog as read_envs
    from assetkit.hair.catalog import read_catalog as read_hair

    index = (site / "index.html").read_text()
    envs, hair = read_envs(default_lib).sorted_entries(), read_hair(default_lib).sorted_entries()
    assert envs and hair
    for section, entries, attr in (("environments", envs, "env_id"), ("hair", hair, "asset_id")):
        part = index.split(f"<section id='{section}'>", 1)[1].split("</section>", 1)[0]
        keys = re.findall(r"data-key='([^']+)'", part)
        assert keys == [f"{section}/{getattr(e, attr)}" for e in entries]
        assert part.count("<img ") == len(entries)  # each pictured (tone-mapped map, drawn strands)
    e = hair[0]
    page = (site / "assets" / "pages" / f"{slug('hair/' + e.asset_id)}.html").read_text()
    assert f"<th>curves</th><td>{e.stats['curves']}</td>" in page and e.payload in page
    env = envs[0]
    page = (site / "assets" / "pages" / f"{slug('environments/' + env.env_id)}.html").read_text()
    assert f"<th>lighting</th><td>{env.stats.lighting}</td>" in page
    for rel, sha in env.files.items():
        assert rel in page and sha in page
