"""Per-asset ingest work on cluster workers, with one committer: the staging area.

Clothing, hair and environment ingest store each accepted asset in a content-named version
folder (``data/<domain>/<id>/<hash12>/``, never modified once written). Without Dask the
ingesting process writes those folders straight into place. On a cluster (``--workers`` /
``--scheduler``) the workers do the per-asset work — hashing, decoding, checks, statistics,
derived files — but write the version folders into a **staging area inside the library**,
``data/.tmp-staging-XXXX/<same relative path>``, and return only the small catalog entry. The
committer (the process holding the library lock) takes the results in input order, renames
each accepted asset's staged folder into place (one rename on the same filesystem), writes the
catalog, and removes the staging area. So:

- the catalog bytes do not depend on the worker count or completion order (same entries, same
  relative paths, same hashes — the staged files are the files that get committed);
- a crash anywhere leaves no partial commit: a staged folder is either renamed whole or swept
  with the staging area (by the next ingest, under the lock: :func:`sweep_staging`);
- large data never travels through the scheduler, only paths and entries.

A domain hands :func:`map_assets` one module-level function, ``task(store, item) ->
(Outcome, entry | None)``, and calls it with ``store`` the library itself on its own threads
— the same function both ways.
"""

from __future__ import annotations

import contextlib
import functools
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol, TypeVar

from .atomic import TEMP_PREFIX, commit_folder, fsync_dir
from .ingest_types import Outcome
from .library import Library
from .progress import NULL_PROGRESS, ProgressSink

STAGING_PREFIX = TEMP_PREFIX + "staging-"  # data/.tmp-staging-XXXX: swept like any temp


class StoredEntry(Protocol):
    """A catalog entry whose stored files sit in one version folder ``data_dir`` (relative to
    the library root)."""

    data_dir: str


class SourcedEntry(Protocol):
    """A catalog entry that records the sha256 of the source it was ingested from."""

    source_sha256: str


T = TypeVar("T")
E = TypeVar("E", bound=StoredEntry)


def catalogued_sha(entries: Mapping[str, SourcedEntry], key: str) -> str | None:
    """The recorded source sha256 of catalog entry ``key``; None when it is not catalogued (an
    ingester compares it with the source's hash to skip what has not changed)."""
    entry = entries.get(key)
    return None if entry is None else entry.source_sha256


def collect_entries(
    results: Iterable[tuple[Outcome, E | None]], outcomes: list[Outcome], entries: dict[str, E], key: Callable[[E], str]
) -> bool:
    """Append each result's outcome to ``outcomes`` (in order) and put each accepted entry into
    the catalog's ``entries`` under ``key(entry)``; whether any was accepted (the catalog changed)."""
    changed = False
    for outcome, entry in results:
        outcomes.append(outcome)
        if entry is not None:
            entries[key(entry)] = entry
            changed = True
    return changed


def discover_roots(
    roots: Sequence[Path | str], discover: Callable[[Path, list[Outcome]], list[T]], outcomes: list[Outcome]
) -> list[T]:
    """What ``discover(root, outcomes)`` finds in each of ``roots``, in order; a root that cannot
    be listed (``OSError``) is one rejected outcome (``UnreadableFile``) and the rest go on."""
    found: list[T] = []
    for root in roots:
        try:
            found += discover(Path(root), outcomes)
        except OSError as exc:
            outcomes.append(
                Outcome(
                    str(root),
                    "rejected",
                    error="UnreadableFile",
                    message=f"folder cannot be listed ({exc.strerror or exc})",
                )
            )
    return found


@contextlib.contextmanager
def staging_area(library: Library) -> Iterator[Path]:
    """A new empty folder ``data/.tmp-staging-XXXX`` of ``library`` (inside the library, so
    committing a folder from it is a rename); removed with whatever it still holds on exit."""
    library.data_dir.mkdir(parents=True, exist_ok=True)
    folder = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=library.data_dir))
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def sweep_staging(library: Library) -> list[Path]:
    """Remove staging areas a killed ingest left in ``data/``. Call under the write lock."""
    removed = []
    with contextlib.suppress(FileNotFoundError):
        for entry in sorted(library.data_dir.iterdir()):
            if entry.name.startswith(STAGING_PREFIX) and entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry, ignore_errors=True)
                removed.append(entry)
    return removed


def staged_parent(staging: Path, rel: str) -> Path:
    """The folder of ``staging/rel``, created one level at a time **below** ``staging`` but
    never ``staging`` itself: a worker still running after its committer gave up (and removed
    the staging area) gets :class:`FileNotFoundError` instead of recreating the area — which
    no one would remove — and filling it."""
    folder = staging
    for part in Path(rel).parent.parts:
        folder = folder / part
        with contextlib.suppress(FileExistsError):
            os.mkdir(folder)  # FileNotFoundError when the staging area is gone
    return folder


def commit_staged(staging: Path, library: Library, rel: str) -> None:
    """Move the staged version folder (or content-named file) ``staging/rel`` to
    ``library.root/rel``: flushed (a no-op when the worker flushed it), one rename, the parent
    folder flushed. One already in place holds the same content (version folders and stored
    files are named by content and never modified), so the staged copy is then dropped."""
    src, dst = staging / rel, library.root / rel
    if dst.exists():
        shutil.rmtree(src, ignore_errors=True) if src.is_dir() else src.unlink(missing_ok=True)
        return
    dst.parent.mkdir(parents=True, exist_ok=True)
    if src.is_dir():
        commit_folder(src, dst)
    else:  # written through atomic_path on the worker: already flushed
        os.replace(src, dst)
        fsync_dir(dst.parent)


def map_assets(
    library: Library,
    client: Any,
    task: Callable[[Library, T], tuple[Outcome, E | None]],
    items: Sequence[T],
    *,
    progress: ProgressSink = NULL_PROGRESS,
    what: str = "assets",
    unit: str = "asset",
    main_thread_imports: tuple[str, ...] = (),
) -> list[tuple[Outcome, E | None]]:
    """``[task(library, item) for item in items]`` in this process when ``client`` is None;
    otherwise one cluster task per item with ``store`` a staging area of ``library``, then every
    accepted entry's staged version folder committed into the library, in input order.

    ``main_thread_imports``: modules each worker imports in its main thread first (see
    :class:`assetkit.cluster_plugins.MainThreadImports`). Call under the library lock; write
    the catalog after this returns (the commit point). An exception a task raises (a full disk)
    propagates after the staging area is removed: nothing of the run is committed to the catalog.
    """
    from .cluster import import_on_workers, map_ordered

    if client is None:
        return map_ordered(None, functools.partial(task, library), items, progress=progress, what=what, unit=unit)
    if main_thread_imports:
        import_on_workers(client, main_thread_imports)
    with staging_area(library) as staging:
        results = map_ordered(
            client, functools.partial(task, Library(staging)), items, progress=progress, what=what, unit=unit
        )
        for _, entry in results:
            if entry is not None:
                commit_staged(staging, library, entry.data_dir)
    return results
