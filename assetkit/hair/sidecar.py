"""Strict validation of a hair asset's ``asset.json``.

============  ==========================================================================
key           value
============  ==========================================================================
kind          ``scalp``, ``eyebrows``, ``eyelashes`` or ``beard``; must match the folder
name          the asset's folder name
gender_fit    ``male``, ``female`` or ``unisex``
melanin       0..1, the authored colour as a principled hair shader's melanin amount
redness       0..1, the shader's melanin redness (pheomelanin share)
length        ``short``, ``medium`` or ``long``; required for scalp and beard, optional
              for eyebrows and eyelashes
tags          list of strings (default ``[]``)
licence       non-empty string
============  ==========================================================================

Every problem of a file is reported together in one :class:`~assetkit.errors.BadSidecar`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from ..errors import BadSidecar
from ..sidecars import is_number, read_json, sidecar_dict, sidecar_fields, type_name
from .paths import KINDS, SIDECAR_NAME

GENDER_FITS = ("male", "female", "unisex")
LENGTHS = ("short", "medium", "long")
LENGTH_OPTIONAL = ("eyebrows", "eyelashes")
KEYS = ("kind", "name", "gender_fit", "melanin", "redness", "length", "tags", "licence")


@dataclass(frozen=True)
class HairSidecar:
    kind: str
    name: str
    gender_fit: str
    melanin: float
    redness: float
    licence: str
    length: str = ""  # "" where the sidecar leaves it out (eyebrows, eyelashes)
    tags: tuple[str, ...] = ()

    @property
    def asset_id(self) -> str:
        return f"{self.kind}/{self.name}"

    def to_dict(self) -> dict:
        return sidecar_dict(self)

    @classmethod
    def from_dict(cls, d: dict) -> HairSidecar:
        """Inverse of :meth:`to_dict` (trusted input: the catalog)."""
        return cls(**sidecar_fields(d))


def parse_sidecar(data, folder_kind: str | None = None, folder_name: str | None = None) -> HairSidecar:
    """Validate a parsed ``asset.json``; :class:`BadSidecar` listing every problem."""
    if not isinstance(data, dict):
        raise BadSidecar(f"asset.json must hold a JSON object, got {type_name(data)}")
    problems = [f"unknown key {k!r}; allowed keys: {', '.join(KEYS)}" for k in sorted(set(data) - set(KEYS))]
    kind = data.get("kind")
    length_required = kind not in LENGTH_OPTIONAL
    checks = {
        "kind": (lambda v: v in KINDS, f"one of {', '.join(KINDS)}", True),
        "name": (lambda v: isinstance(v, str) and v.strip() != "" and "/" not in v, "a non-empty string", True),
        "gender_fit": (lambda v: v in GENDER_FITS, f"one of {', '.join(GENDER_FITS)}", True),
        "melanin": (lambda v: is_number(v) and 0 <= v <= 1, "a number in [0, 1]", True),
        "redness": (lambda v: is_number(v) and 0 <= v <= 1, "a number in [0, 1]", True),
        "length": (lambda v: v in LENGTHS, f"one of {', '.join(LENGTHS)}", length_required),
        "tags": (lambda v: isinstance(v, list) and all(isinstance(t, str) for t in v), "an array of strings", False),
        "licence": (lambda v: isinstance(v, str) and v.strip() != "", "a non-empty string", True),
    }
    out: dict = {}
    for key, (ok, what, required) in checks.items():
        if key not in data:
            if required:
                problems.append(f"missing key {key!r} ({what})")
            continue
        v = data[key]
        if not ok(v):
            problems.append(f"{key!r} must be {what}, got {type_name(v)} {json.dumps(v)[:40]}")
            continue
        out[key] = tuple(v) if key == "tags" else (float(v) if key in ("melanin", "redness") else v)
    if folder_kind is not None and out.get("kind", folder_kind) != folder_kind:
        problems.append(f"kind {out['kind']!r} does not match the folder {folder_kind!r}")
    if folder_name is not None and out.get("name", folder_name) != folder_name:
        problems.append(f"name {out['name']!r} does not match the folder {folder_name!r}")
    if problems:
        raise BadSidecar("asset.json: " + "; ".join(problems))
    return HairSidecar(**out)


def read_sidecar(path: str | Path, folder_kind: str | None = None, folder_name: str | None = None) -> HairSidecar:
    path = Path(path)
    data = read_json(path, SIDECAR_NAME)
    try:
        return parse_sidecar(data, folder_kind, folder_name)
    except BadSidecar as exc:
        raise BadSidecar(exc.message, path=path) from None
