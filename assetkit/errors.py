"""One error base class for everything assetkit raises on bad input or bad state.

Each subclass names a condition; the CLI turns any :class:`AssetkitError` into a one-line
message and a non-zero exit code, so no traceback reaches a user for bad input.
"""

from __future__ import annotations

from pathlib import Path


class AssetkitError(Exception):
    """Base class: a message plus optional structured fields (file path, asset id)."""

    def __init__(self, message: str, *, path: str | Path | None = None, asset_id: str | None = None):
        if not message:
            raise ValueError("AssetkitError needs a message")
        super().__init__(message)
        self.message = message
        self.path = None if path is None else str(path)
        self.asset_id = asset_id

    def __str__(self) -> str:
        where = self.path or self.asset_id
        return f"{where}: {self.message}" if where else self.message

    def to_dict(self) -> dict:
        """JSON-friendly form: ``{"error": class name, "message", "path", "asset_id"}``."""
        return {
            "error": type(self).__name__,
            "message": self.message,
            "path": self.path,
            "asset_id": self.asset_id,
        }


class AssetkitWarning(UserWarning):
    """Category of every warning assetkit emits through :func:`warnings.warn`."""


# --- input files -------------------------------------------------------------------------
class UnreadableFile(AssetkitError):
    """The file cannot be opened or decoded (missing, permissions, corrupt, truncated)."""


class EmptyFile(UnreadableFile):
    """The file has zero bytes."""


class NotAFile(UnreadableFile):
    """A directory (or other non-regular file) stands where a file was expected."""


class UnsupportedFormat(AssetkitError):
    """The file's content is not a format assetkit reads."""


class UnsafePickle(AssetkitError):
    """A pickle names a global outside the restricted unpickler's allow-list."""


class MissingKey(AssetkitError):
    """A required key (npz member, dict key, JSON field, column) is absent."""


class BadShape(AssetkitError):
    """An array has the wrong number of dimensions or the wrong width."""


class NonFiniteValues(AssetkitError):
    """An array holds NaN or Inf."""


class EmptySequence(AssetkitError):
    """A motion sequence or table has zero frames or rows."""


class BadFrameRate(AssetkitError):
    """A frame rate is missing, not positive, or absurd."""


class UnknownGender(AssetkitError):
    """A gender label is not one of male, female, neutral."""


class BadSidecar(AssetkitError):
    """A JSON sidecar is malformed, has unknown keys or wrongly typed values."""


class BadManifest(AssetkitError):
    """A shard manifest (``manifest.json``) is malformed: shard entries without a file or row range."""


class BadImage(AssetkitError):
    """An image map is unusable for its role (channels, bit depth, resolution, content)."""


class BadMesh(AssetkitError):
    """A mesh does not load or fails a structural check."""


class BadCurves(AssetkitError):
    """A hair (BasisCurves) file does not load or fails a structural check."""


class DuplicateAsset(AssetkitError):
    """Two inputs claim the same asset id."""


# --- library state -----------------------------------------------------------------------
class LibraryError(AssetkitError):
    """The library folder is missing, unreadable or inconsistent."""


class SchemaVersionError(LibraryError):
    """A catalog layer or table carries a schema version this assetkit cannot read."""


class LibraryLocked(LibraryError):
    """Another process holds the library's write lock."""


class EmptyLibrary(LibraryError):
    """The library holds nothing of the kind the command needs."""


class BadArgument(AssetkitError):
    """A command-line or API argument is out of range or inconsistent."""


class BadOutput(BadArgument):
    """An output path names something assetkit must not replace (a device, FIFO, socket or
    directory where a file goes; a file where a folder goes)."""


class ClusterError(AssetkitError):
    """The Dask cluster failed the run: a task's workers kept dying (Dask gave up retrying),
    the scheduler went away, or a task was cancelled. Nothing of the run is committed."""


class InsufficientData(AssetkitError):
    """Too few rows, or too little variation (zero variance, rank-deficient basis), for a fit."""


class ReadOnlyLibrary(LibraryError):
    """A write (ingest, identity fits) was aimed at the embedded default library, a generated cache."""
