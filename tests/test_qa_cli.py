"""``assetkit qa``: exit codes, --list-rules, --rules/--skip, --fail-on, report files, and the
HTML report loading in headless Chromium without console errors."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest
from typer.testing import CliRunner

from assetkit.cli import app

from .qa_fixtures import build_clean, copy_library


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    return build_clean(tmp_path_factory.mktemp("qa-cli"))


def run(*args):
    return CliRunner().invoke(app, ["qa", *args], catch_exceptions=False)


def test_list_rules_documents_every_rule():
    from assetkit.qa.rules import all_rules

    r = run("--list-rules")
    assert r.exit_code == 0
    for cls in all_rules():
        assert cls.id in r.stdout


def test_help():
    r = run("--help")
    assert r.exit_code == 0 and "--fail-on" in r.stdout


def test_clean_library_exit_codes_and_reports(clean, tmp_path):
    out, js = tmp_path / "r.html", tmp_path / "r.json"
    r = run("-L", str(clean.root), "--out", str(out), "--json-out", str(js))
    assert r.exit_code == 0, r.stdout + r.stderr
    assert "failed" in r.stdout and "could-not-check" in r.stdout  # the summary table
    obj = json.loads(js.read_text())
    assert obj["summary"]["poses"] == {"failed": 0, "could-not-check": 0, "warning": 0}
    assert out.read_text().startswith("<!DOCTYPE html>")
    # no warning either: --fail-on warning passes (the validators run: both rules are selected)
    r = run("-L", str(clean.root), "--rules", "usd.core,usd.nvidia", "--fail-on", "warning")
    assert r.exit_code == 0, r.stdout + r.stderr


def test_findings_exit_1_and_json_to_stdout(clean, tmp_path):
    lib = copy_library(clean, tmp_path / "lib")
    next((lib.root / "data/poses/hands").glob("*.npy")).unlink()
    r = run("-L", str(lib.root), "--skip", "usd,coverage", "--json-out", "-")
    assert r.exit_code == 1
    obj = json.loads(r.stdout)
    assert [f["rule"] for f in obj["findings"] if f["outcome"] == "failed"] == ["integrity.present"]
    assert "finding(s) at or above --fail-on error" in r.stderr
    flag = run("-L", str(lib.root), "--skip", "usd,coverage", "--json")  # the convention every command keeps
    assert flag.exit_code == 1 and flag.stdout == r.stdout


def test_could_not_make_report_exits_2(tmp_path):
    r = run("-L", str(tmp_path / "nothing"))
    assert r.exit_code == 2 and "error:" in r.stderr
    r = run("--rules", "nope", "-L", str(tmp_path))
    assert r.exit_code == 2 and "unknown QA rule" in r.stderr
    r = run("--fail-on", "info", "-L", str(tmp_path))
    assert r.exit_code == 2


# --- the HTML report in a browser --------------------------------------------------------
_PROBE = """<script>
window.__errs = [];
window.addEventListener('error', function (e) {
  window.__errs.push((e.message || ('resource failed: ' + ((e.target && (e.target.src || e.target.href)) || '?'))));
}, true);
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var broken = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); }).length;
  var p = document.createElement('pre');
  p.id = 'qa-probe';
  p.textContent = 'PROBE images=' + imgs.length + ' broken=' + broken + ' errors=' + window.__errs.length +
                  ' ' + window.__errs.join(' | ');
  document.body.appendChild(p);
});
</script>"""


def test_html_report_loads_in_chromium(clean, tmp_path):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("Chromium is not installed (Debian: apt-get install chromium); .ci/run installs it")
    lib = copy_library(clean, tmp_path / "lib")
    next((lib.root / "data/textures/face/m02").glob("albedo-*")).unlink()  # findings in the tables too
    out = tmp_path / "report.html"
    r = run("-L", str(lib.root), "--skip", "usd", "--out", str(out))
    assert r.exit_code == 1
    page = out.read_text()
    # The probe is added to a copy: the report itself has no script (its CSP allows none).
    probed = tmp_path / "probed.html"
    probed.write_text(
        page.replace("default-src 'none';", "default-src 'none'; script-src 'unsafe-inline';").replace(
            "<head>", "<head>" + _PROBE, 1
        )
    )
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.run(
            [
                chromium,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                f"--user-data-dir={profile}",
                "--enable-logging=stderr",
                "--v=0",
                "--virtual-time-budget=5000",
                "--dump-dom",
                probed.as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
    dom = proc.stdout
    console = [line for line in proc.stderr.splitlines() if "CONSOLE" in line]
    assert console == [], console
    m = re.search(r"PROBE images=(\d+) broken=(\d+) errors=(\d+)", dom)
    assert m, proc.stderr[-2000:]
    images, broken, errors = map(int, m.groups())
    assert images >= 5 and broken == 0 and errors == 0, m.group(0)
    assert 'id="summary"' in dom and "could-not-check" in dom and "integrity.present" in dom


def test_docs_list_every_rule():
    from assetkit.qa.rules import rules_markdown

    page = (Path(__file__).resolve().parents[1] / "docs" / "qa-rules.md").read_text()
    assert rules_markdown() in page


def test_html_is_self_contained_and_reproducible(clean, tmp_path):
    from assetkit.qa import run_qa
    from assetkit.qa.report_html import report_to_html

    report = run_qa(clean, skip=["usd"])
    page = report_to_html(report)
    assert page == report_to_html(run_qa(clean, skip=["usd"]))
    srcs = re.findall(r'src="([^"]*)"', page)
    assert len(srcs) >= 5 and all(s.startswith("data:image/") for s in srcs)
    assert "http://" not in page.replace("http://www.w3.org", "") and "https://" not in page
    assert "<script" not in page
    assert page.count('title="face/m') == 10 and page.count('title="body/m') == 10  # swatch strips
    assert 'id="summary"' in page and "Monk Skin Tone buckets" in page and "Pose classes" in page
