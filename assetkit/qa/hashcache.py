"""sha256 of many library files, in parallel, cached by path, size and mtime.

The cache lives in ``<library>/data/qa/hash-cache.json`` (``{relative path: [size, mtime_ns,
"sha256:..."]}``). A file whose size or modification time changed is hashed again, so an
edited file is never reported intact; a cache that cannot be read is ignored and one that
cannot be written (read-only library) only costs speed. Threads suffice: hashlib releases
the GIL while it hashes large buffers.
"""

from __future__ import annotations

import json
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from ..atomic import atomic_write_text
from ..errors import NotAFile
from ..hashing import sha256_file
from ..library import Library
from ..progress import NULL_PROGRESS, ProgressSink
from ..schema import QA_HASH_CACHE_VERSION
from . import paths

MISSING = "missing"


BATCH_BYTES = 256 << 20  # a cluster task hashes about this much (one file if it is larger)
BATCH_FILES = 256


def _hash_file(path: Path) -> str:
    try:
        return sha256_file(path)
    except (OSError, NotAFile):  # a FIFO or device where a data file belongs is as good as missing
        return MISSING


def _hash_files(paths: list[str]) -> list[str]:
    """Worker task: the digests of ``paths`` (absolute), in order."""
    return [_hash_file(Path(p)) for p in paths]


def cache_path(library: Library) -> Path:
    return library.path(paths.HASH_CACHE)


class HashCache:
    """``hashes(rels)`` -> ``{rel: "sha256:..." | "missing"}`` for paths relative to the library root."""

    def __init__(
        self,
        library: Library,
        workers: int | None = None,
        use_cache: bool = True,
        rehash: bool = False,
        client=None,
    ):
        """``use_cache=False``: neither read nor write the cache. ``rehash=True``: hash every
        file again (bit rot keeps size and mtime, so the cache cannot see it) and write the
        fresh digests as the new cache. ``client``: a ``distributed.Client``; files are then
        hashed on its workers."""
        self.library = library
        self.client = client  # a distributed.Client: files are hashed on its workers
        self.workers = workers or min(8, os.cpu_count() or 1)
        self.use_cache = use_cache
        self._entries: dict[str, list] = self._load() if use_cache and not rehash else {}
        self._known: dict[str, str] = {}
        self._dirty = False
        self.hashed_files = 0  # files actually read this run (for benchmarks)
        self.hashed_bytes = 0
        self.cached_files = 0  # digests taken from the size+mtime cache this run

    def _load(self) -> dict[str, list]:
        try:
            obj = json.loads(cache_path(self.library).read_text())
        except (OSError, ValueError):
            return {}
        if not isinstance(obj, dict) or obj.get("version") != QA_HASH_CACHE_VERSION:
            return {}
        entries = obj.get("files", {})
        return entries if isinstance(entries, dict) else {}

    def hashes(self, rels: list[str], progress: ProgressSink = NULL_PROGRESS) -> dict[str, str]:
        todo: list[tuple[str, int, int]] = []
        out: dict[str, str] = {}
        for rel in sorted(set(rels)):
            if rel in self._known:
                out[rel] = self._known[rel]
                continue
            try:
                st = os.stat(self.library.root / rel)
            except OSError:
                out[rel] = self._known[rel] = MISSING
                continue
            if not os.path.isfile(self.library.root / rel):
                out[rel] = self._known[rel] = MISSING
                continue
            cached = self._entries.get(rel)
            if cached and len(cached) == 3 and cached[0] == st.st_size and cached[1] == st.st_mtime_ns:
                out[rel] = self._known[rel] = cached[2]
                self.cached_files += 1
            else:
                todo.append((rel, st.st_size, st.st_mtime_ns))
        if todo:
            # Largest first, so one big column does not start last and leave the others idle.
            todo.sort(key=lambda t: -t[1])
            if self.client is not None:
                self._hash_on_cluster(todo, out, progress)
                return out
            with (
                progress.task("hash files", total=len(todo), unit="file") as task,
                ThreadPoolExecutor(self.workers) as pool,
            ):
                for item, digest in zip(todo, pool.map(self._hash_one, [t[0] for t in todo]), strict=True):
                    self._record(item, digest, out)
                    task.advance()
        return out

    def _record(self, item: tuple[str, int, int], digest: str, out: dict[str, str]) -> None:
        """Keep ``digest`` of ``(rel, size, mtime)`` for this run and the cache."""
        rel, size, mtime = item
        out[rel] = self._known[rel] = digest
        if digest != MISSING:
            self._entries[rel] = [size, mtime, digest]
            self._dirty = True
            self.hashed_files += 1
            self.hashed_bytes += size

    def _hash_one(self, rel: str) -> str:
        return _hash_file(self.library.root / rel)

    def _hash_on_cluster(self, todo: list[tuple[str, int, int]], out: dict[str, str], progress: ProgressSink) -> None:
        """One task per batch of about :data:`BATCH_BYTES` (largest files first, as above); the
        digests come back in input order and are recorded exactly as in-process hashing does."""
        from ..cluster import map_ordered

        batches: list[list[str]] = []
        size = BATCH_BYTES
        for rel, n, _ in todo:
            if size >= BATCH_BYTES or len(batches[-1]) >= BATCH_FILES:
                batches.append([])
                size = 0
            batches[-1].append(str(self.library.root / rel))
            size += n
        digests = [
            d
            for batch in map_ordered(
                self.client, _hash_files, batches, progress=progress, what="hash files", unit="batch"
            )
            for d in batch
        ]
        for item, digest in zip(todo, digests, strict=True):
            self._record(item, digest, out)

    def save(self) -> None:
        """Write the cache (only entries of files that still exist)."""
        if not (self.use_cache and self._dirty):
            return
        entries = {k: v for k, v in self._entries.items() if self._known.get(k, v[2]) != MISSING}
        text = json.dumps({"version": QA_HASH_CACHE_VERSION, "files": entries}, sort_keys=True, separators=(",", ":"))
        try:
            atomic_write_text(cache_path(self.library), text)
        except OSError:
            pass  # a read-only library is checked, only without the speed-up next time
        self._dirty = False
