"""The HTML report: one self-contained file (styles and images inline, no script, no
network). Summary counts per catalog at the top, then per catalog its findings and what the
catalog holds: texture thumbnails, skin-tone swatches sorted by ITA°, Monk-bucket bars;
pose-class and weight histograms, pose-class galleries (stick figures, T-pose components
tinted), expression activations; garment albedo/displacement thumbnails and coverage on the
body UV layout, accessory meshes; identity transfer residuals, the face Gaussians' spectra and
gender counts; then the rules that ran. Ids and paths wrap only at ``/ . _ -``."""

from __future__ import annotations

import html
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import atomic_write_text
from ..errors import AssetkitError
from ..preview.gallery import tpose_components
from . import charts
from .findings import OUTCOMES
from .rules import catalogs
from .run import QAReport

THUMBS_PER_REGION = 48  # evenly spaced along ITA°; 1,000 thumbnails would make a 10 MB page
MAX_ROWS = 2000  # findings shown per catalog (the JSON report has all)

CSS = """
body{font:14px/1.4 system-ui,sans-serif;margin:24px;color:#222}
h1{margin:0 0 4px}h2{border-bottom:2px solid #ddd;padding-bottom:4px;margin-top:32px}
table{border-collapse:collapse;margin:8px 0}
td,th{border:1px solid #ccc;padding:3px 8px;text-align:left;vertical-align:top}
th{background:#f3f3f3}td.n{text-align:right}.failed{color:#b00020;font-weight:600}
.could-not-check{color:#8a5a00;font-weight:600}.warning{color:#555}
.ok{color:#2e7d32;font-weight:600}.muted{color:#777}code{font-size:12px}
.swatches{display:flex;flex-wrap:wrap;gap:4px;margin:4px 0 12px}
.swatches figure{margin:0;width:46px;font-size:10px;line-height:1.2;text-align:center}
.swatches div{width:46px;height:34px;border:1px solid #999;border-radius:2px}
.thumbs{display:flex;flex-wrap:wrap;gap:4px}
.thumbs figure{margin:0;font-size:10px;text-align:center;width:68px;overflow:hidden}
.findings td{overflow-wrap:break-word;word-break:normal}code.id{white-space:nowrap}
.findings td:last-child{min-width:28em}.findings td:nth-child(4){max-width:28em}
.assets td img{display:block}.gallery img{max-width:100%;display:block;margin:6px 0}
"""


def _e(text) -> str:
    return html.escape(str(text), quote=True)


def _breakable(text) -> str:
    """Escaped ``text`` that may wrap only after ``/ . _ -`` (ids and paths never split mid-word)."""
    return re.sub(r"([/._-])", r"\1<wbr>", _e(text))


def _summary(report: QAReport) -> str:
    rows = []
    summary = report.summary
    for cat in catalogs():
        counts = summary[cat]
        cells = "".join(f'<td class="n {o if counts[o] else ""}">{counts[o]}</td>' for o in OUTCOMES)
        rows.append(f'<tr><td><a href="#cat-{cat}">{cat}</a></td>{cells}</tr>')
    total = {o: sum(summary[c][o] for c in catalogs()) for o in OUTCOMES}
    cells = "".join(f'<th class="n">{total[o]}</th>' for o in OUTCOMES)
    head = "".join(f"<th>{o}</th>" for o in OUTCOMES)
    verdict = (
        '<p class="ok">No failures and nothing that could not be checked.</p>'
        if not (total["failed"] or total["could-not-check"])
        else f'<p class="failed">{total["failed"]} failed, {total["could-not-check"]} could not be checked.</p>'
    )
    return (
        f'<section id="summary"><h2>Summary</h2>{verdict}<table class="summary"><tr><th>catalog</th>{head}</tr>'
        f"{''.join(rows)}<tr><th>total</th>{cells}</tr></table></section>"
    )


def _findings_table(findings) -> str:
    if not findings:
        return '<p class="ok">No findings.</p>'
    rows = []
    for f in findings[:MAX_ROWS]:
        rows.append(
            f'<tr><td><code class="id">{_e(f.rule)}</code></td><td class="{f.outcome}">{f.outcome}</td>'
            f"<td>{_breakable(f.asset)}</td><td><code>{_breakable(f.file)}</code></td><td>{_e(f.check)}</td>"
            f"<td>{_e(f.message)}</td></tr>"
        )
    more = (
        f'<p class="muted">{len(findings) - MAX_ROWS} more findings in the JSON report.</p>'
        if len(findings) > MAX_ROWS
        else ""
    )
    return (
        '<table class="findings"><tr><th>rule</th><th>outcome</th><th>asset</th><th>file</th><th>check</th>'
        f"<th>message</th></tr>{''.join(rows)}</table>{more}"
    )


def _img(uri: str, alt: str) -> str:
    return f'<img src="{uri}" alt="{_e(alt)}">'


def _texture_section(report: QAReport) -> str:
    from ..textures.skintone import MONK_SWATCHES_HEX

    tex = report.texture_coverage
    cov = report.coverage.get("textures")
    if tex is None:
        reason = cov.get("unavailable") if isinstance(cov, dict) else "the library holds no skin textures"
        return f'<p class="muted">No texture coverage: {_e(reason)}.</p>'
    parts = [
        "<h3>Monk Skin Tone buckets</h3>",
        _img(
            charts.monk_bar_chart(tex.monk_counts("face"), tex.monk_counts("body"), list(MONK_SWATCHES_HEX)),
            "textures per Monk bucket",
        ),
    ]
    for region in ("face", "body"):
        sel = np.flatnonzero(tex.region == region)
        if not sel.size:
            continue
        order = sel[np.lexsort((tex.ids[sel], tex.ita[sel]))]
        # Swatches big enough to compare, each labelled with its ITA° and Monk bucket.
        sw = "".join(
            f'<figure title="{_e(tex.ids[i])}: ITA {tex.ita[i]:.1f}°, Monk {tex.monk[i]}">'
            f'<div style="background:rgb({int(round(r))},{int(round(g))},{int(round(b))})"></div>'
            f"<figcaption>{tex.ita[i]:.0f}°<br>M{tex.monk[i]}</figcaption></figure>"
            for i, (r, g, b) in zip(order, np.clip(tex.srgb8[order], 0, 255), strict=True)
        )
        g = cov[region]["gender"]
        parts.append(
            f"<h3>{region.capitalize()} textures: {sel.size}, sorted by ITA° "
            f'({_e(", ".join(f"{k} {v}" for k, v in g.items()))})</h3><div class="swatches">{sw}</div>'
        )
        h = cov[region]["ita_histogram"]
        parts.append(
            _img(
                charts.histogram_chart(h["edges"], h["counts"], f"{region} ITA° (lighter →)", "textures"),
                f"{region} ITA histogram",
            )
        )
        parts.append(_thumbnails(report, order))
    return "".join(parts)


def _thumbnails(report: QAReport, order: np.ndarray) -> str:
    from ..library import Library
    from ..textures.catalog import read_catalog

    tex = report.texture_coverage
    pick = (
        order
        if order.size <= THUMBS_PER_REGION
        else order[np.linspace(0, order.size - 1, THUMBS_PER_REGION).round().astype(int)]
    )
    lib = Library(Path(report.library))
    try:
        entries = read_catalog(lib).entries
    except Exception:
        return ""

    def one(i):
        e = entries.get(str(tex.ids[i]))
        if e is None or "albedo" not in e.maps:
            return i, None
        m = e.maps["albedo"]
        try:
            return i, charts.thumbnail(lib.root / m.file, m.colour_space)
        except Exception:  # a broken map is a finding already; the page just lacks its picture
            return i, None

    thumbs = [one(i) for i in pick]  # serially: OIIO ImageBuf work in threads corrupted the heap
    figs = "".join(
        f"<figure>{_img(uri, str(tex.ids[i]))}<figcaption>{_e(tex.ids[i])}<br>{tex.ita[i]:.0f}°</figcaption></figure>"
        for i, uri in thumbs
        if uri
    )
    note = (
        f'<p class="muted">{len(pick)} of {order.size} shown, evenly spaced by ITA°.</p>'
        if order.size > len(pick)
        else ""
    )
    return f'<div class="thumbs">{figs}</div>{note}'


def _environment_section(report: QAReport) -> str:
    """Tone-mapped thumbnails (stored at ingest, so no map is decoded here) and the balance."""
    import base64

    cov = report.coverage.get("environments")
    if not isinstance(cov, dict) or "maps" not in cov:
        return ""
    root = Path(report.library)
    figs = []
    for m in cov["maps_detail"][:THUMBS_PER_REGION]:
        try:
            uri = "data:image/png;base64," + base64.b64encode((root / m["thumbnail"]).read_bytes()).decode("ascii")
        except OSError:  # a missing thumbnail is an integrity finding already
            continue
        caption = f"{m['env_id']}<br>{m['setting']}, {m['lighting']}"
        figs.append(f"<figure>{_img(uri, m['env_id'])}<figcaption>{caption}</figcaption></figure>")
    s, li = cov["settings"], cov["lighting"]
    spread = cov["luminance_spread_stops"]
    text = (
        f"<p>{cov['maps']} maps: indoor {s['indoor']}, outdoor {s['outdoor']}, unspecified {s['unspecified']}; "
        f"directional {li['directional']}, diffuse {li['diffuse']}"
        + (f"; brightness spread {spread:.1f} stops" if spread is not None else "")
        + "</p>"
    )
    return f'<h3>Environment maps</h3>{text}<div class="thumbs">{"".join(figs)}</div>'


def _hair_section(report: QAReport) -> str:
    cov = report.coverage.get("hair")
    if not isinstance(cov, dict) or "assets" not in cov:
        return ""
    from .coverage import hair_colour_css

    sw = "".join(
        f'<div style="background:{hair_colour_css(c["melanin"], c["redness"])}" '
        f'title="{_e(c["asset"])}: melanin {c["melanin"]:.2f}, redness {c["redness"]:.2f}"></div>'
        for c in sorted(cov["colours"], key=lambda c: c["melanin"])
    )
    counts = ", ".join(f"{k} {v}" for k, v in cov["assets"].items())
    return f'<h3>Hair: {_e(counts)}; authored colours by melanin</h3><div class="strip">{sw}</div>'


def _tpose_text(cov: dict) -> str:
    if not cov["tpose_classes"]:
        nearest = cov.get("nearest_rest_distance")
        near = f"; nearest class {nearest:.2f} rad" if nearest is not None else ""
        return f"none within {cov['tpose_threshold']:g} rad{near}: no frame is down-weighted"
    return ", ".join(f"class {k}: {d:.2f} rad" for k, d in cov["tpose_rest_distance"].items())


def _pose_section(report: QAReport) -> str:
    cov = report.coverage.get("poses")
    parts = []
    if not cov or "unavailable" in cov:
        reason = cov.get("unavailable") if cov else "the library holds no pose sequences"
        parts.append(f'<p class="muted">No pose coverage: {_e(reason)}.</p>')
    else:
        w = cov["weights"]
        parts.append(
            f'<table><tr><th>frames</th><td class="n">{cov["frames"]:,}</td></tr>'
            f'<tr><th>sequences (captured hands)</th><td class="n">{cov["sequences"]:,} '
            f"({cov['sequences_with_captured_hands']:,})</td></tr>"
            f'<tr><th>T-pose share before / after weighting</th><td class="n">{w["tpose_share_before"]:.1%} / '
            f"{w['tpose_share_after']:.2%}</td></tr>"
            f'<tr><th>effective sample size before / after</th><td class="n">{w["ess_before"]:,.0f} / '
            f"{w['ess_after']:,.0f}</td></tr>"
            f"<tr><th>T-pose classes (mean's worst joint from the rest pose)</th><td>{_e(_tpose_text(cov))}</td></tr>"
            "</table>"
        )
        counts = cov["class_counts"]
        keys = sorted(counts, key=int)
        classes = _stored_classes(report)
        recorded = cov.get("tpose_classes", [cov["tpose_class"]] if "tpose_class" in cov else [])
        tposes = tpose_components(classes) if classes is not None else {int(k) for k in recorded}
        parts.append("<h3>Pose classes (T-pose components in red)</h3>")
        parts.append(
            _img(
                charts.histogram_chart(
                    None,
                    [counts[k] for k in keys],
                    "pose class",
                    "frames",
                    labels=keys,
                    highlight={i for i, k in enumerate(keys) if int(k) in tposes},
                ),
                "pose classes",
            )
        )
        parts.append(_class_galleries(report, classes))
        h = cov["relative_weight_histogram"]
        parts.append("<h3>Sampling weights (relative to uniform)</h3>")
        parts.append(
            _img(
                charts.histogram_chart(h["edges"], h["counts"], "frame weight / uniform weight", "frames"),
                "weight histogram",
            )
        )
    ex = report.coverage.get("expressions")
    if ex and "unavailable" not in ex:
        h = ex["activation_histogram"]
        parts.append(
            f"<h3>Expression activation ({ex['frames']:,} frames, {ex['blendshapes']} blendshapes, "
            f"{ex['zero_activation_frames']:,} neutral)</h3>"
        )
        parts.append(
            _img(
                charts.histogram_chart(h["edges"], h["counts"], "mean |blendshape weight| per frame", "frames"),
                "expression activation",
            )
        )
        means = ex.get("blendshape_mean_abs") or {}
        if means:
            names = list(means)
            parts.append("<h3>Blendshape use (mean |weight| over frames)</h3>")
            parts.append(
                _img(
                    charts.histogram_chart(
                        None, [means[n] for n in names], "blendshape", "mean |weight|", labels=names, width=12.0
                    ),
                    "blendshape use",
                )
            )
    return "".join(parts)


def _stored_classes(report: QAReport):
    from ..library import Library
    from ..poses.classify import load_classes

    try:
        return load_classes(Library(Path(report.library)))
    except AssetkitError:
        return None


def _class_galleries(report: QAReport, classes) -> str:
    """Representative frames of every pose class as stick figures (T-pose components tinted)."""
    from ..library import Library
    from ..preview.gallery import class_galleries
    from ..preview.sheet import png_bytes

    if classes is None:
        return ""
    try:
        strips = class_galleries(Library(Path(report.library)), classes)
    except AssetkitError as exc:
        return f'<p class="muted">No pose-class gallery: {_e(exc.message)}.</p>'
    imgs = "".join(
        _img(charts.png_uri(png_bytes(s.image)), f"class {s.klass}" + (" (T-pose component)" if s.tpose else ""))
        for s in strips
    )
    return (
        "<h3>Pose classes: representative frames</h3>"
        '<p class="muted">Frames spread over each class, facing the viewer; T-pose components tinted.</p>'
        f'<div class="gallery">{imgs}</div>'
    )


def _clothing_section(report: QAReport) -> str:
    """Per garment its albedo, displacement and coverage on the body UV layout; per accessory its mesh."""
    from ..clothing.catalog import read_catalog
    from ..library import Library
    from ..preview.clothing import accessory_picture, body_uv_layout, garment_pictures

    lib = Library(Path(report.library))
    try:
        catalog = read_catalog(lib)
    except AssetkitError:
        return ""  # the catalog's own findings say why
    if not catalog.entries:
        return '<p class="muted">The library holds no clothing.</p>'
    layout = body_uv_layout(lib, 80)
    rows = []
    for e in catalog.sorted_entries("garment"):
        pics = dict(garment_pictures(lib, e, layout, 80))
        cells = "".join(
            f"<td>{_img(charts.png_uri(pics[c]), c) if c in pics else ''}</td>"
            for c in ("albedo", "displacement", "coverage on the body UV layout")
        )
        rows.append(
            f"<tr><td>{_breakable(e.asset_id)}</td><td>{_e(e.sidecar.gender_fit)}</td>"
            f'<td class="n">{e.sidecar.layer}</td><td class="n">{e.covered_share:.1%}</td>{cells}</tr>'
        )
    parts = []
    if rows:
        note = "" if layout is not None else " (no body region mask in the texture catalog: a blank UV square)"
        parts.append(
            f"<h3>Garments: {len(rows)}</h3><p class='muted'>Coverage in orange over the body UV layout{note}.</p>"
            '<table class="assets"><tr><th>garment</th><th>fit</th><th>layer</th><th>UV covered</th>'
            f"<th>albedo</th><th>displacement</th><th>coverage</th></tr>{''.join(rows)}</table>"
        )
    acc = []
    for e in catalog.sorted_entries("accessory"):
        png = accessory_picture(lib, e, 80)
        stats = e.mesh_stats
        acc.append(
            f"<tr><td>{_breakable(e.asset_id)}</td><td>{_e(stats.get('vertices', ''))}</td>"
            f"<td>{_e(stats.get('faces', ''))}</td><td>{_img(charts.png_uri(png), e.asset_id) if png else ''}</td></tr>"
        )
    if acc:
        parts.append(
            f"<h3>Accessories: {len(acc)}</h3>"
            '<table class="assets"><tr><th>accessory</th><th>vertices</th><th>faces</th>'
            f"<th>mesh, front and three-quarter</th></tr>{''.join(acc)}</table>"
        )
    return "".join(parts)


def _identity_section(report: QAReport) -> str:
    """Transfer residuals per gender, the face Gaussians' eigenvalue spectra and gender counts."""
    from ..identity import store
    from ..library import Library

    lib = Library(Path(report.library))
    parts = []
    body: Any = None  # BodyTransferFit
    face: Any = None  # FaceGaussians
    try:
        body = store.load_body_fit(lib).fit if store.body_path(lib).is_file() else None
    except AssetkitError:
        pass  # identity.fits reports it
    try:
        face = store.load_face_fit(lib).fit if store.face_path(lib).is_file() else None
    except AssetkitError:
        pass
    if body is None and face is None:
        return '<p class="muted">No identity fits: render recipes cannot be made (see the findings).</p>'
    if body is not None:
        rows = "".join(
            f"<tr><td>{_e(g)}</td><td>{_e(body.inputs.get(g, {}).get('name', ''))}</td>"
            f'<td class="n">{t.matrix.shape[0]}</td>'
            f'<td class="n">{t.residuals["template_rms_mm"]:.3f} / {t.residuals["template_max_mm"]:.3f}</td>'
            f'<td class="n">{t.residuals["template_relative"]:.2e}</td>'
            f'<td class="n">{t.transfer_error["rms_mm"]:.3f} / {t.transfer_error["max_mm"]:.3f}</td></tr>'
            for g, t in sorted(body.genders.items())
        )
        parts.append(
            f"<h3>Body-shape transfer into the neutral model ({body.neutral_betas} betas)</h3>"
            "<table><tr><th>gender</th><th>model</th><th>betas</th><th>template residual RMS / max (mm)</th>"
            "<th>template residual (relative)</th>"
            f"<th>transfer error RMS / max (mm, {body.error_samples} shapes)</th></tr>{rows}</table>"
        )
        rel = {g: [float(v) for v in t.residuals["basis_relative"]] for g, t in sorted(body.genders.items())}
        k = max((len(v) for v in rel.values()), default=0)
        if k:
            padded = {g: v + [0.0] * (k - len(v)) for g, v in rel.items()}
            parts.append(
                _img(
                    charts.grouped_bar_chart(
                        padded, [f"β{i + 1}" for i in range(k)], "gendered shape direction", "relative residual"
                    ),
                    "per-direction transfer residuals",
                )
            )
    if face is not None:
        counts = face.table.get("label_counts", {})
        parts.append(
            f"<h3>Face identity Gaussians ({face.dims} dimensions, {face.table.get('rows', 0):,} rows)</h3>"
            "<table><tr><th>gender label</th><th>rows</th></tr>"
            + "".join(f'<tr><td>{_e(k)}</td><td class="n">{v:,}</td></tr>' for k, v in sorted(counts.items()))
            + "</table>"
        )
        spectra = {
            k: sorted(np.linalg.eigvalsh(f.covariance).tolist(), reverse=True) for k, f in sorted(face.fits.items())
        }
        parts.append(
            _img(
                charts.line_chart(spectra, "component (largest first)", "covariance eigenvalue", log_y=True),
                "face Gaussian spectra",
            )
        )
        fits = "".join(
            f"<tr><td>{_e(k)}</td><td class='n'>{f.rows:,}</td><td>{_e(f.method)}</td>"
            f"<td class='n'>{f.shrinkage:.3f}</td>"
            f"<td class='n'>{f.min_eigenvalue:.3g}</td><td class='n'>{f.condition_number:.3g}</td></tr>"
            for k, f in sorted(face.fits.items())
        )
        parts.append(
            "<table><tr><th>fit</th><th>rows</th><th>method</th><th>shrinkage</th><th>min eigenvalue</th>"
            f"<th>condition number</th></tr>{fits}</table>"
        )
    return "".join(parts)


def _rules_table(report: QAReport) -> str:
    rows = "".join(
        f"<tr><td><code>{_e(r['id'])}</code></td><td>{_e(r['severity'])}</td><td>{_e(r['catalog'])}</td>"
        f"<td>{_e(r['description'])}</td></tr>"
        for r in sorted(report.rules, key=lambda r: r["id"])
    )
    return f"<table><tr><th>rule</th><th>severity</th><th>catalog</th><th>checks that</th></tr>{rows}</table>"


def report_to_html(report: QAReport) -> str:
    by_cat = {c: [f for f in report.findings if f.catalog == c] for c in catalogs()}
    body = [
        f'<h1>assetkit QA report</h1><p class="muted">library <code>{_e(report.library)}</code><br>'
        f"content <code>{_e(report.content_hash)}</code></p>",
        _summary(report),
    ]
    extra = {
        "textures": _texture_section(report),
        "poses": _pose_section(report),
        "clothing": _clothing_section(report),
        "identity": _identity_section(report),
        "environments": _environment_section(report),
        "hair": _hair_section(report),
    }
    for cat in catalogs():
        body.append(
            f'<section id="cat-{cat}"><h2>{cat.capitalize()}</h2>{_findings_table(by_cat[cat])}'
            f"{extra.get(cat, '')}</section>"
        )
    body.append(f'<section id="rules"><h2>Rules</h2>{_rules_table(report)}</section>')
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta http-equiv="Content-Security-Policy" content="default-src \'none\'; img-src data:; '
        "style-src 'unsafe-inline'\">"
        f"<title>assetkit QA report</title><style>{CSS}</style></head><body>{''.join(body)}</body></html>\n"
    )


def write_html_report(report: QAReport, path: str | Path) -> Path:
    path = Path(path)
    atomic_write_text(path, report_to_html(report))
    return path
