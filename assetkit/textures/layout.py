"""Texture roots on disk: ``<root>/face/<id>_<map>.<ext>``, ``<root>/body/<id>_<map>.<ext>``,
optional sidecar ``<root>/<region>/<id>.json``.

``<map>`` is one of :data:`MAP_ROLES` (the id is everything before the last ``_``). Texture ids
are ``face/<id>`` and ``body/<id>``. The sidecar is a JSON object with only the keys
``gender`` (male | female | neutral), ``source`` and ``licence`` (``license`` is accepted as
the same key); any other key is an error.
"""

from __future__ import annotations

import functools
import json
import unicodedata
from dataclasses import dataclass, field
from pathlib import Path

from ..budgets import MAX_JSON_BYTES, MAX_JSON_DEPTH
from ..errors import AssetkitError, BadImage, BadSidecar, DuplicateAsset, NotAFile, UnknownGender, UnsupportedFormat
from ..safe_io import json_depth_exceeds, read_regular_bytes
from .imageio import EXTENSIONS

REGIONS = ("face", "body")
MAP_ROLES = ("albedo", "displacement", "bump", "normal", "mask")
GENDERS = ("male", "female", "neutral")
SIDECAR_KEYS = ("gender", "source", "licence")
_SIDECAR_ALIASES = {"license": "licence"}
_IMAGE_LIKE = set(EXTENSIONS) | {".gif", ".bmp", ".tga", ".webp", ".hdr", ".psd", ".jp2", ".dds", ".ktx", ".heic"}


@dataclass
class TextureSetSource:
    """One texture set found on disk, before any pixel is read."""

    region: str
    name: str
    root: Path
    maps: dict[str, Path] = field(default_factory=dict)
    sidecar: Path | None = None
    errors: list[AssetkitError] = field(default_factory=list)

    @property
    def texture_id(self) -> str:
        return f"{self.region}/{self.name}"

    def files(self) -> list[Path]:
        out = [self.maps[r] for r in MAP_ROLES if r in self.maps]
        return out + ([self.sidecar] if self.sidecar else [])

    def rel(self, path: Path) -> str:
        """``path`` relative to the ingested root, POSIX separators (what the catalog records)."""
        return path.relative_to(self.root).as_posix()


@dataclass
class Discovery:
    sets: list[TextureSetSource] = field(default_factory=list)
    ignored: list[tuple[Path, str]] = field(default_factory=list)


def name_problem(name: str) -> str | None:
    """Why ``name`` cannot be a texture id (non-UTF-8, separators, dot-dot, control chars), or None."""
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        return f"name {name.encode('utf-8', 'surrogateescape')!r} is not valid UTF-8; rename the file"
    if not name or not name.strip():
        return "texture id is empty"
    if "\\" in name or "/" in name:
        return f"texture id {name!r} contains a path separator"
    if name.startswith(".") or ".." in name:
        return f"texture id {name!r} starts with '.' or contains '..'"
    if any(unicodedata.category(ch).startswith("C") for ch in name):
        return f"texture id {name!r} contains control or unprintable characters"
    if name != name.strip():
        return f"texture id {name!r} has leading or trailing whitespace"
    return None


def split_map_name(stem: str) -> tuple[str, str] | None:
    """``("id", "role")`` of a file stem ``<id>_<role>``, or None when it has no known role."""
    if "_" not in stem:
        return None
    name, role = stem.rsplit("_", 1)
    role = role.lower()
    return (name, role) if role in MAP_ROLES else None


def is_texture_root(path: Path) -> bool:
    """True if ``path`` has a ``face/`` or ``body/`` folder holding at least one ``<id>_<map>`` image."""
    for region in REGIONS:
        folder = path / region
        if not folder.is_dir():
            continue
        try:
            for entry in folder.iterdir():
                if entry.suffix.lower() in _IMAGE_LIKE and split_map_name(entry.stem):
                    return True
        except OSError:
            continue
    return False


def _set_named(
    sets: dict[str, TextureSetSource], folded: dict[str, str], region: str, root: Path, name: str
) -> TextureSetSource:
    """The set ``name`` of ``region``, created on first mention (``sets`` and ``folded``, the
    casefolded ids seen, are the region's state)."""
    if name not in sets:
        sets[name] = TextureSetSource(region, name, root)
        key = name.casefold()
        if key in folded and folded[key] != name:
            # Ids differing only in case collide on case-insensitive file systems and
            # in renderers' material names: reject both.
            other = sets[folded[key]]
            msg = f"texture ids {region}/{other.name!r} and {region}/{name!r} differ only in case"
            other.errors.append(DuplicateAsset(msg, asset_id=other.texture_id))
            sets[name].errors.append(DuplicateAsset(msg, asset_id=f"{region}/{name}"))
        folded.setdefault(key, name)
    return sets[name]


def discover(root: Path) -> Discovery:
    """All texture sets under one root, sorted by id. Problems found from names alone (an
    unsupported format, two files for one map, a bad name) are attached to the set."""
    found = Discovery()
    for region in REGIONS:
        folder = root / region
        if not folder.is_dir():
            continue
        sets: dict[str, TextureSetSource] = {}
        get = functools.partial(_set_named, sets, {}, region, root)

        for entry in sorted(folder.iterdir(), key=lambda p: p.name):
            if entry.name.startswith("."):
                continue
            if entry.is_dir():
                parsed = split_map_name(Path(entry.name).stem) if entry.suffix.lower() in _IMAGE_LIKE else None
                if parsed:
                    s = get(parsed[0])
                    s.maps.setdefault(parsed[1], entry)
                    s.errors.append(
                        NotAFile(f"is a directory, but named like a {parsed[1]} map", path=entry, asset_id=s.texture_id)
                    )
                else:
                    found.ignored.append((entry, "folder inside a texture region is not read"))
                continue
            suffix = entry.suffix.lower()
            if suffix == ".json":
                s = get(entry.stem)
                s.sidecar = entry
                continue
            parsed = split_map_name(entry.stem)
            if parsed is None:
                found.ignored.append((entry, f"not named <id>_<map>{suffix} with <map> in {', '.join(MAP_ROLES)}"))
                continue
            name, role = parsed
            s = get(name)
            if role in s.maps:
                s.errors.append(
                    DuplicateAsset(
                        f"two files for the {role} map: {s.maps[role].name} and {entry.name}",
                        path=entry,
                        asset_id=s.texture_id,
                    )
                )
                continue
            s.maps[role] = entry
            if suffix not in EXTENSIONS:
                s.errors.append(
                    UnsupportedFormat(
                        f"unsupported image format {entry.suffix!r} for the {role} map; assetkit reads "
                        f"{' '.join(sorted(EXTENSIONS))}",
                        path=entry,
                        asset_id=s.texture_id,
                    )
                )
        for name in sorted(sets):
            s = sets[name]
            problem = name_problem(name)
            if problem:
                s.errors.insert(0, BadImage(problem, path=(s.files() or [folder])[0], asset_id=None))
            elif "albedo" not in s.maps:
                what = ", ".join(p.name for p in s.files())
                s.errors.append(
                    BadImage(
                        f"texture set has no albedo map (found {what})",
                        path=(s.files() or [folder])[0],
                        asset_id=s.texture_id,
                    )
                )
            found.sets.append(s)
    return found


def read_sidecar(path: Path) -> dict:
    """The validated sidecar: ``{"gender", "source", "licence"}`` (missing keys are "")."""
    raw = read_regular_bytes(path, MAX_JSON_BYTES, "sidecar", allow_empty=True)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise BadSidecar("sidecar is not UTF-8 text", path=path) from None
    try:
        if json_depth_exceeds(text, MAX_JSON_DEPTH):
            raise BadSidecar(f"sidecar nests deeper than {MAX_JSON_DEPTH} levels", path=path)
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise BadSidecar(
            f"sidecar is not valid JSON (line {exc.lineno} column {exc.colno}: {exc.msg})", path=path
        ) from None
    except RecursionError:
        raise BadSidecar("sidecar nests too deeply to parse", path=path) from None
    if not isinstance(data, dict):
        raise BadSidecar(f"sidecar must be a JSON object, got {type(data).__name__}", path=path)
    out = {k: "" for k in SIDECAR_KEYS}
    for key, value in data.items():
        k = _SIDECAR_ALIASES.get(key, key)
        if k not in SIDECAR_KEYS:
            raise BadSidecar(f"unknown sidecar key {key!r}; allowed keys: {', '.join(SIDECAR_KEYS)}", path=path)
        if not isinstance(value, str):
            raise BadSidecar(f"sidecar key {key!r} must be a string, got {type(value).__name__}", path=path)
        out[k] = value
    if out["gender"]:
        g = out["gender"].strip().lower()
        if g not in GENDERS:
            raise UnknownGender(f"sidecar gender {out['gender']!r} is not one of {', '.join(GENDERS)}", path=path)
        out["gender"] = g
    return out
