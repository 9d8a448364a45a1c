"""What a domain is: the one declaration of a kind of asset (poses, textures, clothing, ...).

Each domain package ``assetkit/<name>/`` declares itself once, in ``assetkit/<name>/domain.py``,
as ``DOMAIN = Domain(...)``; :mod:`assetkit.domains` lists those declarations, and everything
that treats domains alike (ingest, ``info``, QA, the embedded default library, the public API,
the library layout) iterates that list instead of keeping its own registry.

This module is a leaf: it imports nothing from assetkit beyond other leaf modules, so any
module may import it. A declaration names its implementation by module path (:func:`lazy`
callables, module names for QA rules and the default library part), imported only when used,
which keeps ``import assetkit`` light (no pxr, OpenImageIO, sklearn).

Layering (imports only point downwards; ``tests/test_imports.py`` fails on any cycle,
function-local imports and the module names given to ``lazy(...)`` and ``Domain(...)`` included):

1. leaves: ``errors``, ``schema``, ``atomic``, ``hashing``, ``lock``, ``progress``,
   ``library`` (paths of a library folder), ``ingest_types``, ``findings``, ``domain``;
2. domain packages (``poses``, ``textures``, ``clothing``, ``identity``, ...), each with a
   ``paths`` module for its on-disk layout;
3. ``domains`` (the registry);
4. orchestrators: ``ingest``, ``info``, ``qa``, ``default_library``, ``api``, ``cli``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .ingest_types import IngestOptions, Outcome
    from .library import Library
    from .progress import ProgressSink

    FileRef = tuple[str, str, str | None]  # (asset, file relative to the library root, sha256)
    IngestRoots = Callable[[Library, list[Any], IngestOptions, ProgressSink], list[Outcome]]


@dataclass(frozen=True)
class Domain:
    """One kind of asset and everything the rest of assetkit needs to know about it.

    ``name``: the domain's name, also its package ``assetkit/<name>/`` and its ``data/<name>/``
    folder. ``prim``: the name of its root prim under ``/Library`` (``"Poses"`` →
    ``/Library/Poses``) in ``catalogs/<name>.usda``; ``None`` for a domain without a catalog layer
    (identity keeps fitted models in ``data/identity/``, covered by the content hash instead).

    Ingest (all optional; a domain without ``ingest_roots`` is not ingested from sources):

    - ``claims_directory(path)``: does this folder belong to the domain (a texture root, a
      clothing root, ...)? The walk hands a claimed folder whole to the domain.
    - ``recognises_file(path)``: for a domain whose files are recognised one by one by content
      (poses; ``claims_directory`` is then ``None``): is this file, met by the walk, one of its
      files? ``file_suffixes``: its file suffixes (a *folder* named like one is rejected).
    - ``ingest_roots(library, inputs, options, progress)``: ingest the claimed folders (a list
      of :class:`~pathlib.Path`) or, for a content-recognised domain, the recognised files (a
      list of :class:`~assetkit.ingest_types.SourceFile`). One
      :class:`~assetkit.ingest_types.Outcome` per input; never raises for bad input. Called under
      the library's write lock, after the layout exists.
    - ``ingest_flags``: ``(IngestOptions attribute, CLI flag)`` pairs only this domain reads;
      set while the domain got no input, ingest reports them ignored, naming ``inputs``
      (how the domain's inputs are described, e.g. ``"texture roots (<root>/face, <root>/body)"``).

    Reading and reporting:

    - ``read_catalog(library)``: the domain's catalog object (raises
      :class:`~assetkit.errors.AssetkitError` for an unreadable layer; QA reads it once per run).
    - ``referenced_files(library, catalog)``: every file the catalog refers to, as
      ``(asset, file relative to the library root, sha256)`` with sha256 ``None`` where the format
      records none by design (presence is checked) and ``""`` where an older library lacks one;
      QA checks they exist and still hash as recorded, and that nothing else sits in ``data/<name>/``.
    - ``summarise(library)``: the JSON-ready ``assetkit info`` section.
    - ``qa_rule_modules``: the names of the modules defining the domain's QA rules, in run order
      (their import registers the rules; see :mod:`assetkit.qa.rule`).
    - ``default_part``: the name of the module of the embedded default library that writes this
      domain's synthetic sources: ``make_sources(folder, seed) -> list[Path]`` (folders or files
      to ingest) and optionally ``after_ingest(library, sources, seed)``.

    The callables are :func:`lazy` stand-ins and the modules are given by name, so importing the
    registry stays light (no pxr, OpenImageIO, sklearn) and no domain module imports the
    registry back.
    """

    name: str
    prim: str | None
    claims_directory: Callable[[Path], bool] | None = None
    recognises_file: Callable[[Path], bool] | None = None
    file_suffixes: frozenset[str] = frozenset()
    ingest_roots: IngestRoots | None = None
    ingest_flags: tuple[tuple[str, str], ...] = ()
    inputs: str = ""
    read_catalog: Callable[[Library], Any] | None = None
    referenced_files: Callable[[Library, Any], list[FileRef]] | None = None
    summarise: Callable[[Library], dict] | None = None
    qa_rule_modules: tuple[str, ...] = ()
    default_part: str | None = None

    def __post_init__(self) -> None:
        if self.claims_directory is not None and self.recognises_file is not None:
            raise TypeError(f"domain {self.name!r}: claims folders or recognises files, not both")
        if self.ingest_roots is not None and self.claims_directory is None and self.recognises_file is None:
            raise TypeError(f"domain {self.name!r}: ingest_roots needs claims_directory or recognises_file")

    @property
    def layer_name(self) -> str | None:
        """File name of the catalog layer in ``catalogs/`` (``poses.usda``), or ``None``."""
        return f"{self.name}.usda" if self.prim else None


def lazy(module: str, attr: str) -> Callable[..., Any]:
    """A stand-in for ``module.attr`` (``module`` absolute, ``"assetkit.poses.ingest"``) that
    imports ``module`` on its first call and forwards every call to ``attr``.

    What a function-local import in a wrapper function did, written once. ``tests/test_imports.py``
    counts the module named here as an import of the calling module.
    """
    return _Lazy(module, attr)


class _Lazy:
    __slots__ = ("_target", "attr", "module")

    def __init__(self, module: str, attr: str) -> None:
        self.module, self.attr = module, attr
        self._target: Callable[..., Any] | None = None

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        if self._target is None:
            self._target = getattr(importlib.import_module(self.module), self.attr)
        return self._target(*args, **kwargs)

    def __reduce__(self) -> tuple[Any, ...]:  # picklable, as the module-level wrappers were
        return (_Lazy, (self.module, self.attr))

    def __repr__(self) -> str:
        return f"lazy({self.module!r}, {self.attr!r})"
