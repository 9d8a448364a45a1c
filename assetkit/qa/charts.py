"""Charts and thumbnails for the HTML report, as ``data:`` URIs (no file, no network).

Charts are matplotlib figures drawn without pyplot (no global backend is switched) and saved
as SVG with a fixed hash salt and no date, so the same data gives the same bytes.
Thumbnails are made with OpenImageIO: decoded, resized, encoded as PNG.
"""

from __future__ import annotations

import base64
import io
import os
import tempfile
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
    highlight: int | list[int] | None = None,
) -> str:
    """Bars of ``counts`` over bins ``edges`` (or categorical ``labels``); ``highlight`` a bar or bars."""
    fig, ax = _figure()
    n = len(counts)
    x = np.arange(n)
    colours = ["#4c78a8"] * n
    for i in [highlight] if isinstance(highlight, int) else highlight or []:
        if 0 <= i < n:
            colours[i] = "#e45756"
    ax.bar(x, counts, 0.85, color=colours)
    if labels is None:
        labels = [f"{edges[i]:g}–{edges[i + 1]:g}" if edges[i + 1] < 1e8 else f"≥{edges[i]:g}" for i in range(n)]
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=45 if n > 8 else 0, ha="right" if n > 8 else "center", fontsize=8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    return _svg(fig)


def thumbnail(path: Path, colour_space: str, size: int = 64) -> str | None:
    """A PNG thumbnail (longest side ``size``) of an albedo as a data URI; None if unreadable."""
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        return None
    spec = buf.spec()
    scale = size / max(spec.width, spec.height, 1)
    w, h = max(1, round(spec.width * scale)), max(1, round(spec.height * scale))
    small = oiio.ImageBufAlgo.resize(buf, roi=oiio.ROI(0, w, 0, h, 0, 1, 0, spec.nchannels))
    px = small.get_pixels(oiio.FLOAT)
    if px is None or px.size == 0:
        return None
    px = np.nan_to_num(np.asarray(px, np.float32).reshape(h, w, -1)[..., :3], nan=0.0)
    if px.shape[2] < 3:
        px = np.repeat(px[..., :1], 3, axis=2)
    if colour_space == "linear":  # display as sRGB
        px = np.where(px <= 0.0031308, 12.92 * px, 1.055 * np.power(np.clip(px, 0, None), 1 / 2.4) - 0.055)
    rgb8 = np.clip(np.rint(px * 255.0), 0, 255).astype(np.uint8)
    out = oiio.ImageBuf(np.ascontiguousarray(rgb8))
    fd, tmp = tempfile.mkstemp(suffix=".png")
    os.close(fd)
    try:
        if not out.write(tmp, oiio.UINT8):
            return None
        return data_uri(Path(tmp).read_bytes(), "image/png")
    finally:
        os.unlink(tmp)
