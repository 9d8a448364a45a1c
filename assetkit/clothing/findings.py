"""The check ids of clothing's checks (maps, meshes) and the factory of their findings.

Every clothing check returns the shared :class:`~assetkit.findings.Finding`, so ingest, QA and
tests see one shape.
"""

from __future__ import annotations

from ..findings import Finding, check_finding, errors, warnings

__all__ = ["CHECKS", "Finding", "errors", "finding", "warnings"]

# Every check id a clothing check can report, with what it checks (for ``qa --list-rules``).
CHECKS: dict[str, str] = {
    "maps.present": "the five required maps (albedo, displacement, normal, roughness, metallic) exist, one file each",
    "maps.readable": "every map decodes with OpenImageIO",
    "maps.resolution": "all maps share one resolution of at least 64x64",
    "maps.channels": "albedo RGB(A), normal RGB, scalar maps one channel or identical channels",
    "maps.finite": "no NaN or Inf texel",
    "maps.colour_space": "albedo is sRGB-encoded; data maps carry no ICC profile (read raw)",
    "maps.displacement_depth": "displacement is 16-bit or float (8-bit bands)",
    "maps.normal": "the normal map decodes to near-unit vectors with positive mean z",
    "maps.range": "roughness, metallic and opacity lie in [0, 1]",
    "maps.coverage": "the garment covers some texels (displacement off the midlevel or opacity > 0)",
    "mesh.present": "exactly one mesh.obj / mesh.ply / mesh.usd[a|c]",
    "mesh.load": "the mesh loads and has vertices and faces",
    "mesh.finite": "vertex positions are finite",
    "mesh.counts": "vertex and face counts (warning above 200k faces)",
    "mesh.manifold": "no non-manifold edges or vertices",
    "mesh.unreferenced": "every vertex is used by a face",
    "mesh.boundary": "boundary edges and holes (an open shell; information)",
    "mesh.components": "connected components (information)",
    "mesh.zero_area": "no zero-area faces",
    "mesh.normals": "the file carries vertex normals",
    "mesh.size": "largest bounding-box side 0.02-0.6 m (flags centimetre and millimetre files)",
    "mesh.textures": "every image beside the mesh decodes",
    "mesh.uv": "material textures beside the mesh have texture coordinates to be bound by; UVs finite",
    "files.present": "every catalogued file exists in the library",
    "files.sha256": "every catalogued file still has its recorded sha256",
}


def finding(severity: str, check: str, message: str, asset: str = "", file: str = "") -> Finding:
    """A clothing check's :class:`~assetkit.findings.Finding`; ``check`` must be one of :data:`CHECKS`.

    ``file`` is relative to the asset folder."""
    if check not in CHECKS:
        raise ValueError(f"unknown check id {check!r}; add it to CHECKS")
    return check_finding(severity, check, message, asset, file)
