"""Pictures of clothing assets, shared by the QA report and the catalog browser (PNG bytes).

Garments: albedo and displacement thumbnails and the coverage mask over the body's UV layout
(the texture catalog's body region mask, when it has one). Accessories: the stored source
mesh drawn front and three-quarter. A file that does not read gives no picture (QA reports it).
"""

from __future__ import annotations

import numpy as np

from ..library import Library
from . import images as I

LAYOUT_SIZE = 128


def body_uv_layout(library: Library, size: int = LAYOUT_SIZE) -> np.ndarray | None:
    """The body's UV islands, bool (size, size), from the texture catalog's body region mask, or None."""
    from ..textures.catalog import read_catalog

    rel = read_catalog(library).region_masks.get("body", (None, None))[0]
    return I.layout_mask(library.root / rel if rel else None, size)


def garment_pictures(library: Library, entry, layout: np.ndarray | None, size: int = 96) -> list[tuple[str, bytes]]:
    """(caption, PNG) for a garment's albedo, displacement and coverage over ``layout`` (bool
    (size, size) from :func:`body_uv_layout`, or None), each ``size`` pixels on the longer side."""
    out = []
    for role, kind in (("albedo", "colour"), ("displacement", "scalar")):
        rel = entry.maps.get(role)
        rgb = I.map_thumbnail(library.root / rel, kind, "sRGB", size) if rel else None
        if rgb is not None:
            out.append((role, I.png_bytes(rgb)))
    if entry.coverage:
        try:
            cov = np.load(library.root / entry.coverage, allow_pickle=False)
        except (OSError, ValueError):
            cov = None
        if cov is not None and cov.ndim == 2:
            out.append(("coverage on the body UV layout", I.png_bytes(I.coverage_over_layout(cov, layout, size))))
    return out


def accessory_mesh(library: Library, entry):
    """The accessory's stored source mesh (``files/mesh.*``) as :class:`~assetkit.clothing.meshes.MeshData`, or None."""
    from ..clothing.meshes import load_mesh

    for rel in sorted(entry.files):
        if rel.rsplit("/", 1)[-1].startswith("mesh."):
            try:
                return load_mesh(library.root / rel)
            except Exception:  # a broken mesh is a QA finding; the page only lacks its drawing
                return None
    return None


def accessory_picture(library: Library, entry, size: int = 96) -> bytes | None:
    """PNG of the accessory mesh, front and three-quarter, or None."""
    mesh = accessory_mesh(library, entry)
    return None if mesh is None else I.png_bytes(I.mesh_drawing(mesh.points, mesh.faces, size))
