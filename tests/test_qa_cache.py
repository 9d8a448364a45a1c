"""QA's check-result cache (assetkit.qa.checkcache) on copies of the embedded default library:
a warm report is the same bytes as a cold one, and every change that can change a result (a
file's content, a check's version, a threshold, the cache file itself) makes the check run again."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from assetkit import schema
from assetkit.errors import AssetkitWarning
from assetkit.findings import Finding
from assetkit.library import Library
from assetkit.qa import run_qa
from assetkit.qa.checkcache import cache_path, findings_from_json, findings_to_json, module_params, package_versions
from assetkit.qa.report_html import report_to_html
from assetkit.qa.report_json import report_to_json
from tests.image_fixtures import write_image
from tests.qa_fixtures import hide_change_from_stat, plant_store_values, trust_stats_soon

# The rules whose content checks are cached (with integrity.sha256, which reports changed files).
CACHED = ["textures.maps", "environments.maps", "poses.finite", "poses.joint-limits", "clothing.checks"]


@pytest.fixture
def lib(default_lib, tmp_path) -> Library:
    """A copy of the default library without QA's caches (other tests' QA runs leave them there)."""
    dest = tmp_path / "lib"
    shutil.copytree(default_lib.root, dest, ignore=shutil.ignore_patterns("sources"))
    shutil.rmtree(dest / "data" / "qa", ignore_errors=True)
    return Library(dest)


def _counts(report) -> tuple[int, int]:
    return report.checked_items, report.cached_checks


def _entries(lib: Library) -> dict[str, dict]:
    return json.loads(cache_path(lib).read_text())["checks"]


def _replace_in_layer(lib: Library, domain: str, old: str, new: str) -> None:
    layer = lib.catalog(domain)
    text = layer.read_text()
    assert old in text, old
    layer.write_text(text.replace(old, new))


def _swap_albedo(lib: Library, texture_id: str, pixels: np.ndarray) -> str:
    """Replace a stored albedo's content and record its new sha256 in the catalog (as a re-ingest
    at the same path would): only the content hash tells the cache the set changed."""
    from assetkit.hashing import sha256_file
    from assetkit.textures.catalog import read_catalog

    m = read_catalog(lib).entries[texture_id].maps["albedo"]
    path = lib.root / m.file
    assert path.suffix == ".png"
    os.unlink(path)
    write_image(path, pixels)
    _replace_in_layer(
        lib, "textures", f'maps:albedo:sha256 = "{m.sha256}"', f'maps:albedo:sha256 = "{sha256_file(path)}"'
    )
    return m.file


def _plant_defects(lib: Library) -> None:
    """Findings every cached check produces: NaN and an over-limit joint in the store, an
    all-black albedo, an environment whose catalogued statistic disagrees with its map."""
    from assetkit.environments.catalog import read_catalog as read_envs
    from assetkit.poses.catalog import read_catalog as read_poses

    seqs = sorted(read_poses(lib).sequences)
    plant_store_values(lib, seqs[0], "pose", slice(0, 3), slice(3, 6), np.nan)
    plant_store_values(lib, seqs[1], "pose", slice(1, 2), slice(48, 51), 3.0)  # a wrist at 5.2 rad
    _swap_albedo(lib, "face/f01_0", np.zeros((256, 256, 3), np.uint8))
    env = read_envs(lib).sorted_entries()[0]
    mean = env.stats.mean_luminance
    _replace_in_layer(lib, "environments", f"meanLuminance = {mean!r}", f"meanLuminance = {mean * 2!r}")


def test_warm_report_is_the_same_bytes_as_cold(lib):
    _plant_defects(lib)
    cold = run_qa(lib)
    assert cache_path(lib).is_file()
    warm = run_qa(lib)
    assert report_to_json(warm) == report_to_json(cold)
    assert report_to_html(warm) == report_to_html(cold)
    # every cached check found something, so the cache holds findings, not just "passed"
    assert {f.rule for f in cold.findings} >= {
        "textures.maps",
        "environments.maps",
        "poses.finite",
        "poses.joint-limits",
    }
    assert cold.checked_items == warm.cached_checks > 40 and warm.checked_items == 0
    # and without the cache, the same report
    off = run_qa(lib, use_check_cache=False)
    assert report_to_json(off) == report_to_json(cold) and _counts(off) == (cold.checked_items, 0)


def test_a_changed_store_column_is_scanned_again(lib):
    from assetkit.poses.catalog import read_catalog

    assert not run_qa(lib, CACHED).findings
    seq = sorted(read_catalog(lib).sequences)[2]
    plant_store_values(lib, seq, "trans", slice(0, 2), slice(0, 1), np.inf)
    found = run_qa(lib, ["poses.finite"]).findings
    assert [(f.asset, f.message) for f in found] == [
        (seq, f"2 of {read_catalog(lib).sequences[seq].store.count} frames hold NaN or Inf")
    ]


def test_a_texture_set_with_new_content_is_checked_again(lib):
    first = run_qa(lib, ["textures.maps"])
    assert first.findings == [] and first.checked_items == 40
    _swap_albedo(lib, "face/f02_1", np.zeros((256, 256, 3), np.uint8))
    again = run_qa(lib, ["textures.maps", "integrity.sha256"])
    assert _counts(again) == (1, 39)
    [f] = again.findings
    assert (f.rule, f.asset, f.outcome) == ("textures.maps", "face/f02_1", "failed") and "black" in f.message


def test_cached_measurements_are_compared_with_the_current_catalog(lib):
    """The environment check caches its measurement, not pass/fail: a catalog edited after the
    cache was written is still compared with the map's real statistics."""
    from assetkit.environments.catalog import read_catalog

    assert run_qa(lib, ["environments.maps"]).findings == []
    env = read_catalog(lib).sorted_entries()[1]
    share = env.stats.dominant_share
    _replace_in_layer(lib, "environments", f"dominantShare = {share!r}", f"dominantShare = {share + 0.5!r}")
    report = run_qa(lib, ["environments.maps"])
    assert report.checked_items == 0
    [f] = report.findings
    assert (f.asset, f.check) == (env.env_id, "dominant_share") and "recomputed" in f.message


def test_a_bumped_check_version_runs_that_check_again(lib, monkeypatch):
    cold = run_qa(lib, CACHED)
    monkeypatch.setitem(schema.QA_CHECK_VERSIONS, "textures.maps", schema.QA_CHECK_VERSIONS["textures.maps"] + 1)
    again = run_qa(lib, CACHED)
    assert _counts(again) == (40, cold.checked_items - 40)
    assert report_to_json(again) == report_to_json(cold)
    # the old version's entries are dropped, not kept beside the new ones
    assert len(_entries(lib)["textures.maps"]) == 40


@pytest.mark.parametrize(
    ("module", "name", "value", "rule"),
    [
        ("assetkit.qa.pose_rules", "JOINT_LIMITS", np.full(54, 0.05), "poses.joint-limits"),
        ("assetkit.environments.latlong", "MIN_WIDTH", 1 << 14, "environments.maps"),
        ("assetkit.textures.mask", "GUTTER_BLACK", 0.999, "textures.maps"),
    ],
)
def test_a_changed_threshold_runs_the_check_again_with_it(lib, monkeypatch, module, name, value, rule):
    import importlib

    assert not [f for f in run_qa(lib, CACHED).findings if f.rule == rule]
    monkeypatch.setattr(importlib.import_module(module), name, value)
    report = run_qa(lib, CACHED)
    assert report.checked_items > 0
    assert [f for f in report.findings if f.rule == rule], f"{module}.{name} = {value} found nothing"


def test_module_params_follow_every_constant(monkeypatch):
    from assetkit.textures import imageio, mask

    before = module_params(imageio, mask)
    assert before["assetkit.textures.imageio.STATS_MAX_PIXELS"] == imageio.STATS_MAX_PIXELS
    assert "assetkit.textures.imageio.read_full" not in before  # functions are not parameters
    json.dumps(before)  # JSON-ready
    monkeypatch.setattr(imageio, "STATS_MAX_PIXELS", imageio.STATS_MAX_PIXELS + 1)
    after = module_params(imageio, mask)
    assert (
        after["assetkit.textures.imageio.STATS_MAX_PIXELS"] == before["assetkit.textures.imageio.STATS_MAX_PIXELS"] + 1
    )
    assert {k: v for k, v in after.items() if "STATS_MAX_PIXELS" not in k} == {
        k: v for k, v in before.items() if "STATS_MAX_PIXELS" not in k
    }


@pytest.mark.parametrize(
    ("content", "warned"),
    [
        (b"{not json", "cannot be read"),
        (b"\xff\xfe\x00", "cannot be read"),
        (b"[1, 2]", "is not a JSON object"),
        (json.dumps({"version": schema.QA_CHECK_CACHE_VERSION, "checks": [1]}).encode(), "no valid 'checks'"),
        (json.dumps({"version": schema.QA_CHECK_CACHE_VERSION + 1, "checks": {}}).encode(), None),
    ],
)
def test_a_damaged_or_foreign_cache_is_checked_again_and_rewritten(lib, content, warned):
    cold = run_qa(lib, CACHED)
    cache_path(lib).write_bytes(content)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        again = run_qa(lib, CACHED)
    messages = [str(w.message) for w in caught if issubclass(w.category, AssetkitWarning)]
    if warned is None:  # another assetkit's cache: rebuilt without a word
        assert messages == []
    else:
        [m] = messages
        assert warned in m and str(cache_path(lib)) in m and "every check runs again" in m
    assert _counts(again) == (cold.checked_items, 0)
    assert report_to_json(again) == report_to_json(cold)
    assert _counts(run_qa(lib, CACHED)) == (0, cold.checked_items)  # rewritten


def test_an_unreadable_cache_path_warns_and_costs_only_speed(lib):
    cold = run_qa(lib, CACHED, use_check_cache=False)
    cache_path(lib).mkdir(parents=True)  # a folder where the cache file belongs: unreadable, unwritable
    with pytest.warns(AssetkitWarning, match="cannot be read"):
        again = run_qa(lib, CACHED)
    assert report_to_json(again) == report_to_json(cold) and cache_path(lib).is_dir()


def test_damaged_entries_are_checked_again(lib):
    cold = run_qa(lib, CACHED)
    obj = json.loads(cache_path(lib).read_text())
    for check, entries in obj["checks"].items():
        key = sorted(entries)[0]
        entries[key] = {"poses.store-scan": [[1, 2]], "environments.maps": {"stats": {}}}.get(check, [["x"]])
    cache_path(lib).write_text(json.dumps(obj))
    again = run_qa(lib, CACHED)
    assert _counts(again) == (len(obj["checks"]), cold.checked_items - len(obj["checks"]))
    assert report_to_json(again) == report_to_json(cold)


def test_rehash_bypasses_the_cache_and_refreshes_it(lib, monkeypatch):
    trust_stats_soon(monkeypatch)
    cold = run_qa(lib, CACHED)
    # bit rot: the stat is unchanged, so neither the hash cache nor the check cache can see it
    from assetkit.textures.catalog import read_catalog

    rel = read_catalog(lib).entries["body/b03_0"].maps["albedo"].file
    path = lib.root / rel
    data = bytearray(path.read_bytes())
    data[-20] ^= 0xFF
    path.write_bytes(bytes(data))
    hide_change_from_stat(lib, rel)
    assert report_to_json(run_qa(lib, CACHED)) == report_to_json(cold)
    rehashed = run_qa(lib, CACHED + ["integrity.sha256"], rehash=True)
    assert rehashed.cached_checks == 0 and rehashed.cached_hashes == 0
    assert {(f.rule, f.file) for f in rehashed.findings} == {
        ("integrity.sha256", rel),
        ("textures.maps", rel),  # could not check: the map changed
    }
    # the rewritten cache serves the next run
    assert run_qa(lib, CACHED).checked_items == 0


def test_rehash_of_some_rules_keeps_the_other_checks_entries(lib, monkeypatch):
    from assetkit.cli import app

    trust_stats_soon(monkeypatch)
    cold = run_qa(lib, CACHED)
    before = _entries(lib)
    r = CliRunner().invoke(app, ["qa", "--library", str(lib.root), "--rules", "textures.maps", "--rehash"])
    assert r.exit_code == 0, r.output
    assert "content checks: 40 items checked, 0 results" in r.stdout
    assert _entries(lib) == before  # the same results, and the other checks' entries kept
    warm = run_qa(lib, CACHED)
    assert _counts(warm) == (0, cold.checked_items)
    # and the hash cache kept the digests of the files it did not hash again
    assert warm.hashed_files == 0


def test_a_locked_or_unwritable_library_is_checked_the_same_without_a_cache(lib, monkeypatch):
    """A library another process is writing, or one that cannot be written, is checked the same;
    only the speed-up is lost."""
    import assetkit.qa.checkcache as cc

    cold = run_qa(lib, CACHED, use_check_cache=False)
    with lib.lock(timeout=0):  # another writer holds the lock: the cache is not written
        locked = run_qa(lib, CACHED)
    assert not cache_path(lib).exists() and report_to_json(locked) == report_to_json(cold)

    def refuse(*_args, **_kwargs):
        raise PermissionError(13, "Read-only file system")

    monkeypatch.setattr(cc, "atomic_write_text", refuse)
    assert report_to_json(run_qa(lib, CACHED)) == report_to_json(cold)
    assert not cache_path(lib).exists()


def test_entries_of_a_retired_check_are_dropped(lib):
    run_qa(lib, CACHED)
    obj = json.loads(cache_path(lib).read_text())
    obj["checks"]["textures.retired-check"] = {"0" * 64: []}
    cache_path(lib).write_text(json.dumps(obj))
    assert run_qa(lib, ["poses.finite"]).checked_items == 0
    entries = _entries(lib)
    assert "textures.retired-check" not in entries and set(entries) == set(obj["checks"]) - {"textures.retired-check"}


def test_library_qa_can_leave_the_check_cache_alone(lib):
    from assetkit.api import open_library

    api = open_library(lib.root)
    off = api.qa(CACHED, use_check_cache=False)
    assert off.checked_items > 40 and not cache_path(lib).exists()
    assert api.qa(CACHED).checked_items == off.checked_items and cache_path(lib).is_file()
    assert api.qa(CACHED).cached_checks == off.checked_items


def test_stale_entries_are_dropped_and_other_checks_kept(lib):
    run_qa(lib, CACHED)
    obj = json.loads(cache_path(lib).read_text())
    obj["checks"]["textures.maps"]["0" * 64] = []
    cache_path(lib).write_text(json.dumps(obj))
    run_qa(lib, ["textures.maps"])  # only the texture check runs
    entries = _entries(lib)
    assert "0" * 64 not in entries["textures.maps"] and len(entries["textures.maps"]) == 40
    assert entries["poses.store-scan"] == obj["checks"]["poses.store-scan"]  # untouched


def test_cli_reports_the_cache_and_warns_about_a_damaged_one(lib):
    from assetkit.cli import app

    runner = CliRunner()
    args = ["qa", "--library", str(lib.root), "--rules", ",".join(CACHED)]
    items = run_qa(lib, CACHED, use_check_cache=False).checked_items  # sets, maps, segments, assets
    assert items > 40
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    assert f"content checks: {items} items checked, 0 results from the check cache" in r.stdout
    r = runner.invoke(app, args)
    assert f"content checks: 0 items checked, {items} results from the check cache" in r.stdout
    cache_path(lib).write_text("{")
    r = runner.invoke(app, args)
    assert r.exit_code == 0 and "warning: QA check cache" in r.stderr and "every check runs again" in r.stderr
    r = runner.invoke(app, [*args, "--rehash"])
    assert r.exit_code == 0 and f"content checks: {items} items checked, 0 results" in r.stdout


_text = st.text(max_size=20)


@given(st.lists(st.tuples(_text, _text, _text, _text, _text), max_size=5))
def test_findings_round_trip_through_json(rows):
    findings = [
        Finding("textures", "textures.maps", asset, "/lib/" + file, check, "failed", "error", message)
        for asset, file, check, message, _ in rows
    ]
    back = findings_from_json(json.loads(json.dumps(findings_to_json(findings, "/lib/"))))
    assert back == [dataclasses.replace(f, file=f.file[len("/lib/") :]) for f in findings]
    with pytest.raises((TypeError, ValueError)):
        findings_from_json([["too", "short"]])
    with pytest.raises((TypeError, ValueError)):
        findings_from_json({"not": "a list"})


def test_paths_in_cached_findings_are_relative(lib):
    _swap_albedo(lib, "face/f01_0", np.zeros((256, 256, 3), np.uint8))
    run_qa(lib, ["textures.maps"])
    text = cache_path(lib).read_text()
    assert "black" in text and str(lib.root) not in text  # the finding is cached, with no absolute path


def test_a_changed_region_mask_rechecks_only_the_sets_it_masks(tmp_path):
    """A set masked by the library's region mask depends on that mask's content: a new mask
    (recorded in the catalog, as a re-ingest with another --face-mask would) re-checks it, while
    a set with its own mask map keeps its cached result."""
    from assetkit.hashing import sha256_file
    from assetkit.ingest import IngestOptions, ingest
    from assetkit.textures.catalog import read_catalog
    from tests.texture_fixtures import skin8

    root = tmp_path / "src"
    write_image(root / "face" / "m_albedo.png", skin8((200, 150, 120), 16, seed=1))
    mask = np.zeros((16, 16, 1), np.uint8)
    mask[:, :8] = 255
    write_image(root / "face" / "m_mask.png", mask)
    write_image(root / "face" / "r_albedo.png", skin8((190, 140, 110), 16, seed=2))
    region = np.zeros((4, 4, 1), np.uint8)
    region[:, :2] = 255
    write_image(tmp_path / "face_mask.png", region)
    lib = Library(tmp_path / "lib")
    assert ingest(lib, [root], IngestOptions(face_mask=tmp_path / "face_mask.png")).ok
    cold = run_qa(lib, ["textures.maps"])
    assert _counts(cold) == (2, 0) and cold.findings == []
    assert _counts(run_qa(lib, ["textures.maps"])) == (0, 2)

    file, old = read_catalog(lib).region_masks["face"]
    write_image(lib.root / file, np.zeros((4, 4, 1), np.uint8))  # selects nothing: the set fails
    _replace_in_layer(lib, "textures", f'"{old}"', f'"{sha256_file(lib.root / file)}"')
    again = run_qa(lib, ["textures.maps"])
    assert _counts(again) == (1, 1)
    [f] = again.findings
    assert f.asset == "face/r" and f.outcome == "failed" and "selects no pixels" in f.message


def test_whether_a_layer_opens_is_cached_by_its_content(lib):
    assert run_qa(lib, ["usd.core"]).findings == []
    assert run_qa(lib, ["usd.core"]).cached_checks == len(list((lib.root / "catalogs").glob("*.usda")))
    lib.catalog("hair").write_text("#usda 1.0\n( not usd")
    broken = run_qa(lib, ["usd.core"])
    assert broken.checked_items == 1  # only the changed layer is opened again
    assert [(f.file, f.outcome) for f in broken.findings] == [
        ("catalogs/hair.usda", "could-not-check"),
        ("catalogs/library.usda", "could-not-check"),  # composes the hair layer
    ]
    again = run_qa(lib, ["usd.core"])
    assert again.checked_items == 0 and report_to_json(again) == report_to_json(broken)


def test_the_layers_that_open_are_looked_up_once_per_run(lib, monkeypatch):
    """One check-cache look-up for all layers (their parameters, a hash of the rule's module
    and usd-core's version, worked out once), whether the results are cached or not."""
    from assetkit.qa.checkcache import CheckCache
    from assetkit.qa.usd_rules import OPENS_CHECK

    real = CheckCache.partition
    calls = []

    def counted(self, check, items, *a, **k):
        items = list(items)
        if check == OPENS_CHECK:
            calls.append(items)
        return real(self, check, items, *a, **k)

    monkeypatch.setattr(CheckCache, "partition", counted)
    layers = sorted(p.relative_to(lib.root).as_posix() for p in (lib.root / "catalogs").glob("*.usda"))
    for _ in range(2):  # opened, then from the cache
        calls.clear()
        run_qa(lib, ["usd.core", "usd.nvidia"])  # both validators ask whether each layer opens
        assert len(calls) == 1 and sorted(calls[0]) == layers


# --- what else a result depends on: decoders, code, the store scan's shape --------------------


@pytest.mark.parametrize(
    ("package", "rechecked", "kept"),
    [("OpenImageIO", "textures.maps", "poses.finite"), ("pymeshlab", "clothing.checks", "textures.maps")],
)
def test_an_upgraded_decoder_rechecks_what_it_decodes(lib, monkeypatch, package, rechecked, kept):
    from importlib import metadata

    run_qa(lib, CACHED)
    real = metadata.version
    monkeypatch.setattr(metadata, "version", lambda name: "999.0" if name == package else real(name))
    assert run_qa(lib, [kept]).checked_items == 0
    again = run_qa(lib, [rechecked])
    assert again.checked_items > 0 and again.cached_checks == 0


def test_package_versions_name_an_absent_package():
    from importlib import metadata

    assert package_versions("numpy", "no-such-package-assetkit") == {
        "numpy": metadata.version("numpy"),
        "no-such-package-assetkit": "not installed",
    }


def test_an_edited_check_module_rechecks_without_a_version_bump(lib, monkeypatch, tmp_path):
    """An editable install keeps assetkit's version: the key carries the sha256 of the source of
    the modules that implement each check, so an edit (here to a copy of assetkit.textures.mask,
    put in its place) re-checks only what that module implements."""
    from assetkit.textures import mask

    cold = run_qa(lib, CACHED)
    edited = tmp_path / "mask.py"
    edited.write_text(open(mask.__file__).read() + "\n# an edit that changes no constant\n")
    monkeypatch.setattr(mask, "__file__", str(edited))
    again = run_qa(lib, CACHED)
    assert _counts(again) == (40, cold.checked_items - 40)  # the 40 texture sets, nothing else
    assert report_to_json(again) == report_to_json(cold)


def test_the_scan_writes_no_worst_joint_as_minus_two(lib):
    """Every sequence of the clean library is within the limits: its cached row is
    ``[0, 0, NO_WORST_JOINT, 0.0]``, the shape the entry check accepts."""
    from assetkit.qa.pose_rules import NO_WORST_JOINT

    run_qa(lib, ["poses.finite"])
    rows = [row for entry in _entries(lib)["poses.store-scan"].values() for row in entry]
    assert rows and all(row == [0, 0, NO_WORST_JOINT, 0.0] for row in rows)
    assert NO_WORST_JOINT == -2


BAD_ROWS = [
    [0, 5, 999, 9.0],  # a joint index past the last joint (IndexError in joint-limits)
    [0, 5, -7, 9.0],  # a negative index that would name a wrong joint
    [0, 2**70, 3, 9.0],  # more frames than the sequence has (and int64 overflow)
    [2**70, 0, -2, 0.0],
    [-1, 0, -2, 0.0],
    [0, 0, 3, 9.0],  # a worst joint with no frame over a limit
    [0, 5, -2, 9.0],  # frames over a limit with no worst joint
    [0, 5, 3, float("nan")],
    [0, 5, 3, -1.0],
    [0, 0, -2, 1.0],  # an angle with nothing over the limit
    [0, 5, 3, "9"],
    [0, 5, 3, True],
]


@pytest.mark.parametrize("row", BAD_ROWS, ids=[json.dumps(r) for r in BAD_ROWS])
def test_a_cached_scan_row_out_of_range_is_rejected(row):
    from assetkit.qa.pose_rules import _scan_from_json

    with pytest.raises((TypeError, ValueError)):
        _scan_from_json([row], [100])
    assert _scan_from_json([[3, 5, 3, 9.0], [0, 0, -2, 0.0], [1, 1, -1, float("inf")]], [100, 10, 1]) == [
        (3, 5, 3, 9.0),
        (0, 0, -2, 0.0),
        (1, 1, -1, float("inf")),  # a store holding Inf: its worst angle is Inf
    ]


@pytest.mark.parametrize("row", [[0, 5, 999, 9.0], [0, 5, -7, 9.0], [0, 2**70, 3, 9.0]])
def test_a_damaged_scan_entry_is_scanned_again(lib, row):
    cold = run_qa(lib, ["poses.finite", "poses.joint-limits"])
    obj = json.loads(cache_path(lib).read_text())
    entries = obj["checks"]["poses.store-scan"]
    key = sorted(entries)[0]
    entries[key][0] = row
    cache_path(lib).write_text(json.dumps(obj))
    again = run_qa(lib, ["poses.finite", "poses.joint-limits"])
    assert _counts(again) == (1, len(entries) - 1)
    assert report_to_json(again) == report_to_json(cold)


def test_with_the_check_cache_off_no_file_is_hashed_for_a_key(lib):
    """The store scan hashes the segments' columns (1.4 GB for the paper library) only for its
    keys, and the clothing check only hashes an asset's folder for its: with the cache off,
    neither hashes anything beyond what the rule itself verifies."""
    from assetkit.clothing.catalog import read_catalog, referenced_files

    off = run_qa(lib, ["poses.finite", "poses.joint-limits"], use_check_cache=False)
    assert off.checked_items > 0 and off.hashed_files + off.cached_hashes == 0
    catalog = read_catalog(lib)
    referenced = {rel for _, rel, _ in referenced_files(lib, catalog)}
    folder = catalog.sorted_entries()[0].data_dir
    (lib.path(folder) / "files" / "notes.txt").write_text("not catalogued, but in the folder the check reads")
    off = run_qa(lib, ["clothing.checks"], use_check_cache=False)
    assert off.hashed_files + off.cached_hashes == len(referenced)
    assert not cache_path(lib).exists()
    on = run_qa(lib, ["clothing.checks"])
    assert on.hashed_files + on.cached_hashes == len(referenced) + 1  # every file of each folder, for the keys


# --- the hash cache's stat rule ---------------------------------------------------------------


def _rewrite_keeping_size_and_mtime(path) -> None:
    st_ = path.stat()
    data = bytearray(path.read_bytes())
    data[-20] ^= 0xFF
    with open(path, "r+b") as fh:  # in place: same inode, same size
        fh.write(bytes(data))
    os.utime(path, ns=(st_.st_atime_ns, st_.st_mtime_ns))
    assert path.stat().st_size == st_.st_size and path.stat().st_mtime_ns == st_.st_mtime_ns


def test_an_in_place_rewrite_keeping_size_and_mtime_is_hashed_again(lib, monkeypatch):
    from assetkit.textures.catalog import read_catalog

    trust_stats_soon(monkeypatch)
    rules = ["integrity.sha256", "textures.maps"]
    cold = run_qa(lib, rules)
    assert cold.findings == [] and cold.hashed_files > 0
    warm = run_qa(lib, rules)
    assert warm.hashed_files == 0 and warm.cached_hashes == cold.hashed_files
    rel = read_catalog(lib).entries["body/b03_0"].maps["albedo"].file
    _rewrite_keeping_size_and_mtime(lib.root / rel)
    report = run_qa(lib, rules)
    assert report.hashed_files == 1  # its ctime moved: the digest is not taken from the cache
    assert {(f.rule, f.file) for f in report.findings} == {("integrity.sha256", rel), ("textures.maps", rel)}


def test_a_file_changed_just_before_its_stat_is_not_trusted_next_time(lib, monkeypatch):
    """A stat taken within RACY_NS of the file's change is not recorded: the file could still
    change within the filesystem's timestamp granularity without its stat showing it."""
    from assetkit import file_stat
    from assetkit.qa.hashcache import cache_path as hash_cache_path

    monkeypatch.setattr(file_stat, "RACY_NS", 3_600 * 10**9)  # everything written in the last hour
    first = run_qa(lib, ["integrity.sha256"])
    assert first.hashed_files > 0
    assert json.loads(hash_cache_path(lib).read_text())["files"] == {}
    assert run_qa(lib, ["integrity.sha256"]).hashed_files == first.hashed_files
    monkeypatch.setattr(file_stat, "RACY_NS", 0)
    run_qa(lib, ["integrity.sha256"])
    assert run_qa(lib, ["integrity.sha256"]).hashed_files == 0


# --- what each check reads -------------------------------------------------------------------


def test_a_changed_garment_sidecar_value_rechecks_that_garment(lib):
    from assetkit.clothing.catalog import read_catalog
    from assetkit.clothing.categories import GARMENT

    cold = run_qa(lib, ["clothing.checks"])
    garment = next(e for e in read_catalog(lib).sorted_entries() if e.kind == GARMENT)
    assert garment.sidecar.displacement_midlevel == 0.5
    text = lib.catalog("clothing").read_text()
    old = f'"displacement_midlevel": 0.5, "displacement_scale": {garment.sidecar.displacement_scale!r}'
    i = text.index(f'"name": "{garment.sidecar.name}"')
    j = text.rindex(old, 0, i)
    lib.catalog("clothing").write_text(text[:j] + old.replace("0.5", "0.25", 1) + text[j + len(old) :])
    assert read_catalog(lib).entries[garment.asset_id].sidecar.displacement_midlevel == 0.25
    again = run_qa(lib, ["clothing.checks"])
    assert _counts(again) == (1, cold.checked_items - 1)


def test_a_second_mesh_in_an_accessory_folder_rechecks_it(lib):
    from assetkit.clothing import paths as clothing_paths
    from assetkit.clothing.catalog import read_catalog
    from assetkit.clothing.categories import GARMENT

    cold = run_qa(lib, ["clothing.checks"])
    acc = next(e for e in read_catalog(lib).sorted_entries() if e.kind != GARMENT)
    folder = lib.path(clothing_paths.files_dir(acc.data_dir))
    [mesh] = [p for p in folder.iterdir() if p.stem == "mesh"]
    (folder / ("mesh.obj" if mesh.suffix != ".obj" else "mesh.ply")).write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    again = run_qa(lib, ["clothing.checks"])
    assert _counts(again) == (1, cold.checked_items - 1)
    [f] = again.findings
    assert (f.asset, f.outcome) == (acc.asset_id, "failed") and "2 mesh files" in f.message


def test_an_environment_map_with_new_content_is_measured_again(lib):
    import OpenImageIO as oiio

    from assetkit.environments.catalog import read_catalog
    from assetkit.environments.latlong import write_map
    from assetkit.hashing import sha256_file

    cold = run_qa(lib, ["environments.maps"])
    env = read_catalog(lib).sorted_entries()[0]
    path = lib.root / env.map_file
    old_sha = env.files[env.map_file]
    rgb = oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)[..., :3]
    os.unlink(path)
    write_map(path, rgb * 2.0, "float")  # twice as bright: the catalogued statistics no longer hold
    _replace_in_layer(lib, "environments", old_sha, sha256_file(path))
    again = run_qa(lib, ["environments.maps"])
    assert _counts(again) == (1, cold.checked_items - 1)
    assert {(f.asset, f.check) for f in again.findings} >= {(env.env_id, "mean_luminance")}
