"""Charts and thumbnails for the HTML report, as ``data:`` URIs (no file, no network).

Charts are matplotlib figures drawn without pyplot (no global backend is switched) and saved
as SVG with a fixed hash salt and no date, so the same data gives the same bytes.
Thumbnails are made with OpenImageIO: decoded, resized, encoded as PNG.
"""

from __future__ import annotations

import base64
import io
from pathlib import Path

import numpy as np


def data_uri(data: bytes, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def _svg(fig) -> str:
    import matplotlib

    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": "assetkit-qa", "svg.fonttype": "none"}):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None}, bbox_inches="tight")
    return data_uri(buf.getvalue(), "image/svg+xml")


def _figure(width: float = 6.0, height: float = 2.6):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    return fig, fig.add_subplot(1, 1, 1)


def monk_bar_chart(face: dict[int, int], body: dict[int, int], swatches: list[str]) -> str:
    """Grouped bars: textures per Monk bucket 1..10, face and body, bars in the swatch colours."""
    fig, ax = _figure()
    x = np.arange(1, 11)
    ax.bar(x - 0.2, [face[int(b)] for b in x], 0.4, color=swatches, edgecolor="#333", label="face")
    ax.bar(x + 0.2, [body[int(b)] for b in x], 0.4, color=swatches, edgecolor="#333", hatch="//", label="body")
    ax.set_xticks(x)
    ax.set_xlabel("Monk Skin Tone bucket")
    ax.set_ylabel("textures")
    ax.legend(frameon=False)
    return _svg(fig)


def histogram_chart(
    edges,
    counts,
    xlabel: str,
    ylabel: str = "count",
    labels: list[str] | None = None,
    highlight: int | set[int] | list[int] | None = None,
    width: float = 6.0,
) -> str:
    """Bars of ``counts`` over bins ``edges`` (or categorical ``labels``); ``highlight`` one bar or a set of bars."""
    fig, ax = _figure(width=width)
    n = len(counts)
    x = np.arange(n)
    marked = {highlight} if isinstance(highlight, int) else set(highlight or ())
    colours = ["#e45756" if i in marked else "#4c78a8" for i in range(n)]
    ax.bar(x, counts, 0.85, color=colours)
    if labels is None:
        labels = [f"{edges[i]:g}–{edges[i + 1]:g}" if edges[i + 1] < 1e8 else f"≥{edges[i]:g}" for i in range(n)]
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=45 if n > 8 else 0, ha="right" if n > 8 else "center", fontsize=8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if all(float(c).is_integer() for c in counts):
        from matplotlib.ticker import MaxNLocator

        ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # no half textures on a count axis
    return _svg(fig)


def thumbnail(path: Path, colour_space: str, size: int = 64) -> str | None:
    """A PNG thumbnail (longest side ``size``) of an albedo as a data URI; None if unreadable."""
    from ..preview.images import map_thumbnail, png_bytes

    rgb = map_thumbnail(path, "colour", colour_space, size)
    return None if rgb is None else data_uri(png_bytes(rgb), "image/png")


def line_chart(series: dict[str, list[float]], xlabel: str, ylabel: str, log_y: bool = False) -> str:
    """Lines of ``series`` (label -> values over 1..n), e.g. eigenvalue spectra; log y if asked."""
    fig, ax = _figure()
    for label, values in series.items():
        x = np.arange(1, len(values) + 1)
        ax.plot(x, values, marker="o", markersize=3, linewidth=1.2, label=label)
    if log_y:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(frameon=False, fontsize=8)
    return _svg(fig)


def grouped_bar_chart(groups: dict[str, list[float]], labels: list[str], xlabel: str, ylabel: str) -> str:
    """Side-by-side bars per label, one colour per group (e.g. per-basis residuals per gender)."""
    fig, ax = _figure()
    x = np.arange(len(labels))
    width = 0.8 / max(len(groups), 1)
    for k, (name, values) in enumerate(groups.items()):
        ax.bar(x + (k - (len(groups) - 1) / 2) * width, values, width, label=name)
    ax.set_xticks(x)
    ax.set_xticklabels(labels, fontsize=8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(frameon=False, fontsize=8)
    return _svg(fig)


def png_uri(png: bytes) -> str:
    return data_uri(png, "image/png")
