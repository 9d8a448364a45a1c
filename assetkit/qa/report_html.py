"""The HTML report: one self-contained file (styles and images inline, no script, no
network). Summary counts per catalog at the top, then per catalog its findings, texture
thumbnails, skin-tone swatch strips sorted by ITA°, Monk-bucket bars, pose-class and weight
histograms, the expression activation histogram, and the rules that ran."""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np

from ..atomic import atomic_write_text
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
.ok{color:#2e7d32;font-weight:600}.strip{display:flex;flex-wrap:wrap;margin:4px 0 12px}
.strip div{width:10px;height:28px}.thumbs{display:flex;flex-wrap:wrap;gap:4px}
.thumbs figure{margin:0;font-size:10px;text-align:center;width:68px;overflow:hidden}
.muted{color:#777}code{font-size:12px}.findings td{word-break:break-word}
.findings td:last-child{min-width:28em}.findings td:nth-child(4){max-width:28em}
"""


def _e(text) -> str:
    return html.escape(str(text), quote=True)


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
            f'<tr><td><code>{_e(f.rule)}</code></td><td class="{f.outcome}">{f.outcome}</td>'
            f"<td>{_e(f.asset)}</td><td><code>{_e(f.file)}</code></td><td>{_e(f.check)}</td>"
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
        sw = "".join(
            f'<div style="background:rgb({int(round(r))},{int(round(g))},{int(round(b))})" '
            f'title="{_e(tex.ids[i])}: ITA {tex.ita[i]:.1f}°, Monk {tex.monk[i]}"></div>'
            for i, (r, g, b) in zip(order, np.clip(tex.srgb8[order], 0, 255), strict=True)
        )
        g = cov[region]["gender"]
        parts.append(
            f"<h3>{region.capitalize()} textures: {sel.size}, sorted by ITA° "
            f'({_e(", ".join(f"{k} {v}" for k, v in g.items()))})</h3><div class="strip">{sw}</div>'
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
        parts.append("<h3>Pose classes (T-pose classes in red)</h3>")
        parts.append(
            _img(
                charts.histogram_chart(
                    None,
                    [counts[k] for k in keys],
                    "pose class",
                    "frames",
                    labels=keys,
                    highlight=[keys.index(str(k)) for k in cov["tpose_classes"] if str(k) in keys],
                ),
                "pose classes",
            )
        )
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
                charts.histogram_chart(h["edges"], h["counts"], "mean |blendshape weight|", "frames"),
                "expression activation",
            )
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
