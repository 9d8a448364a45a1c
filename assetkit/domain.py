"""What a domain is: the one declaration of a kind of asset (poses, textures, clothing, ...).

Each domain package ``assetkit/<name>/`` declares itself once, in ``assetkit/<name>/domain.py``,
as ``DOMAIN = Domain(...)``; :mod:`assetkit.domains` lists those declarations, and everything
that treats domains alike (ingest, ``info``, QA, the embedded default library, the public API,
the library layout) iterates that list instead of keeping its own registry.

This module is a leaf: it imports nothing from assetkit beyond other leaf modules, so any
module may import it. The callables a declaration holds import their implementation lazily
(inside the function), which keeps ``import assetkit`` light (no pxr, OpenImageIO, sklearn).

Layering (imports only point downwards; ``tests/test_imports.py`` fails on any cycle,
function-local imports included):

1. leaves: ``errors``, ``schema``, ``atomic``, ``hashing``, ``lock``, ``progress``,
   ``library`` (paths of a library folder), ``ingest_types``, ``findings``, ``domain``;
2. domain packages (``poses``, ``textures``, ``clothing``, ``identity``, ...), each with a
   ``paths`` module for its on-disk layout;
3. ``domains`` (the registry);
4. orchestrators: ``ingest``, ``info``, ``qa``, ``default_library``, ``api``, ``cli``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .ingest_types import IngestOptions, Outcome
    from .library import Library
    from .progress import ProgressSink

    IngestRoots = Callable[[Library, list[Path], IngestOptions, ProgressSink], list[Outcome]]


@dataclass(frozen=True)
class Domain:
    """One kind of asset and everything the rest of assetkit needs to know about it.

    ``name``: the domain's name, also its package and its ``data/<name>/`` folder.
    ``prim``: the name of its root prim under ``/Library`` (``"Poses"`` → ``/Library/Poses``),
    ``None`` for a domain without a catalog layer (identity keeps fitted models in ``data/``).
    ``claims_directory(path)``: does this folder belong to the domain (a texture root, a
    clothing root, ...)? ``None`` for a domain whose files are recognised by content one by one
    (poses: any file the walk does not give to a directory-claiming domain).
    ``ingest_roots(library, roots, options, progress)``: ingest the claimed folders (or, for
    the content-recognised domain, the files), one :class:`~assetkit.ingest_types.Outcome` per
    input; never raises for bad input.
    ``read_catalog(library)``: the domain's catalog object (raises
    :class:`~assetkit.errors.AssetkitError` for an unreadable layer).
    ``summarise(library)``: the JSON-ready ``assetkit info`` section.
    ``qa_rule_modules``: modules whose import registers the domain's QA rules, in run order.
    ``default_part``: module of the embedded default library that writes this domain's synthetic
    sources (``make_sources(folder, seed) -> list[Path]``, optional ``after_ingest``).
    ``content_files(library)``: files outside the catalog layer that the library content hash
    must cover (identity fits); the layer itself is always covered.
    """

    name: str
    prim: str | None
    claims_directory: Callable[[Path], bool] | None = None
    ingest_roots: IngestRoots | None = None
    read_catalog: Callable[[Library], Any] | None = None
    summarise: Callable[[Library], dict] | None = None
    qa_rule_modules: tuple[str, ...] = ()
    default_part: str | None = None
    content_files: Callable[[Library], list[Path]] | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def layer_name(self) -> str | None:
        """File name of the catalog layer in ``catalogs/`` (``poses.usda``), or ``None``."""
        return f"{self.name}.usda" if self.prim else None
