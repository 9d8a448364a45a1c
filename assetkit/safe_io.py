"""Guards on the files assetkit reads and the paths it writes, shared by every domain.

Reads: a source is opened only if it is a regular file (after following symlinks). The open
itself is non-blocking, so a FIFO named ``*_albedo.png`` or ``asset.json`` is refused instead of
blocking forever waiting for a writer, and ``/dev/zero`` is refused instead of read to
exhaustion. Bytes are read with a cap (:func:`read_regular_bytes`), JSON is parsed with a
size cap and its nesting depth bounded (:func:`load_json_file`).

Writes: :func:`check_output_path` refuses an output that exists and is not a regular file
(a device, FIFO, socket or directory): atomic writes replace their target by rename, which
would silently replace ``/dev/full`` or a FIFO with a regular file. Every atomic write
(:func:`assetkit.atomic.atomic_path`) calls it, so every ``--out`` is covered.

Limits live in :mod:`assetkit.budgets`; ``docs/robustness.md`` lists them.
"""

from __future__ import annotations

import errno
import json
import os
import stat
from pathlib import Path
from typing import Any, BinaryIO

from .budgets import MAX_JSON_BYTES, MAX_JSON_DEPTH
from .errors import AssetkitError, BadOutput, EmptyFile, LibraryError, NotAFile, UnreadableFile


def file_kind(mode: int) -> str:
    """What ``st_mode`` describes, for messages: ``regular file``, ``FIFO``, ``character device`` ..."""
    for test, name in (
        (stat.S_ISREG, "regular file"),
        (stat.S_ISDIR, "directory"),
        (stat.S_ISFIFO, "FIFO (named pipe)"),
        (stat.S_ISCHR, "character device"),
        (stat.S_ISBLK, "block device"),
        (stat.S_ISSOCK, "socket"),
        (stat.S_ISLNK, "symbolic link"),
    ):
        if test(mode):
            return name
    return "special file"


def _os_error(exc: OSError, path: str | Path, what: str) -> AssetkitError:
    if isinstance(exc, FileNotFoundError):
        return UnreadableFile(f"{what} does not exist", path=path)
    if isinstance(exc, PermissionError):
        return UnreadableFile(f"{what} cannot be read (permission denied)", path=path)
    if exc.errno == 36:  # ENAMETOOLONG: a path deeper than PATH_MAX
        return UnreadableFile(f"{what} path is too long for the operating system (PATH_MAX)", path=path)
    return UnreadableFile(f"{what} cannot be read ({exc.strerror or exc})", path=path)


def require_regular(path: str | Path, what: str = "file") -> os.stat_result:
    """``os.stat`` of ``path`` if it is a regular file (symlinks followed), else raise
    :class:`NotAFile` naming what it is, or :class:`UnreadableFile`.

    For readers that hand a path to a library (OpenImageIO, pxr, pymeshlab), which would open a
    FIFO and block; call it right before that open."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise _os_error(exc, path, what) from None
    if not stat.S_ISREG(st.st_mode):
        raise NotAFile(f"{what} is a {file_kind(st.st_mode)}, not a regular file", path=path)
    return st


def is_regular(path: str | Path) -> bool:
    """True for a regular file (symlinks followed); False for anything else, missing included."""
    try:
        return stat.S_ISREG(os.stat(path).st_mode)
    except (OSError, ValueError):
        return False


def open_regular(path: str | Path, what: str = "file") -> BinaryIO:
    """Open ``path`` for binary reading if it is a regular file (symlinks followed).

    Opened with ``O_NONBLOCK`` and checked with ``fstat`` on the open descriptor: a FIFO does
    not block the open, and a file swapped for a device after a ``stat`` is still refused.
    Raises :class:`NotAFile` or :class:`UnreadableFile`."""
    try:
        return open_regular_or_oserror(path, what)
    except OSError as exc:
        raise _os_error(exc, path, what) from None


def open_regular_or_oserror(path: str | Path, what: str = "file") -> BinaryIO:
    """:func:`open_regular` for callers that handle ``OSError`` themselves (missing files,
    permissions): only a non-regular file raises :class:`NotAFile`."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise NotAFile(f"{what} is a {file_kind(st.st_mode)}, not a regular file", path=path)
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb", closefd=True)
    except BaseException:
        os.close(fd)
        raise


def read_regular_bytes(path: str | Path, max_bytes: int, what: str = "file", allow_empty: bool = False) -> bytes:
    """All bytes of the regular file ``path`` (see :func:`open_regular`), at most ``max_bytes``
    (else :class:`UnreadableFile`); an empty file is :class:`EmptyFile` unless ``allow_empty``."""
    with open_regular(path, what) as fh:
        size = os.fstat(fh.fileno()).st_size
        if size > max_bytes:
            raise UnreadableFile(
                f"{what} is {size:,} bytes, more than the {max_bytes:,} bytes assetkit reads for it", path=path
            )
        try:
            # read(n) allocates n bytes up front: ask for the size fstat gave (+1 to see growth),
            # never the cap (8 GiB of address space for a 2 KB file).
            data = fh.read(min(size, max_bytes) + 1)
        except OSError as exc:
            raise _os_error(exc, path, what) from None
    if len(data) > size:  # the file grew while being read
        raise UnreadableFile(f"{what} grew while being read; read it again once it is complete", path=path)
    if not data and not allow_empty:
        raise EmptyFile(f"{what} is empty (0 bytes)", path=path)
    return data


def json_depth_exceeds(text: str, limit: int) -> bool:
    """True when brackets in ``text`` nest deeper than ``limit`` (strings skipped).

    Checked before ``json.loads``, whose recursion on a 10^5-deep document raises
    RecursionError (or, in a thread with a small stack, worse)."""
    depth = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            if depth > limit:
                return True
        elif ch in "]}":
            depth -= 1
    return False


def parse_json_text(text: str, path: str | Path, what: str, error: type[AssetkitError]) -> Any:
    """``json.loads`` with the depth bound; NaN/Infinity literals refused. Raises ``error``."""
    if ("[" in text or "{" in text) and json_depth_exceeds(text, MAX_JSON_DEPTH):
        raise error(f"{what} nests deeper than {MAX_JSON_DEPTH} levels; not a sidecar assetkit reads", path=path)

    def reject_constant(name: str) -> Any:
        raise ValueError(f"{name} is not a JSON number")

    try:
        return json.loads(text, parse_constant=reject_constant)
    except RecursionError:
        raise error(f"{what} nests too deeply to parse", path=path) from None
    except ValueError as exc:
        raise error(f"{what} is not valid JSON ({exc})", path=path) from None


def load_json_file(
    path: str | Path,
    what: str = "JSON file",
    error: type[AssetkitError] = UnreadableFile,
    max_bytes: int = MAX_JSON_BYTES,
) -> Any:
    """Parse the JSON file at ``path`` through the read guard: regular file, at most
    ``max_bytes``, UTF-8, nesting bounded. Errors are raised as ``error`` (or NotAFile)."""
    data = read_regular_bytes(path, max_bytes, what)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{what} is not UTF-8 text ({exc.reason} at byte {exc.start})", path=path) from None
    return parse_json_text(text, path, what, error)


def check_output_path(path: str | Path) -> None:
    """Refuse to write ``path`` unless it is a regular file or does not exist yet.

    Raises :class:`BadOutput` (the CLI exits 2) for a directory, device, FIFO or socket, also
    through a symlink: the atomic rename would replace the node itself."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise BadOutput(f"output path cannot be checked ({exc.strerror or exc})", path=path) from None
    if not stat.S_ISREG(st.st_mode):
        raise BadOutput(
            f"output is a {file_kind(st.st_mode)}; assetkit writes only regular files or new paths", path=path
        )


def check_output_dir(path: str | Path) -> None:
    """Refuse an output folder that exists and is not a directory (regular file, device, FIFO)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise BadOutput(f"output folder cannot be checked ({exc.strerror or exc})", path=path) from None
    if not stat.S_ISDIR(st.st_mode):
        raise BadOutput(f"output must be a folder, but it is a {file_kind(st.st_mode)}", path=path)


# --- isolation: one file's failure is that file's rejection ------------------------------------
DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT})


def is_disk_full(exc: BaseException) -> bool:
    """True for ``OSError`` ENOSPC/EDQUOT, and for USD's wrapped errors that report one."""
    if isinstance(exc, OSError):
        return exc.errno in DISK_FULL_ERRNOS
    text = str(exc)
    return "No space left on device" in text or "Disk quota exceeded" in text


def library_write_error(exc: BaseException, library_root: str | Path) -> LibraryError:
    """The error to raise when writing the library itself fails (disk full, read-only, ...):
    it names the library, not the source file being ingested when it happened."""
    if is_disk_full(exc):
        reason = "the disk holding the library is full (no space left on device)"
    else:
        detail = [ln for ln in str(getattr(exc, "strerror", None) or exc).strip().splitlines() if ln.strip()]
        reason = f"the library cannot be written ({detail[-1] if detail else type(exc).__name__})"
    return LibraryError(
        f"{reason}; nothing from this run was committed, the previous catalogs are intact", path=library_root
    )


def rejection(exc: BaseException) -> tuple[str, str]:
    """``(error class, message)`` for a file whose reading raised ``exc``.

    Every exception raised while reading one input is that input's rejection, never the
    run's end: assetkit's own errors keep their class; anything else (RecursionError from a
    deep document, ValueError from an odd USD type, OverflowError from absurd numbers, a
    library's own exception) is reported under its class name with its last message line."""
    if isinstance(exc, AssetkitError):
        return type(exc).__name__, exc.message
    if isinstance(exc, MemoryError):
        return "MemoryError", "not enough memory to read it"
    if isinstance(exc, RecursionError):
        return "RecursionError", "nested too deeply to read"
    if isinstance(exc, OSError):
        return "UnreadableFile", f"cannot be read ({exc.strerror or exc})"
    lines = [ln for ln in str(exc).strip().splitlines() if ln.strip()]
    return type(exc).__name__, f"could not be read ({type(exc).__name__}: {lines[-1] if lines else 'no message'})"
