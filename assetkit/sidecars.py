"""Helpers shared by the strict JSON sidecars of every domain (clothing ``asset.json``,
environment ``<name>.json``, hair ``asset.json``): reading a file into a JSON object with
a clear :class:`~assetkit.errors.BadSidecar`, and the value tests the validators use."""

from __future__ import annotations

import json
import math
from pathlib import Path

from .errors import BadSidecar, UnreadableFile


def is_number(v) -> bool:
    """A finite JSON number (booleans are not numbers)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def type_name(v) -> str:
    """The JSON type name of a parsed value, for messages ("string", "array", ...)."""
    return {dict: "object", list: "array", str: "string", bool: "boolean", type(None): "null"}.get(
        type(v), "number" if isinstance(v, (int, float)) else type(v).__name__
    )


def reject_constant(name: str):
    """``json.loads(parse_constant=...)``: NaN and Infinity are not JSON."""
    raise ValueError(f"{name} is not allowed")


def read_json(path: str | Path, what: str):
    """Parse the UTF-8 JSON file ``path`` (called ``what`` in messages); :class:`BadSidecar`
    for a missing, non-UTF-8 or invalid file, :class:`UnreadableFile` for an I/O error."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise BadSidecar(f"{what} is missing", path=path) from None
    except UnicodeDecodeError:
        raise BadSidecar(f"{what} is not UTF-8 text", path=path) from None
    except OSError as exc:
        raise UnreadableFile(f"{what} cannot be read ({exc.strerror or exc})", path=path) from None
    try:
        return json.loads(text, parse_constant=reject_constant)
    except ValueError as exc:
        raise BadSidecar(f"{what} is not valid JSON ({exc})", path=path) from None
