"""``ingest``: turn source folders and files into catalog entries, domain by domain.

Sources are walked in sorted order. A folder that a domain claims (a texture root with
``face/``/``body/``, a clothing root with ``<category>/<name>/asset.json``) goes to that domain;
every other file goes to the pose domain, which recognises files by content. Each file ends
as one :class:`Outcome`; bad files are rejected with a one-line reason while the rest are
ingested, and the catalogs are replaced atomically at the end under the library's lock.
"""

from __future__ import annotations

import importlib
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .errors import NotAFile
from .library import Library
from .progress import NULL_PROGRESS, ProgressSink

# Modules that provide ``claims_directory(path) -> bool`` and
# ``ingest_roots(library, roots, options, progress) -> list[Outcome]`` for a domain.
DOMAIN_MODULES: list[str] = [
    "assetkit.environments.ingest",
    "assetkit.textures.ingest",
    "assetkit.clothing.ingest",
]

POSE_SUFFIXES = {".npz", ".npy", ".pkl", ".pickle", ".csv"}
_MAGICS = (b"PK\x03\x04", b"\x93NUMPY", b"\x80")


@dataclass
class IngestOptions:
    """Options of one ingest run (see ``assetkit ingest --help``)."""

    fps: float = 30.0
    dataset: str | None = None
    source_fps: float | None = None
    lock_timeout: float | None = 60.0
    workers: int = 2
    face_mask: Path | None = None
    body_mask: Path | None = None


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


def _domains():
    return [importlib.import_module(name) for name in DOMAIN_MODULES]


def _looks_like_pose_file(path: Path) -> bool:
    if path.suffix.lower() in POSE_SUFFIXES:
        return True
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError:
        return False
    return any(head.startswith(m) for m in _MAGICS)


def collect_sources(sources: list[Path]):
    """Split sources into pose files, domain roots and immediate outcomes (missing paths,
    folders named like files). Returns ``(pose_files, {module: [roots]}, outcomes)``."""
    domains = _domains()
    pose_files: list[SourceFile] = []
    roots: dict[object, list[Path]] = {}
    outcomes: list[Outcome] = []

    def claim(folder: Path) -> bool:
        for mod in domains:
            if mod.claims_directory(folder):
                roots.setdefault(mod, []).append(folder)
                return True
        return False

    def walk(folder: Path, root: Path) -> None:
        try:
            entries = sorted(folder.iterdir(), key=lambda p: p.name)
        except OSError as exc:
            outcomes.append(
                Outcome(
                    str(folder),
                    "rejected",
                    error="UnreadableFile",
                    message=f"folder cannot be listed ({exc.strerror or exc})",
                )
            )
            return
        for entry in entries:
            if entry.name.startswith("."):
                continue
            if entry.is_dir():
                if entry.suffix.lower() in POSE_SUFFIXES:
                    err = NotAFile(f"is a directory, but named like a {entry.suffix} file", path=entry)
                    outcomes.append(Outcome(str(entry), "rejected", error=type(err).__name__, message=err.message))
                elif entry.resolve() in visited:
                    # a symlink loop, or a second path to one folder, would ingest its files again
                    outcomes.append(Outcome(str(entry), "ignored", message="folder already walked (symlink)"))
                elif not claim(entry):
                    visited.add(entry.resolve())
                    walk(entry, root)
            elif entry.is_file():
                rel = entry.relative_to(root).as_posix()
                if _looks_like_pose_file(entry):
                    pose_files.append(SourceFile(entry, root, rel))
                else:
                    outcomes.append(Outcome(str(entry), "ignored", message="not an asset file assetkit reads"))
            elif entry.is_symlink() or entry.suffix.lower() in POSE_SUFFIXES:
                what = "broken symlink" if entry.is_symlink() and not entry.exists() else "not a regular file"
                outcomes.append(Outcome(str(entry), "rejected", error="NotAFile", message=what))

    for src in sources:
        src = Path(src).absolute()
        if not src.exists():
            outcomes.append(Outcome(str(src), "rejected", error="UnreadableFile", message="does not exist"))
        elif src.is_dir() and src.suffix.lower() in POSE_SUFFIXES:
            err = NotAFile(f"is a directory, but named like a {src.suffix} file", path=src)
            outcomes.append(Outcome(str(src), "rejected", error=type(err).__name__, message=err.message))
        elif src.is_dir():
            if not claim(src):
                visited = {src.resolve()}
                walk(src, src)
        elif src.is_file():
            pose_files.append(SourceFile(src, src.parent, src.name))
        else:
            outcomes.append(Outcome(str(src), "rejected", error="NotAFile", message="not a regular file or folder"))
    # A file reached twice (a folder and a file inside it, or one path given twice) is ingested
    # once, under the first source that named it; otherwise it would get two sequence ids.
    unique: list[SourceFile] = []
    first_by_path: dict[Path, SourceFile] = {}
    for sf in pose_files:
        real = sf.path.resolve()
        if real in first_by_path:
            outcomes.append(
                Outcome(
                    str(sf.path),
                    "ignored",
                    message=(
                        f"already ingested in this run as {first_by_path[real].rel} under {first_by_path[real].root}"
                    ),
                )
            )
        else:
            first_by_path[real] = sf
            unique.append(sf)
    return unique, roots, outcomes


def ingest(
    library: Library, sources: list[Path], options: IngestOptions | None = None, progress: ProgressSink = NULL_PROGRESS
) -> IngestReport:
    """Ingest ``sources`` into ``library`` (created if needed). Never raises for bad input
    files: each becomes a rejected :class:`Outcome`. Raises for an unusable library or lock."""
    from .poses.ingest import ingest_pose_files

    options = options or IngestOptions()
    report = IngestReport()
    pose_files, roots, early = collect_sources([Path(s) for s in sources])
    report.outcomes.extend(early)
    if not any(mod.__name__ == "assetkit.textures.ingest" for mod in roots):
        for flag, mask in (("--face-mask", options.face_mask), ("--body-mask", options.body_mask)):
            if mask is not None:  # region masks apply to texture roots only: say so rather than drop it
                report.outcomes.append(
                    Outcome(
                        str(mask),
                        "ignored",
                        message=(f"{flag} applies to texture roots (<root>/face, <root>/body), and none was ingested"),
                    )
                )
    with library.lock(options.lock_timeout):
        library.ensure_layout()
        for mod, mod_roots in roots.items():
            report.outcomes.extend(mod.ingest_roots(library, mod_roots, options, progress))
        if pose_files:
            report.outcomes.extend(ingest_pose_files(library, pose_files, options, progress))
    return report
