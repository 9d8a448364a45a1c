"""Results of QA's expensive content checks, cached by the content they read.

Without it a warm QA run decodes every texture set, measures every environment texel and scans
the whole frame store again although nothing changed (minutes with 4096² maps). Each such check
caches its result per item (a texture set, an environment map, a frame-store segment) in
``<library>/data/qa/check-cache.json`` under a key that is the sha256 of

- the check's name and version (:data:`assetkit.schema.QA_CHECK_VERSIONS`) and assetkit's version;
- the library root (a decoder's message may name an absolute path);
- the parameters and thresholds the check uses, the sha256 of the source files of the modules
  that implement it and the versions of the packages it decodes with (:func:`check_identity`:
  edited code or an upgraded OpenImageIO, numpy, pymeshlab or usd-core re-checks);
- the sha256 of every file the check reads, from :class:`~assetkit.qa.hashcache.HashCache` (a
  file whose stat signature changed is hashed again, so it gets a new key), and the catalog facts
  the result depends on (ids, regions, store ranges).

A result is what the check produced for the item (its findings before a rule judges them, or its
measurements), so a warm report is the same bytes as a cold one; a check that raised is not
cached. The trust is the hash cache's: bit rot that keeps the stat signature is found by
``--rehash``, which takes nothing from this cache and rewrites the entries of the checks it ran.

Format: ``{"version": QA_CHECK_CACHE_VERSION, "checks": {check: {key: result}}}``. A cache that
cannot be read or parsed is ignored with an :class:`~assetkit.errors.AssetkitWarning` (everything
is checked again and the cache rewritten); one of another version is rebuilt silently; one that
cannot be written (read-only library, another process holding the library lock) only costs
speed. Entries of a check that ran are kept only if this run used them, and those of a check no
longer in :data:`~assetkit.schema.QA_CHECK_VERSIONS` are dropped, so the file does not grow with
deleted assets or retired checks.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from types import ModuleType
from typing import Any, TypeVar

import numpy as np

from ..atomic import atomic_write_text
from ..errors import AssetkitError, AssetkitWarning
from ..findings import Finding
from ..hashing import sources_sha256
from ..library import Library
from ..schema import QA_CHECK_CACHE_VERSION, QA_CHECK_VERSIONS
from ..version import __version__
from . import paths

T = TypeVar("T")
Item = TypeVar("Item")
_FIELDS = len(dataclasses.fields(Finding))


def cache_path(library: Library) -> Path:
    return library.path(paths.CHECK_CACHE)


class CheckCache:
    """``partition`` items into cached results and items to check, ``store`` the fresh results.

    ``enabled=False``: neither read nor write, and no key is computed (so no file is hashed for
    one): every check runs. ``rehash=True``: no result is taken from the cache (with
    :class:`HashCache`'s ``rehash``), the fresh ones are written; the entries of checks that did
    not run are kept. ``hits`` / ``misses``: items taken from the cache / checked this run.
    """

    def __init__(self, library: Library, *, enabled: bool = True, rehash: bool = False):
        self.library = library
        self.enabled = enabled
        self.rehash = rehash
        self._root = str(library.root.resolve())
        self._loaded: dict[str, dict[str, Any]] = self._load() if enabled else {}
        self._used: dict[str, dict[str, Any]] = {}  # per check that ran: the entries of this run
        self._dirty = False
        self.hits = 0
        self.misses = 0

    def _load(self) -> dict[str, dict[str, Any]]:
        path = cache_path(self.library)
        try:
            obj = json.loads(path.read_text())
        except FileNotFoundError:
            return {}
        except (OSError, ValueError) as exc:  # unreadable, not UTF-8, not JSON
            return self._ignore(f"cannot be read ({getattr(exc, 'strerror', None) or exc})")
        if not isinstance(obj, dict):
            return self._ignore("is not a JSON object")
        if obj.get("version") != QA_CHECK_CACHE_VERSION:
            return {}  # another assetkit's cache: rebuilt, as every cache is (assetkit.schema)
        checks = obj.get("checks")
        if not isinstance(checks, dict) or not all(isinstance(v, dict) for v in checks.values()):
            return self._ignore("has no valid 'checks' mapping")
        return checks

    def _ignore(self, why: str) -> dict[str, dict[str, Any]]:
        warnings.warn(
            f"QA check cache {cache_path(self.library)} {why}; every check runs again and it is rewritten",
            AssetkitWarning,
            stacklevel=3,
        )
        self._dirty = True
        return {}

    def key(self, check: str, params: Mapping[str, Any], inputs: Mapping[str, Any]) -> str:
        """The cache key of one item of ``check`` (a name in :data:`QA_CHECK_VERSIONS`):
        ``params`` are the thresholds, source digest and package versions of the check
        (:func:`check_identity`), ``inputs`` the sha256 of every file it reads and the catalog
        facts it depends on (JSON-ready values)."""
        material = {
            "check": check,
            "check_version": QA_CHECK_VERSIONS[check],
            "assetkit": __version__,
            "root": self._root,
            "params": params,
            "inputs": inputs,
        }
        text = json.dumps(material, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def lookup(self, check: str, key: str, decode: Callable[[Any], T]) -> T | None:
        """The cached result of ``key`` decoded, or ``None`` (not cached, ``rehash``, or an
        entry ``decode`` rejects with ``TypeError`` / ``ValueError`` / ``KeyError`` /
        ``IndexError``: a damaged entry, checked again and replaced). :meth:`partition` calls it
        with the cache on."""
        used = self._used.setdefault(check, {})
        raw = None if self.rehash else self._loaded.get(check, {}).get(key)
        if raw is not None:
            try:
                value = decode(raw)
            except (TypeError, ValueError, KeyError, IndexError):
                value = None
            if value is not None:
                used[key] = raw
                self.hits += 1
                return value
        self.misses += 1
        return None

    def partition(
        self,
        check: str,
        items: Iterable[Item],
        params: Callable[[], Mapping[str, Any]],
        inputs: Callable[[Item], Mapping[str, Any]],
        decode: Callable[[Any], T],
    ) -> tuple[list[tuple[Item, str | None]], list[tuple[Item, T]]]:
        """``(to check, cached)``: the items of ``check`` (in their order) without a usable
        cached result, each with its key for :meth:`store`, and those with one, each with the
        decoded result. ``params()`` and ``inputs(item)`` (the parts of :meth:`key`) are called
        only when the cache is on: with it off no file is hashed for a key (every key is ``None``)."""
        items = list(items)
        if not self.enabled:
            self.misses += len(items)
            return [(item, None) for item in items], []
        p = params()
        todo: list[tuple[Item, str | None]] = []
        hits: list[tuple[Item, T]] = []
        for item in items:
            key = self.key(check, p, inputs(item))
            value = self.lookup(check, key, decode)
            if value is None:
                todo.append((item, key))
            else:
                hits.append((item, value))
        return todo, hits

    def store(self, check: str, key: str | None, result: Any) -> None:
        """Keep ``result`` (JSON-ready) of ``key`` for the next run (nothing when ``key`` is None:
        the cache is off)."""
        if self.enabled and key is not None:
            self._used.setdefault(check, {})[key] = result
            self._dirty = True

    def save(self) -> None:
        """Write the cache atomically under the library's lock, if it changed; a read-only
        library or a lock held by another process only costs the speed-up next time. Entries of
        a check no longer in :data:`QA_CHECK_VERSIONS` are dropped."""
        if not self.enabled:
            return
        checks = {c: e for c, e in self._loaded.items() if c not in self._used and c in QA_CHECK_VERSIONS}
        checks.update(self._used)
        dirty = (
            self._dirty
            or set(checks) != set(self._loaded)
            or any(set(self._loaded.get(c, {})) != set(e) for c, e in self._used.items())
        )
        if not dirty:
            return
        text = json.dumps({"version": QA_CHECK_CACHE_VERSION, "checks": checks}, sort_keys=True, separators=(",", ":"))
        try:
            with self.library.lock(timeout=0, derived=True):
                atomic_write_text(cache_path(self.library), text)
        except (OSError, AssetkitError):  # read-only, or locked by a writer (LibraryLocked)
            return
        self._dirty = False


def findings_to_json(findings: list[Finding], root: str = "") -> list[list[str]]:
    """Findings as lists of their fields (field order), ``file`` made relative to ``root``."""
    return [list(dataclasses.astuple(dataclasses.replace(f, file=f.file.removeprefix(root)))) for f in findings]


def findings_from_json(rows: Any) -> list[Finding]:
    """The inverse of :func:`findings_to_json` (files stay relative); raises ``TypeError`` /
    ``ValueError`` for anything else."""
    if not isinstance(rows, list):
        raise TypeError("findings must be a list")
    out = []
    for row in rows:
        if not (isinstance(row, list) and len(row) == _FIELDS and all(isinstance(v, str) for v in row)):
            raise ValueError(f"not a finding: {row!r}")
        out.append(Finding(*row))
    return out


def module_params(*modules: ModuleType) -> dict[str, Any]:
    """The module-level constants (UPPER_CASE names) of the modules that implement a check, as
    JSON-ready values by qualified name: its thresholds, so changing any of them changes the
    keys of its cached results. Values that have no JSON form (functions, classes) are left out."""
    out: dict[str, Any] = {}
    for module in modules:
        for name, value in sorted(vars(module).items()):
            if name.isupper() and not name.startswith("_"):
                converted = _jsonable(value)
                if converted is not _NO_JSON:
                    out[f"{module.__name__}.{name}"] = converted
    return out


_NO_JSON = object()


def _jsonable(value: Any) -> Any:
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, np.ndarray):
        return [str(value.dtype), value.tolist()]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        items = [_jsonable(v) for v in value]
        return _NO_JSON if any(v is _NO_JSON for v in items) else items
    if isinstance(value, (set, frozenset)):
        items = [_jsonable(v) for v in value]
        return _NO_JSON if any(v is _NO_JSON for v in items) else sorted(items, key=repr)
    if isinstance(value, Mapping):
        pairs = {str(k): _jsonable(v) for k, v in value.items()}
        return _NO_JSON if any(v is _NO_JSON for v in pairs.values()) else pairs
    return _NO_JSON


NOT_INSTALLED = "not installed"


def package_versions(*names: str) -> dict[str, str]:
    """``{distribution: version}`` from :mod:`importlib.metadata` (``"not installed"`` when
    absent): the decoders a check's results depend on (OpenImageIO, numpy, pymeshlab,
    usd-core, ...; the USD validation cache keys on usd-core's and the NVIDIA validators'
    versions the same way), so upgrading one re-checks what it decodes."""
    out = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = NOT_INSTALLED
    return out


def code_identity(modules: Sequence[ModuleType], packages: Sequence[str]) -> dict[str, Any]:
    """What a check's code is, for its key: the sha256 of the source files of the assetkit
    ``modules`` that implement it (:func:`~assetkit.hashing.sources_sha256`, as the embedded
    library's build key: an edited check never serves a stale result, although an editable
    install keeps version 0.1.0) and the versions of the ``packages`` it decodes with
    (:func:`package_versions`). :data:`~assetkit.schema.QA_CHECK_VERSIONS` stays the explicit
    version, for a change released code must announce."""
    files = {(m.__name__, Path(m.__file__ or "")) for m in modules}
    return {"sources": sources_sha256(files), "packages": package_versions(*packages)}


def check_identity(
    constants: Sequence[ModuleType] | Mapping[str, Any], modules: Sequence[ModuleType], packages: Sequence[str]
) -> dict[str, Any]:
    """The ``params`` of a check's keys: its thresholds (the constants of the ``constants``
    modules, :func:`module_params`, or the values given), and its :func:`code_identity`."""
    values = dict(constants) if isinstance(constants, Mapping) else module_params(*constants)
    return {"constants": values, **code_identity(modules, packages)}
