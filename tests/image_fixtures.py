"""Writing small images with OpenImageIO for fixtures (shared by the texture, clothing and QA tests)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_image(
    path: Path, pixels: np.ndarray, fmt: str | None = None, colour_space: str | None = None, icc: bytes | None = None
) -> Path:
    """Write (H, W[, C]) ``pixels`` to ``path`` (format from the extension; pixel type from the dtype:
    uint8, uint16, float16 -> half, else float), optionally tagged with a colour space or an ICC profile."""
    import OpenImageIO as oiio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    fmt = fmt or {np.dtype(np.uint8): "uint8", np.dtype(np.uint16): "uint16", np.dtype(np.float16): "half"}.get(
        pixels.dtype, "float"
    )
    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, fmt)
    spec.attribute("oiio:UnassociatedAlpha", 1)  # pixels are straight alpha, as texture maps store them
    if colour_space:
        spec.attribute("oiio:ColorSpace", colour_space)
    if icc is not None:
        spec.attribute("ICCProfile", oiio.TypeDesc(f"uint8[{len(icc)}]"), np.frombuffer(icc, dtype=np.uint8))
    out = oiio.ImageOutput.create(str(path))
    assert out is not None and out.open(str(path), spec), oiio.geterror()
    data = pixels.astype(np.float32) if pixels.dtype == np.float16 else pixels
    assert out.write_image(np.ascontiguousarray(data)), out.geterror()
    out.close()
    return path
