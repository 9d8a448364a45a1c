"""``library_info``: a JSON-friendly summary of what a library holds, one section per domain."""

from __future__ import annotations

from . import domains
from .library import Library


def library_info(library: Library) -> dict:
    """``{"library", "content_hash", <domain>: <its summary>, ...}`` in registry order."""
    out: dict = {"library": str(library.root), "content_hash": library.content_hash()}
    for domain in domains.DOMAINS:
        if domain.summarise is not None:
            out[domain.name] = domain.summarise(library)
    return out
