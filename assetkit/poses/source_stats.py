"""Knowing a pose source is unchanged from its ``stat``, without reading it.

A no-op re-ingest of the paper library used to read and hash 6 GiB again (4–13 s); ``stat``
of all 3,897 files takes 0.04 s. So each ingest records, per catalogued key, the stat of the
file it read (``data/poses/source-stats.json``, a cache outside the content hash) with the
sha256 of the bytes it read.

**The rule** (its stat part is :mod:`assetkit.file_stat`'s, shared with QA's hash cache). A
file is taken as unchanged, unread, only when all of these hold:

- the record is for the same path, and the file's size, ``st_mtime_ns``, ``st_ctime_ns``,
  inode and device all equal the recorded ones (ctime cannot be set by ``touch -d`` or
  ``os.utime``, so content rewritten with its old size and mtime restored is still caught);
- the recorded sha256 is the catalog's ``sourceSha256`` for that key, and the options would
  leave that entry as it is (the same test as for a hashed file);
- the recorded stat was not *racy*: a stat whose mtime or ctime was within
  :data:`~assetkit.file_stat.RACY_NS` of the moment it was taken is never recorded (the file could still change
  within the filesystem's timestamp granularity; git's "racily clean" entries), so such a file
  is hashed again next time.

Whenever the stat differs the file is read and the **content hash decides**: a touched but
identical file is reported unchanged (and its new stat recorded), a changed one is re-stored.
A missing, unreadable or other-version stats file only costs the reading.
"""

from __future__ import annotations

import json

from ..atomic import atomic_write_text
from ..file_stat import FileStat
from ..library import Library
from ..schema import POSE_SOURCE_STATS_VERSION
from . import paths


def read_source_stats(library: Library) -> dict[str, tuple[FileStat, str]]:
    """``{key: (stat, sha256)}`` recorded by the last ingest; empty when there is no usable file."""
    try:
        obj = json.loads(library.path(paths.SOURCE_STATS).read_text())
        if obj.get("version") != POSE_SOURCE_STATS_VERSION:
            return {}
        return {k: (FileStat(*v[:6]), str(v[6])) for k, v in obj["files"].items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {}


def write_source_stats(library: Library, records: dict[str, tuple[FileStat, str]]) -> None:
    """Replace the stats file with ``records`` (racy stats left out), sorted by key."""
    files = {k: [*stat.key(), sha] for k, (stat, sha) in sorted(records.items()) if not stat.racy}
    obj = {"version": POSE_SOURCE_STATS_VERSION, "files": files}
    try:
        atomic_write_text(library.path(paths.SOURCE_STATS), json.dumps(obj, sort_keys=True, separators=(",", ":")))
    except OSError:
        pass  # a cache: without it the next ingest reads every file again


def unchanged_by_stat(record: tuple[FileStat, str] | None, current: FileStat | None, catalog_sha: str | None) -> bool:
    """Whether the rule above lets a file with stat ``current`` skip reading (the caller still
    checks the options against the catalog entry, as for a hashed file)."""
    if record is None or current is None or catalog_sha is None:
        return False
    stat, sha = record  # a recorded stat is never racy: write_source_stats leaves those out
    return sha == catalog_sha and stat.key() == current.key()
