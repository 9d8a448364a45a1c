"""Strict validation of a clothing asset's ``asset.json``.

Every problem in a sidecar is collected and reported together in one :class:`BadSidecar`
(unknown keys, missing keys, wrong types, values out of range), so one edit fixes a file.

Keys (garment = top, bottom, gloves, watch, bracelet, ring; accessory = headwear, facewear,
glasses; see :mod:`.categories`):

=======================  ==========  ======================================================
key                      applies to  value
=======================  ==========  ======================================================
category                 all         one of the category names; must match the folder
name                     all         the asset's folder name
licence                  all         non-empty string
tags                     all         list of strings (default ``[]``)
gender_fit               all         male, female or unisex (default unisex)
displacement_scale       garment     metres per unit of displacement value, > 0, <= 0.2
displacement_midlevel    garment     displacement value meaning "on the skin", in [0, 1]
normal_convention        garment     opengl (+Y up) or directx (+Y down)
layer                    garment     integer draw order; higher is worn over lower
side                     sided       left, right or both (gloves, watch, bracelet, ring)
one_piece                top         true for a one-piece (dress, overall): no bottom worn
attach                   accessory   4x4 matrix (rows), the mesh's transform relative to its
                                     parent joint in USD's row-vector convention (translation
                                     in the last row, metres); identity when absent
=======================  ==========  ======================================================
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from ..budgets import MAX_JSON_BYTES
from ..errors import BadSidecar
from ..safe_io import parse_json_text, read_regular_bytes
from ..sidecars import is_number as _is_number
from ..sidecars import sidecar_dict, sidecar_fields
from ..sidecars import type_name as _type_name
from .categories import ACCESSORY, GARMENT, GENDER_FITS, SIDES, category, category_names, require_category

SIDECAR_NAME = "asset.json"
MAX_DISPLACEMENT_SCALE = 0.2  # metres; a larger scale is almost surely centimetres
NORMAL_CONVENTIONS = ("opengl", "directx")
IDENTITY = ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0))

_COMMON = {"category", "name", "licence", "tags", "gender_fit"}
_GARMENT = {"displacement_scale", "displacement_midlevel", "normal_convention", "layer", "side", "one_piece"}
_ACCESSORY = {"attach"}


@dataclass(frozen=True)
class Sidecar:
    """A validated sidecar with defaults filled in (``side`` is "" where it does not apply)."""

    category: str
    name: str
    licence: str
    kind: str
    tags: tuple[str, ...] = ()
    gender_fit: str = "unisex"
    displacement_scale: float = 0.0
    displacement_midlevel: float = 0.0
    normal_convention: str = ""
    layer: int = 0
    side: str = ""
    one_piece: bool = False
    attach: tuple[tuple[float, ...], ...] = field(default=IDENTITY)

    @property
    def asset_id(self) -> str:
        return f"{self.category}/{self.name}"

    def to_dict(self) -> dict:
        """JSON-friendly, sorted-stable form (what the catalog stores)."""
        d = sidecar_dict(self)
        d["attach"] = [list(r) for r in self.attach]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Sidecar:
        """Inverse of :meth:`to_dict` (trusted input: the catalog)."""
        d = sidecar_fields(d)
        d["attach"] = tuple(tuple(float(v) for v in r) for r in d.get("attach", IDENTITY))
        return cls(**d)


def parse_sidecar(data: dict, folder_category: str | None = None, folder_name: str | None = None) -> Sidecar:
    """Validate a parsed ``asset.json`` object; raise :class:`BadSidecar` listing every problem.

    ``folder_category``/``folder_name``: where the asset sits (``<category>/<name>/``); the
    sidecar must agree with them, so an asset id never depends on which one you read.
    """
    if not isinstance(data, dict):
        raise BadSidecar(f"asset.json must hold a JSON object, got {_type_name(data)}")
    problems: list[str] = []
    cat_name = data.get("category")
    cat = category(cat_name) if isinstance(cat_name, str) else None
    if "category" not in data:
        problems.append("missing key 'category'")
    elif cat is None:
        problems.append(f"unknown category {cat_name!r}; expected one of {', '.join(category_names())}")
    elif folder_category is not None and cat_name != folder_category:
        problems.append(f"category {cat_name!r} does not match the folder {folder_category!r}")

    allowed = set(_COMMON)
    if cat is not None:
        allowed |= _GARMENT if cat.kind == GARMENT else _ACCESSORY
    else:
        allowed |= _GARMENT | _ACCESSORY  # category unknown: do not also flag its other keys
    for key in sorted(set(data) - allowed):
        if cat is not None and key in (_GARMENT | _ACCESSORY):
            other = "garments" if key in _GARMENT else "mesh accessories"
            problems.append(f"key {key!r} applies only to {other}, not to category {cat.name!r}")
        else:
            problems.append(f"unknown key {key!r}; allowed keys: {', '.join(sorted(allowed))}")

    def need(key: str, check, what: str, required: bool = True):
        if key not in data:
            if required:
                problems.append(f"missing key {key!r} ({what})")
            return None
        v = data[key]
        if not check(v):
            problems.append(f"{key!r} must be {what}, got {_type_name(v)} {json.dumps(v)[:40]}")
            return None
        return v

    name = need("name", lambda v: isinstance(v, str) and v.strip() != "" and "/" not in v, "a non-empty string")
    if name is not None and folder_name is not None and name != folder_name:
        problems.append(f"name {name!r} does not match the folder {folder_name!r}")
    licence = need("licence", lambda v: isinstance(v, str) and v.strip() != "", "a non-empty string")
    tags = need(
        "tags",
        lambda v: isinstance(v, list) and all(isinstance(t, str) for t in v),
        "an array of strings",
        required=False,
    )
    gender_fit = need("gender_fit", lambda v: v in GENDER_FITS, f"one of {', '.join(GENDER_FITS)}", required=False)
    values: dict = {}
    if cat is not None and cat.kind == GARMENT:
        values["displacement_scale"] = need(
            "displacement_scale",
            lambda v: _is_number(v) and 0 < v <= MAX_DISPLACEMENT_SCALE,
            f"a number of metres in (0, {MAX_DISPLACEMENT_SCALE:g}] (is it in centimetres?)",
        )
        values["displacement_midlevel"] = need(
            "displacement_midlevel", lambda v: _is_number(v) and 0 <= v <= 1, "a number in [0, 1]"
        )
        values["normal_convention"] = need(
            "normal_convention", lambda v: v in NORMAL_CONVENTIONS, f"one of {', '.join(NORMAL_CONVENTIONS)}"
        )
        values["layer"] = need(
            "layer",
            lambda v: isinstance(v, int) and not isinstance(v, bool) and -100 <= v <= 100,
            "an integer in [-100, 100]",
        )
        if cat.sided:
            values["side"] = need("side", lambda v: v in SIDES, f"one of {', '.join(SIDES)}")
        elif "side" in data:
            sided = ", ".join(c for c in category_names(GARMENT) if require_category(c).sided)
            problems.append(f"key 'side' applies only to {sided}")
        if "one_piece" in data:
            if cat.name != "top":
                problems.append("key 'one_piece' applies only to category 'top'")
            else:
                values["one_piece"] = need("one_piece", lambda v: isinstance(v, bool), "true or false")
    elif cat is not None and cat.kind == ACCESSORY and "attach" in data:
        values["attach"] = need("attach", _is_matrix, "a 4x4 array of numbers (rows) whose last column is 0, 0, 0, 1")
    if problems:
        raise BadSidecar("asset.json: " + "; ".join(problems))
    assert cat is not None  # for type checkers: problems would have been raised
    out = dict(category=cat.name, name=name, licence=licence, kind=cat.kind)
    if tags is not None:
        out["tags"] = tuple(tags)
    if gender_fit is not None:
        out["gender_fit"] = gender_fit
    for key, v in values.items():
        if v is None:
            continue
        if key in ("displacement_scale", "displacement_midlevel"):
            v = float(v)
        elif key == "attach":
            v = tuple(tuple(float(x) for x in row) for row in v)
        out[key] = v
    return Sidecar(**out)


def _is_matrix(v) -> bool:
    if not (isinstance(v, list) and len(v) == 4):
        return False
    if not all(isinstance(r, list) and len(r) == 4 and all(_is_number(x) for x in r) for r in v):
        return False
    # USD row-vector matrices keep the projective column at (0, 0, 0, 1).
    return all(abs(v[i][3] - (1.0 if i == 3 else 0.0)) < 1e-9 for i in range(4))


def read_sidecar(path: str | Path, folder_category: str | None = None, folder_name: str | None = None) -> Sidecar:
    """Read and validate ``<asset folder>/asset.json`` (UTF-8 JSON)."""
    path = Path(path)
    if not os.path.lexists(path):
        raise BadSidecar("asset.json is missing", path=path)
    raw = read_regular_bytes(path, MAX_JSON_BYTES, "asset.json", allow_empty=True)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise BadSidecar("asset.json is not UTF-8 text", path=path) from None
    data = parse_json_text(text, path, "asset.json", BadSidecar)
    try:
        return parse_sidecar(data, folder_category, folder_name)
    except BadSidecar as exc:
        raise BadSidecar(exc.message, path=path) from None
