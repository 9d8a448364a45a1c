"""``assetkit browse --out site/``: a static catalog browser, opened from disk with no server.

::

    site/index.html            every section's cards, filters, pose-class galleries
    site/assets/browse.css     styles
    site/assets/browse.js      the filters (the only script; no network, no external reference)
    site/assets/img/*.png      thumbnails, coverage masks, mesh drawings, stick figures
    site/assets/pages/*.html   one page per asset: its catalog attributes, files and pictures
    site/.assetkit-site        marker: a folder assetkit may replace

The site is built in a temporary sibling folder and swapped in, so a killed build leaves the
previous site whole. An existing ``--out`` folder that is not an assetkit site is refused
rather than deleted. File names are derived from asset keys, so the same library gives the
same files.
"""

from __future__ import annotations

import hashlib
import html
import json
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import BadArgument
from ..library import Library
from ..progress import NULL_PROGRESS, ProgressSink
from .collect import COLLECTORS, Asset, Section

MARKER = ".assetkit-site"
ASSETS = Path(__file__).with_name("static")


@dataclass
class SiteResult:
    path: Path
    sections: dict[str, int]  # section -> assets
    pages: int
    images: int
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "path": str(self.path),
            "sections": self.sections,
            "pages": self.pages,
            "images": self.images,
            "notes": self.notes,
        }


def _e(text) -> str:
    return html.escape(str(text), quote=True)


def slug(key: str) -> str:
    """A file-name-safe, collision-free name for an asset key."""
    base = re.sub(r"[^A-Za-z0-9_.-]+", "-", key).strip("-.")[:80] or "asset"
    return f"{base}-{hashlib.sha256(key.encode()).hexdigest()[:8]}"


def _value(v) -> str:
    if isinstance(v, list | tuple):
        return ", ".join(_value(x) for x in v)
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _size(n: int | None) -> str:
    if n is None:
        return "not in the library (source file)"
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:,} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024  # type: ignore[assignment]
    return str(n)


class _Writer:
    """Writes pictures once each and remembers their site-relative paths."""

    def __init__(self, root: Path):
        self.root = root
        (root / "assets" / "img").mkdir(parents=True)
        (root / "assets" / "pages").mkdir(parents=True)
        self.images = 0

    def image(self, name: str, png: bytes) -> str:
        rel = f"assets/img/{name}.png"
        (self.root / rel).write_bytes(png)
        self.images += 1
        return rel


def _page(asset: Asset, section: Section, pictures: list[tuple[str, str]]) -> str:
    rows = "".join(f"<tr><th>{_e(k)}</th><td>{_e(_value(v))}</td></tr>" for k, v in asset.attrs.items())
    files = "".join(
        f"<tr><td class='path'><code>{_e(p)}</code></td><td class='hash'><code>{_e(sha)}</code></td>"
        f"<td class='n'>{_e(_size(n))}</td></tr>"
        for p, sha, n in asset.files
    )
    figs = "".join(
        f"<figure><img src='../../{_e(src)}' alt='{_e(cap)}'><figcaption>{_e(cap)}</figcaption></figure>"
        for cap, src in pictures
    )
    swatch = f"<span class='swatch big' style='background:{asset.swatch}'></span>" if asset.swatch else ""
    return _html(
        asset.title,
        "../",
        f"<p><a href='../../index.html#{section.name}'>← {_e(section.title)}</a></p>"
        f"<h1>{swatch}{_e(asset.title)}</h1><p class='muted'>{_e(asset.subtitle)}</p>"
        f"<div class='figs'>{figs}</div><h2>Catalog attributes</h2><table class='attrs'>{rows}</table>"
        f"<h2>Files</h2><table class='files'><tr><th>path (relative to the library)</th><th>sha256</th>"
        f"<th>size</th></tr>{files}</table>",
    )


def _html(title: str, prefix: str, body: str, script: bool = False) -> str:
    js = f"<script src='{prefix}browse.js'></script>" if script else ""
    return (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
        f"<meta name='viewport' content='width=device-width'><title>{_e(title)}</title>"
        f"<link rel='stylesheet' href='{prefix}browse.css'></head><body>{body}{js}</body></html>\n"
    )


def _filters(section: Section) -> str:
    if not section.filters:
        return ""
    out = []
    for facet, values in section.filters.items():
        opts = "".join(f"<option value='{_e(v)}'>{_e(v)}</option>" for v in values)
        out.append(
            f"<label>{_e(facet)} <select data-facet='{_e(facet)}' data-grid='grid-{section.name}'>"
            f"<option value=''>all</option>{opts}</select></label>"
        )
    return (
        f"<div class='filters' id='filters-{section.name}'>{''.join(out)}"
        f"<span class='shown' id='shown-{section.name}'>{len(section.assets)} shown</span></div>"
    )


def breakable(text: str) -> str:
    """HTML-escaped ``text`` that may wrap only after ``/``, ``_``, ``.`` or ``-`` (never mid-word)."""
    return re.sub(r"([/_.-])", r"\1<wbr>", _e(text))


def _card(asset: Asset, href: str, thumb: str | None) -> str:
    data = "".join(f" data-{_e(k)}='{_e(v)}'" for k, v in sorted(asset.facets.items()))
    img = f"<img src='{_e(thumb)}' alt='{_e(asset.title)}'>" if thumb else ""
    swatch = f"<span class='swatch' style='background:{asset.swatch}'></span>" if asset.swatch else ""
    return (
        f"<a class='card' href='{_e(href)}' data-key='{_e(asset.key)}'{data}>{img}"
        f"<span class='title'>{swatch}{breakable(asset.title)}</span><span class='sub'>{_e(asset.subtitle)}</span></a>"
    )


def _section_html(section: Section, writer: _Writer) -> tuple[str, int]:
    parts = [f"<section id='{section.name}'><h2>{_e(section.title)}</h2><p>{_e(section.description)}</p>"]
    parts += [f"<p class='note'>{_e(n)}</p>" for n in section.notes]
    if section.pictures:
        # Folded open: the galleries are the point of the section, but long; one click hides them.
        parts.append(f"<details open><summary>Pose classes ({len(section.pictures)})</summary><div class='gallery'>")
        for k, pic in enumerate(section.pictures):
            src = writer.image(f"{section.name}-gallery-{k}", pic.png)
            parts.append(f"<img src='{_e(src)}' alt='{_e(pic.caption)}'>")
        parts.append("</div></details>")
    parts.append(_filters(section))
    parts.append(f"<div class='grid' id='grid-{section.name}'>")
    group = None
    pages = 0
    for asset in section.assets:
        name = slug(asset.key)
        pics = [(p.caption, writer.image(f"{name}-{i}", p.png)) for i, p in enumerate(asset.pictures)]
        page = f"assets/pages/{name}.html"
        (writer.root / page).write_text(_page(asset, section, pics), encoding="utf-8")
        pages += 1
        if asset.group and asset.group != group:
            group = asset.group
            parts.append(f"<h3 class='group' data-group='{_e(group)}'>{_e(group)}</h3>")
        parts.append(_card(asset, page, pics[0][1] if pics else None))
    parts.append("</div></section>")
    return "".join(parts), pages


def generic_section(library: Library, name: str) -> Section | None:
    """A domain without a collector: its catalog's assets (component prims, or prims with an
    ``assetInfo`` identifier) with their attributes."""
    from .. import usd

    path = library.catalog(name)
    if not path.is_file():
        return None
    layer = usd.open_layer(path)
    assets = []
    stack = list(layer.rootPrims)
    while stack:
        spec = stack.pop()
        stack.extend(spec.nameChildren)
        if spec.kind == "component" or "identifier" in dict(spec.assetInfo or {}):
            attrs: dict[str, object] = {
                k: v for k, v in sorted(usd.get_attrs(spec).items()) if isinstance(v, str | int | float | bool)
            }
            assets.append(Asset(f"{name}/{spec.path}", str(spec.path).rsplit("/", 1)[-1], "", attrs))
    if not assets:
        return None
    assets.sort(key=lambda a: a.key)
    return Section(name, name.capitalize(), f"{len(assets)} assets (catalog attributes only).", assets)


def collect_sections(
    library: Library, fit_classes: bool = True, progress: ProgressSink = NULL_PROGRESS
) -> list[Section]:
    """A section per registered domain that holds assets, in registry order
    (:data:`~assetkit.browse.collect.COLLECTORS` where there is one, else :func:`generic_section`)."""
    from ..domains import DOMAINS

    out = []
    with progress.task("catalogs", total=len(DOMAINS), unit="domain") as task:
        for domain in DOMAINS:
            collect = COLLECTORS.get(domain.name)
            if collect is not None:
                section = collect(library, fit_classes=fit_classes)
            elif domain.prim is not None:
                section = generic_section(library, domain.name)
            else:
                section = None
            if section is not None:
                out.append(section)
            task.advance(1)
    return out


def build_site(
    library: Library, out: str | Path, *, fit_classes: bool = True, progress: ProgressSink = NULL_PROGRESS
) -> SiteResult:
    """Write the static browser for ``library`` into the folder ``out`` (replacing a previous site)."""
    out = Path(out).absolute()
    if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not (out / MARKER).is_file())):
        raise BadArgument("exists and is not an assetkit site; choose an empty or new folder", path=out)
    sections = collect_sections(library, fit_classes, progress)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        writer = _Writer(tmp)
        for static in sorted(ASSETS.iterdir()):
            shutil.copyfile(static, tmp / "assets" / static.name)
        body, pages = [], 0
        for section in sections:
            text, n = _section_html(section, writer)
            body.append(text)
            pages += n
        nav = "".join(f"<a href='#{s.name}'>{_e(s.title)} ({len(s.assets)})</a>" for s in sections)
        empty = "" if any(s.assets for s in sections) else "<p class='note'>The library holds no assets.</p>"
        header = (
            f"<header><h1>assetkit catalog</h1><p class='muted'>library <code>{_e(library.root)}</code> · "
            f"content <code>{_e(library.content_hash())}</code></p><nav>{nav}</nav></header>"
        )
        index = _html("assetkit catalog", "assets/", header + empty + "".join(body), script=True)
        (tmp / "index.html").write_text(index, encoding="utf-8")
        (tmp / MARKER).write_text(json.dumps({"library": str(library.root)}) + "\n", encoding="utf-8")
        os.chmod(tmp, 0o755)
        old = None
        if out.exists():
            old = out.with_name(f".{out.name}.old-{os.getpid()}")
            os.replace(out, old)
        os.replace(tmp, out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    notes = [f"{s.name}: {n}" for s in sections for n in s.notes]
    return SiteResult(out, {s.name: len(s.assets) for s in sections}, pages, writer.images, notes)
