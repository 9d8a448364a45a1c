"""A file's stat signature: when a cache may trust that a file is unchanged without reading it.

Two caches keep, beside a digest of a file's bytes, the stat the file had when it was read: the
pose sources' stats (:mod:`assetkit.poses.source_stats`) and QA's hash cache
(:mod:`assetkit.qa.hashcache`, which also gates QA's cached content checks). Both trust a
recorded digest only when

- the file's size, ``st_mtime_ns``, ``st_ctime_ns``, inode and device all equal the recorded
  ones (ctime cannot be set by ``touch -d`` or ``os.utime``, so content rewritten in place with
  its old size and mtime restored is still caught, and so is a file replaced by another);
- the recorded stat was not *racy*: a stat whose mtime or ctime was within :data:`RACY_NS` of
  the moment it was taken is never recorded (the file could still change within the
  filesystem's timestamp granularity; git's "racily clean" entries), so such a file is read
  again next time.

Bit rot that keeps every field is beyond any stat: ``assetkit qa --rehash`` reads everything.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

RACY_NS = 2_000_000_000  # a timestamp this close to the stat may yet change unseen


@dataclass(frozen=True)
class FileStat:
    """What ``os.stat`` says of a file; ``taken_ns`` (wall clock at the stat) decides whether it
    may be recorded and is not compared. A stat read back from a record has no ``taken_ns``:
    it was judged not racy when it was recorded (racy ones never are), and stays so."""

    path: str
    size: int
    mtime_ns: int
    ctime_ns: int
    ino: int
    dev: int
    taken_ns: int | None = field(default=None, compare=False)

    def key(self) -> tuple[str, int, int, int, int, int]:
        return (self.path, self.size, self.mtime_ns, self.ctime_ns, self.ino, self.dev)

    @property
    def racy(self) -> bool:
        return self.taken_ns is not None and max(self.mtime_ns, self.ctime_ns) >= self.taken_ns - RACY_NS


def stat_file(path: Path) -> FileStat | None:
    """The stat of ``path`` (following symlinks, as reading does), or None if it has none."""
    taken = time.time_ns()
    try:
        st = os.stat(path)
    except OSError:
        return None
    return FileStat(str(path), st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino, st.st_dev, taken)
