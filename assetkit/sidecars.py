"""Helpers shared by the strict JSON sidecars of every domain (clothing ``asset.json``,
environment ``<name>.json``, hair ``asset.json``): the value tests the validators use and
reading a sidecar through the read guard (:mod:`assetkit.safe_io`) with clear errors."""

from __future__ import annotations

import math
import os
from dataclasses import asdict
from pathlib import Path

from .errors import BadSidecar
from .safe_io import load_json_file


def is_number(v) -> bool:
    """A finite JSON number (booleans are not numbers)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def type_name(v) -> str:
    """The JSON type name of a parsed value, for messages ("string", "array", ...)."""
    return {dict: "object", list: "array", str: "string", bool: "boolean", type(None): "null"}.get(
        type(v), "number" if isinstance(v, (int, float)) else type(v).__name__
    )


def read_json(path: str | Path, what: str):
    """Parse the sidecar ``path`` (called ``what`` in messages): a regular file of bounded size,
    UTF-8, nesting bounded, no NaN/Infinity; :class:`BadSidecar` when missing or malformed."""
    if not os.path.lexists(path):
        raise BadSidecar(f"{what} is missing", path=path)
    return load_json_file(path, what, BadSidecar)


def sidecar_dict(sidecar) -> dict:
    """A sidecar dataclass as its JSON-friendly dict (``tags`` a list): what a catalog stores."""
    d = asdict(sidecar)
    d["tags"] = list(sidecar.tags)
    return d


def sidecar_fields(d: dict) -> dict:
    """The inverse of :func:`sidecar_dict` as constructor keywords (``tags`` a tuple, ``()`` when
    absent); trusted input: the catalog."""
    return {**d, "tags": tuple(d.get("tags", ()))}
