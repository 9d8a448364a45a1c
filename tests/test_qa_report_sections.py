"""What the QA report's sections show: clothing pictures, identity figures, pose-class galleries,
expression scale, ids that never wrap mid-word; the recipes-ready rule; the report in Chromium."""

from __future__ import annotations

import base64
import io
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from assetkit.qa.coverage import nice_ceiling
from assetkit.qa.report_html import _breakable, report_to_html
from assetkit.qa.run import run_qa

from .qa_fixtures import copy_library


@pytest.fixture(scope="module")
def default_report(default_lib):
    report = run_qa(default_lib, skip=["usd"])
    return report, report_to_html(report)


def _section(page: str, cat: str) -> str:
    return page.split(f'<section id="cat-{cat}">', 1)[1].split("</section>", 1)[0]


def _png(uri: str) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(uri.split(",", 1)[1]))).convert("RGB"))


@pytest.mark.parametrize(
    "x, want", [(0.1216, 0.125), (1.0, 1.0), (0.0, 1.0), (7.0, 8.0), (0.0009, 0.001), (2.6, 3.0), (float("nan"), 1.0)]
)
def test_nice_ceiling(x, want):
    assert nice_ceiling(x) == pytest.approx(want)


def test_breakable_wraps_only_at_separators():
    assert _breakable("usd.nvidia/a_b-c") == "usd.<wbr>nvidia/<wbr>a_<wbr>b-<wbr>c"
    assert _breakable("<x>") == "&lt;x&gt;"


def test_clothing_section_has_every_garment_and_accessory_pictured(default_report, default_lib):
    from assetkit.clothing.catalog import read_catalog

    _, page = default_report
    sec = _section(page, "clothing")
    catalog = read_catalog(default_lib)
    garments, accessories = catalog.sorted_entries("garment"), catalog.sorted_entries("accessory")
    for e in garments + accessories:
        assert _breakable(e.asset_id) in sec
    imgs = re.findall(r'<img src="(data:image/png;base64,[^"]+)" alt="([^"]*)"', sec)
    by_alt: dict[str, int] = {}
    for _, alt in imgs:
        by_alt[alt] = by_alt.get(alt, 0) + 1
    assert by_alt["albedo"] == by_alt["displacement"] == by_alt["coverage on the body UV layout"] == len(garments)
    drawn = [uri for uri, alt in imgs if alt in {e.asset_id for e in accessories}]
    assert len(drawn) == len(accessories)
    for uri in drawn:  # the mesh is drawn: shaded pixels, not a blank canvas
        assert (_png(uri) < 230).any()
    # A coverage picture shows the coverage colour where the garment covers the UV square.
    cov = [uri for uri, alt in imgs if alt == "coverage on the body UV layout"][0]
    px = _png(cov).reshape(-1, 3).astype(int)
    assert (np.abs(px - [235, 120, 30]).sum(axis=1) < 60).any()


def test_identity_section_shows_residuals_spectra_and_gender_counts(default_report, default_lib):
    from assetkit.identity.store import load_body_fit, load_face_fit

    _, page = default_report
    sec = _section(page, "identity")
    body, face = load_body_fit(default_lib).fit, load_face_fit(default_lib).fit
    for t in body.genders.values():
        assert f"{t.residuals['template_rms_mm']:.3f} / {t.residuals['template_max_mm']:.3f}" in sec
        assert f"{t.transfer_error['rms_mm']:.3f}" in sec
    for label, count in face.table["label_counts"].items():
        assert f'<tr><td>{label}</td><td class="n">{count:,}</td></tr>' in sec
    assert sec.count("data:image/svg+xml") == 2  # residual bars and eigenvalue spectra


def test_pose_galleries_mark_the_tpose_components(default_report, default_lib):
    from assetkit.poses.classify import load_classes
    from assetkit.preview.draw import TPOSE_BACKGROUND
    from assetkit.preview.gallery import class_galleries, tpose_components
    from assetkit.preview.sheet import HEADER_PX, cell_size

    report, page = default_report
    classes = load_classes(default_lib)
    components = tpose_components(classes)
    assert components  # the default library's sessions start and end in T-pose
    sec = _section(page, "poses")
    gallery = sec.split('<div class="gallery">', 1)[1].split("</div>", 1)[0]
    alts = re.findall(r'<img src="data:image/png;base64,[^"]+" alt="class (\d+)([^"]*)"', gallery)
    nonempty = {int(k) for k, v in classes.counts().items() if v}
    assert {int(k) for k, _ in alts} == nonempty
    assert {int(k) for k, note in alts if "T-pose component" in note} == components
    # Each shown frame's cell is tinted exactly when that frame is a T-pose (p(T) >= 0.5).
    cw, ch = cell_size()
    tinted_cells = 0
    for strip in class_galleries(default_lib, classes):
        px = np.asarray(strip.image.convert("RGB")).astype(int)
        for i, f in enumerate(strip.frames):
            corner = px[HEADER_PX + 3, i * cw + 3]
            tinted = np.abs(corner - np.array(TPOSE_BACKGROUND)).sum() < 6
            assert tinted == (classes.tpose_prob[f] >= 0.5), (strip.klass, i)
            tinted_cells += tinted
    assert tinted_cells > 0


def test_expression_histogram_spans_the_activations(default_report):
    report, _ = default_report
    ex = report.coverage["expressions"]
    h = ex["activation_histogram"]
    top = ex["activation_quantiles"][-1]
    assert h["edges"][0] == 0 and top <= h["edges"][-1] <= 1.25 * top + 1e-9
    assert sum(h["counts"]) == ex["frames"]
    assert max(h["counts"]) < 0.5 * ex["frames"]  # not everything in one bin
    assert len(ex["blendshape_mean_abs"]) == ex["blendshapes"]


def test_recipes_ready_warns_without_identity_fits(default_lib, tmp_path):
    lib = copy_library(default_lib, tmp_path / "lib")
    assert [f for f in run_qa(lib, rules=["identity"]).findings] == []
    (lib.root / "data/identity/face_gaussians.npz").unlink()
    [f] = run_qa(lib, rules=["identity"]).findings
    assert (f.rule, f.outcome, f.asset, f.file) == (
        "identity.recipes-ready",
        "warning",
        "face_gaussians",
        "data/identity/face_gaussians.npz",
    )
    assert "render recipes cannot be made" in f.message and "fit-face" in f.message
    page = report_to_html(run_qa(lib, rules=["identity"]))
    assert "identity.recipes-ready" in _section(page, "identity")


@pytest.mark.browser
def test_report_in_chromium_ids_on_one_line_and_images_load(default_lib, tmp_path, page):
    lib = copy_library(default_lib, tmp_path / "lib")
    (lib.root / "data/identity/body_transfer.npz").unlink()  # findings with ids and paths
    out = tmp_path / "report.html"
    out.write_text(report_to_html(run_qa(lib, skip=["usd"])))
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.set_viewport_size({"width": 900, "height": 900})  # narrow: long cells must wrap
    page.goto(Path(out).as_uri())
    assert errors == []
    broken = page.evaluate("Array.from(document.images).filter(i => !(i.complete && i.naturalWidth > 0)).length")
    assert broken == 0 and page.evaluate("document.images.length") > 40
    lines = page.eval_on_selector_all("code.id", "cs => cs.map(c => c.getClientRects().length)")
    assert lines and set(lines) == {1}  # a rule id never wraps
    # Paths break only at separators: squeeze the file column so paths must wrap; where a path's
    # text moves to a new line, the character before the break is one of / . _ -.
    page.add_style_tag(content="table.findings td:nth-child(4){width:7em;max-width:7em}")
    wrapped = page.eval_on_selector_all(
        "table.findings td:nth-child(4) code", "cs => cs.filter(c => c.getClientRects().length > 1).length"
    )
    assert wrapped > 0
    bad = page.evaluate(
        """() => {
          const bad = [];
          document.querySelectorAll('table.findings td:nth-child(4) code').forEach(c => {
            const walk = document.createTreeWalker(c, NodeFilter.SHOW_TEXT);
            const r = document.createRange();
            let top = null, last = null, n;
            while ((n = walk.nextNode())) {
              for (let i = 0; i < n.length; i++) {
                r.setStart(n, i); r.setEnd(n, i + 1);
                const t = r.getBoundingClientRect().top;
                if (top !== null && t > top + 1 && !'/._-'.includes(last)) { bad.push(c.textContent); }
                top = t; last = n.data[i];
              }
            }
          });
          return bad;
        }"""
    )
    assert bad == []
