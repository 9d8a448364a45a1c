"""Strict validation of an environment map's optional sidecar ``<name>.json``.

===================  ============================================================  =========
key                  value                                                         default
===================  ============================================================  =========
tags                 list of strings                                               ``[]``
licence              non-empty string                                              ``""``
setting              ``"indoor"`` or ``"outdoor"``                                 ``""``
rotation_offset_deg  degrees about +Y (the up axis) that turn the map to its        ``0``
                     calibrated orientation (e.g. north at -Z); in (-360, 360)
exposure_ev          the map's calibrated exposure in stops (EV), in [-20, 20]     ``0``
===================  ============================================================  =========

Every key is optional; an unknown key, a wrong type or a value out of range is an error, and
all problems of one file are reported together in one :class:`~assetkit.errors.BadSidecar`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from ..errors import BadSidecar
from ..sidecars import is_number, read_json, sidecar_dict, sidecar_fields, type_name

SETTINGS = ("indoor", "outdoor")
MAX_EXPOSURE_EV = 20.0
KEYS = ("tags", "licence", "setting", "rotation_offset_deg", "exposure_ev")


@dataclass(frozen=True)
class EnvSidecar:
    """A validated sidecar with defaults filled in (``setting`` ``""``: not stated)."""

    tags: tuple[str, ...] = ()
    licence: str = ""
    setting: str = ""
    rotation_offset_deg: float = 0.0
    exposure_ev: float = 0.0

    def to_dict(self) -> dict:
        return sidecar_dict(self)

    @classmethod
    def from_dict(cls, d: dict) -> EnvSidecar:
        """Inverse of :meth:`to_dict` (trusted input: the catalog)."""
        return cls(**sidecar_fields(d))


def parse_sidecar(data) -> EnvSidecar:
    """Validate a parsed sidecar object; :class:`BadSidecar` listing every problem."""
    if not isinstance(data, dict):
        raise BadSidecar(f"sidecar must hold a JSON object, got {type_name(data)}")
    problems = [f"unknown key {k!r}; allowed keys: {', '.join(KEYS)}" for k in sorted(set(data) - set(KEYS))]
    checks = {
        "tags": (lambda v: isinstance(v, list) and all(isinstance(t, str) for t in v), "an array of strings"),
        "licence": (lambda v: isinstance(v, str) and v.strip() != "", "a non-empty string"),
        "setting": (lambda v: v in SETTINGS, f"one of {', '.join(SETTINGS)}"),
        "rotation_offset_deg": (lambda v: is_number(v) and -360 < v < 360, "a number of degrees in (-360, 360)"),
        "exposure_ev": (
            lambda v: is_number(v) and abs(v) <= MAX_EXPOSURE_EV,
            f"a number of stops in [-{MAX_EXPOSURE_EV:g}, {MAX_EXPOSURE_EV:g}]",
        ),
    }
    out: dict = {}
    for key, (ok, what) in checks.items():
        if key in data:
            v = data[key]
            if ok(v):
                out[key] = tuple(v) if key == "tags" else (float(v) if is_number(v) else v)
            else:
                problems.append(f"{key!r} must be {what}, got {type_name(v)} {json.dumps(v)[:40]}")
    if problems:
        raise BadSidecar("sidecar: " + "; ".join(problems))
    return EnvSidecar(**out)


def read_sidecar(path: str | Path) -> EnvSidecar:
    """Read and validate ``<name>.json``; a missing file gives the defaults."""
    path = Path(path)
    if not path.exists():
        return EnvSidecar()
    data = read_json(path, path.name)
    try:
        return parse_sidecar(data)
    except BadSidecar as exc:
        raise BadSidecar(exc.message, path=path) from None
