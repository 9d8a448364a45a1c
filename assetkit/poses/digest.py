"""One pass over a source file's bytes: its sha256, and the CRC-32 of its large stored npz members.

Ingest must hash every source (the catalog records ``sourceSha256``) and CRC-check every npz
member it reads (a corrupt member is refused, as ``zipfile`` would). Done one after the other,
each is a pass over ~3 MB per file from memory; done chunk by chunk, the CRC reads each
128 KiB piece while it is still in the core's cache from hashing it: measured on the paper
library, 4.4 CPU-s for both against 5.4 for the two passes (sha256 alone 5.0).

The member ranges come from walking the zip's **local** file headers from the start of the
file, the layout ``np.savez`` writes (stored members, sizes in the header or in its ZIP64
extra field, no data descriptors). The walk is only a hint: it stops at anything else, and a
CRC is kept per byte range, so :class:`~assetkit.poses.readers._Members` uses a value only for
the exact range the zip's central directory gives a member, and computes the CRC itself
otherwise. A wrong or hostile header can therefore cost the pass, never a wrong verdict.
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass

try:  # ISA-L's CRC-32 (the zip one), ~5x zlib's; the same value, with the GIL released
    from isal.isal_zlib import crc32
except ImportError:  # pragma: no cover - isal is a dependency; zlib is the fallback
    from zlib import crc32

CHUNK = 128 << 10  # bytes hashed then CRC'd while in cache (the core's L2 holds 2 MiB here)
MIN_MEMBER = 16 << 10  # smaller members are CRC'd by the reader when it needs them (cheap)
_LOCAL = struct.Struct("<4sHHHHHIIIHH")  # a zip local file header, 30 bytes
_LOCAL_SIG = b"PK\x03\x04"
_ZIP64_EXTRA = 0x0001
_MAX_MEMBERS = 4096  # a hint, not a parser: stop walking after this many headers

Ranges = dict[tuple[int, int], int]  # (first byte, end byte) of a member's data -> its CRC-32


def digest_source(data: bytes | memoryview) -> tuple[str, Ranges]:
    """``("sha256:<hex>", {(start, end): crc32})`` of a source file's bytes: the sha256 of all
    of them, and the CRC-32 of each large stored npz member's data (the bytes from ``start``
    to ``end``) found by :func:`stored_member_ranges`, computed in the same pass."""
    view = memoryview(data).cast("B")
    h = hashlib.sha256()
    crcs: Ranges = {}
    pos = 0
    for start, end in stored_member_ranges(view):
        h.update(view[pos:start])
        crc = 0
        for at in range(start, end, CHUNK):
            piece = view[at : min(at + CHUNK, end)]
            h.update(piece)
            crc = crc32(piece, crc)
        crcs[(start, end)] = crc
        pos = end
    h.update(view[pos:])
    return "sha256:" + h.hexdigest(), crcs


@dataclass(frozen=True)
class LocalHeader:
    """A zip local file header's fields that locate its member: the general-purpose ``flags``,
    the compression ``method``, the sizes it records (0xFFFFFFFF: in the ZIP64 extra field),
    where its extra field starts and where the member's data starts (byte offsets in the file)."""

    flags: int
    method: int
    csize: int
    usize: int
    extra_at: int
    data_at: int


def local_header(view: memoryview | bytes, off: int) -> LocalHeader | None:
    """The zip local file header at byte ``off`` of ``view``, or None when there is none (fewer
    than 30 bytes left, or no local-header signature). ``data_at`` may lie past the end of a
    truncated file: the caller checks the member's bytes against the length."""
    if off < 0 or off + _LOCAL.size > len(view):
        return None
    sig, _, flags, method, _, _, _, csize, usize, name_len, extra_len = _LOCAL.unpack_from(view, off)
    if sig != _LOCAL_SIG:
        return None
    extra_at = off + _LOCAL.size + name_len
    return LocalHeader(flags, method, csize, usize, extra_at, extra_at + extra_len)


def stored_member_ranges(view: memoryview) -> list[tuple[int, int]]:
    """``[(start, end)]`` byte ranges of the data of the stored (uncompressed) members of at
    least :data:`MIN_MEMBER` bytes, in file order, from the zip's local headers read from
    offset 0; empty for data that is not a zip. The walk stops at the first header it does not
    read plainly (no signature, a data descriptor, sizes past the end of the file)."""
    ranges: list[tuple[int, int]] = []
    n = len(view)
    off = 0
    for _ in range(_MAX_MEMBERS):
        header = local_header(view, off)
        if header is None or header.flags & 0x9:  # not a local header; encrypted or a data descriptor follows
            break
        start, csize, usize = header.data_at, header.csize, header.usize
        if start > n:
            break
        if 0xFFFFFFFF in (csize, usize):
            sizes = _zip64_sizes(view[header.extra_at : start], usize == 0xFFFFFFFF, csize == 0xFFFFFFFF)
            if sizes is None:
                break
            usize, csize = sizes[0] if sizes[0] is not None else usize, sizes[1] if sizes[1] is not None else csize
        end = start + csize
        if end > n:
            break
        if header.method == 0 and csize == usize and csize >= MIN_MEMBER:
            ranges.append((start, end))
        off = end
    return ranges


def _zip64_sizes(extra: memoryview, has_usize: bool, has_csize: bool) -> tuple[int | None, int | None] | None:
    """(uncompressed, compressed) sizes from a local header's ZIP64 extra field, or None if it
    has none. A local header's field holds both (APPNOTE 4.5.3; what zipfile and so np.savez
    write); a shorter one holds only those the header marks 0xFFFFFFFF, in that order."""
    at = 0
    while at + 4 <= len(extra):
        tag, size = struct.unpack_from("<HH", extra, at)
        body = extra[at + 4 : at + 4 + size]
        if len(body) < size:
            return None
        if tag == _ZIP64_EXTRA:
            if size >= 16:
                usize, csize = struct.unpack_from("<QQ", body)
                return usize, csize
            if size >= 8 and has_usize != has_csize:
                (value,) = struct.unpack_from("<Q", body)
                return (value, None) if has_usize else (None, value)
            return None
        at += 4 + size
    return None
