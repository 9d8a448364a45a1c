"""What the rules of one QA run share: the library, each catalog read once, file hashes.

A catalog that cannot be read makes every rule that needs it report *could not check* (via
:class:`~assetkit.qa.findings.CannotCheck`) instead of aborting the run.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from ..errors import AssetkitError
from ..library import Library
from ..progress import NULL_PROGRESS, ProgressSink
from .checkcache import CheckCache
from .findings import CannotCheck
from .hashcache import MISSING, HashCache


@dataclass(frozen=True)
class FileRef:
    """A file a catalog references: path relative to the library root and its recorded sha256:
    ``None`` where the format records none by design (presence is checked), ``""`` where one
    should be recorded but is not (an older library: the hash rule could not check it)."""

    catalog: str
    asset: str
    file: str
    sha256: str | None


class QAContext:
    """What the rules of one run share.

    ``readers``: ``{domain: read_catalog(library)}`` for every domain with a catalog (the
    registry's, passed in by :func:`~assetkit.qa.run.run_qa`); each catalog is read once, on
    first use. ``selected``: the rules of this run (the USD rules validate in one pass for all
    selected validators). ``checks``: results of content checks cached by the hashes of what they
    read (:mod:`assetkit.qa.checkcache`; off unless given). ``memo``: what a rule computes once
    per run for itself and the rules after it, by key (``"referenced_files"``, ``"store_scan"``,
    ``"texture_coverage"``, ...); the one place rules keep state, never ad-hoc attributes.
    """

    def __init__(
        self,
        library: Library,
        hashes: HashCache | None = None,
        progress: ProgressSink = NULL_PROGRESS,
        fit_classes: bool = True,
        *,
        readers: Mapping[str, Callable[[Library], Any]] | None = None,
        selected: Sequence[object] = (),
        checks: CheckCache | None = None,
    ):
        self.library = library
        self.hashes = hashes or HashCache(library)
        self.progress = progress
        self.fit_classes = fit_classes
        self.readers = dict(readers or {})
        self.selected = list(selected)
        self.checks = checks or CheckCache(library, enabled=False)
        self.memo: dict[str, Any] = {}
        self._catalogs: dict[str, Any] = {}

    def catalog(self, domain: str) -> Any:
        """The domain's catalog, ``None`` if its layer is absent; raises :class:`CannotCheck` if
        the layer cannot be read (or no reader was given for the domain)."""
        if domain not in self._catalogs:
            reader = self.readers.get(domain)
            if reader is None:
                raise CannotCheck(f"no reader for the {domain} catalog in this QA run")
            value: Any = None
            if self.library.catalog(domain).exists():
                try:
                    value = reader(self.library)
                except AssetkitError as exc:
                    value = exc
            self._catalogs[domain] = value
        value = self._catalogs[domain]
        if isinstance(value, AssetkitError):
            raise CannotCheck(f"the {domain} catalog cannot be read: {value.message}", file=f"catalogs/{domain}.usda")
        return value

    @property
    def poses(self):
        """The pose catalog (:meth:`catalog` of ``"poses"``)."""
        return self.catalog("poses")

    @property
    def textures(self):
        return self.catalog("textures")

    @property
    def clothing(self):
        return self.catalog("clothing")

    # --- files -----------------------------------------------------------------------------
    def file_status(self, refs: list[FileRef]) -> dict[str, str]:
        """``{file: "ok" | "missing" | "changed"}`` for ``refs`` (hashed in parallel, cached)."""
        digests = self.hashes.hashes([r.file for r in refs], self.progress)
        out = {}
        for r in refs:
            d = digests[r.file]
            out[r.file] = "missing" if d == MISSING else ("ok" if not r.sha256 or d == r.sha256 else "changed")
        return out

    def entries_with_status(self, domain: str, asset_id: Callable[[Any], str]) -> tuple[list[Any], dict[str, str]]:
        """The ``domain`` catalog's sorted entries and the :meth:`file_status` of all their stored
        files (``entry.files``, each named by ``asset_id(entry)``); ``([], {})`` when the catalog
        is absent or empty."""
        catalog = self.catalog(domain)
        if catalog is None or not catalog.entries:
            return [], {}
        entries = catalog.sorted_entries()
        refs = [FileRef(domain, asset_id(e), f, s) for e in entries for f, s in e.files.items()]
        return entries, self.file_status(refs)

    def digest(self, rel: str) -> str:
        return self.hashes.hashes([rel])[rel]

    @cached_property
    def classes(self):
        """Pose classes of the current pose catalog (fitted if absent and ``fit_classes``), or None."""
        from ..poses.classify import ensure_classes, load_classes

        current = load_classes(self.library)  # the user's fit, whatever its settings
        if current is None and self.fit_classes:
            return ensure_classes(self.library)[0]
        return current


def walk_files(root: Path, rel: str) -> Iterator[str]:
    """Every file under ``root/rel`` (none if it is not a folder), relative to ``root``, in a
    fixed order."""
    base = root / rel
    if not base.is_dir():
        return
    for dirpath, dirnames, filenames in os.walk(base):
        dirnames.sort()
        for f in sorted(filenames):
            yield Path(dirpath, f).relative_to(root).as_posix()
