"""What ingest and the domains' ingesters share: options, the files to read, what happened.

A leaf module (imports nothing from assetkit beyond leaves), so the orchestrator
(:mod:`assetkit.ingest`) and every domain's ingester import it without importing each other.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .budgets import DEFAULT_MAX_FRAMES


@dataclass
class IngestOptions:
    """Options of one ingest run (see ``assetkit ingest --help``).

    ``workers``: reader threads in this process. ``client``: a ``distributed.Client``
    (:mod:`assetkit.cluster`) whose workers decode and measure texture sets; this process still
    writes everything (the same bytes either way).
    """

    fps: float = 30.0
    dataset: str | None = None
    source_fps: float | None = None
    lock_timeout: float | None = 60.0
    workers: int = 2
    face_mask: Path | None = None
    body_mask: Path | None = None
    max_frames: int = DEFAULT_MAX_FRAMES  # stored frames per sequence after resampling
    client: Any = field(default=None, repr=False, compare=False)


@dataclass
class SourceFile:
    """A file to ingest: ``path`` on disk, ``root`` the folder given to ingest, ``rel`` the
    POSIX path relative to it (what catalogs record as the source file)."""

    path: Path
    root: Path
    rel: str


@dataclass
class Outcome:
    """What happened to one input. ``status``: ingested | unchanged | rejected | recognised | ignored."""

    path: str
    status: str
    kind: str = ""
    asset_id: str = ""
    message: str = ""
    error: str = ""
    frames: int = 0


@dataclass
class IngestReport:
    outcomes: list[Outcome] = field(default_factory=list)

    @property
    def counts(self) -> dict[str, int]:
        return dict(sorted(Counter(o.status for o in self.outcomes).items()))

    @property
    def rejected(self) -> list[Outcome]:
        return [o for o in self.outcomes if o.status == "rejected"]

    @property
    def ok(self) -> bool:
        return not self.rejected

    def to_dict(self) -> dict:
        return {"counts": self.counts, "outcomes": [asdict(o) for o in self.outcomes]}
