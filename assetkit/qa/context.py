"""What the rules of one QA run share: the library, each catalog read once, file hashes.

A catalog that cannot be read makes every rule that needs it report *could not check* (via
:class:`~assetkit.qa.rules.CannotCheck`) instead of aborting the run.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from ..errors import AssetkitError
from ..library import Library
from ..progress import NULL_PROGRESS, ProgressSink
from .hashcache import MISSING, HashCache
from .rules import CannotCheck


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
    def __init__(
        self,
        library: Library,
        hashes: HashCache | None = None,
        progress: ProgressSink = NULL_PROGRESS,
        fit_classes: bool = True,
    ):
        self.library = library
        self.hashes = hashes or HashCache(library)
        self.progress = progress
        self.fit_classes = fit_classes

    def _read(self, domain: str, reader):
        path = self.library.catalog(domain)
        if not path.exists():
            return None
        try:
            return reader(self.library)
        except AssetkitError as exc:
            return exc

    def _catalog(self, value, domain: str):
        if isinstance(value, AssetkitError):
            raise CannotCheck(f"the {domain} catalog cannot be read: {value.message}", file=f"catalogs/{domain}.usda")
        return value

    @cached_property
    def _poses(self):
        from ..poses.catalog import read_catalog

        return self._read("poses", read_catalog)

    @cached_property
    def _textures(self):
        from ..textures.catalog import read_catalog

        return self._read("textures", read_catalog)

    @cached_property
    def _clothing(self):
        from ..clothing.catalog import read_catalog

        return self._read("clothing", read_catalog)

    @cached_property
    def _environments(self):
        from ..environments.catalog import read_catalog

        return self._read("environments", read_catalog)

    @property
    def poses(self):
        """The pose catalog, ``None`` if the layer is absent; CannotCheck if unreadable."""
        return self._catalog(self._poses, "poses")

    @property
    def textures(self):
        return self._catalog(self._textures, "textures")

    @property
    def clothing(self):
        return self._catalog(self._clothing, "clothing")

    @property
    def environments(self):
        return self._catalog(self._environments, "environments")

    # --- files -----------------------------------------------------------------------------
    def file_status(self, refs: list[FileRef]) -> dict[str, str]:
        """``{file: "ok" | "missing" | "changed"}`` for ``refs`` (hashed in parallel, cached)."""
        digests = self.hashes.hashes([r.file for r in refs], self.progress)
        out = {}
        for r in refs:
            d = digests[r.file]
            out[r.file] = "missing" if d == MISSING else ("ok" if not r.sha256 or d == r.sha256 else "changed")
        return out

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
