"""Counter-based random numbers: uniforms that are a pure function of (seed, stream, index).

Render-recipe rows must be regenerable one at a time from the table seed and the row, yet be
drawn for 100,000 rows at once without a per-row Python loop. A counter-based generator gives
both: ``key = mix(seed, stream, index)`` is computed for whole arrays of indices with 64-bit
integer arithmetic, and the k-th uniform of an index is ``splitmix64(key + k)``. SplitMix64
(Steele, Lea & Flood, "Fast splittable pseudorandom number generators", OOPSLA 2014) passes
BigCrush as a 64-bit mixer, which is all we need for sampling decisions.
"""

from __future__ import annotations

import hashlib

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def splitmix64(x: np.ndarray) -> np.ndarray:
    """SplitMix64's output function over a uint64 array (wrapping arithmetic); a new array."""
    z = np.asarray(x, dtype=np.uint64) + _GOLDEN
    return _mix_inplace(z)


def _mix_inplace(z: np.ndarray) -> np.ndarray:
    """SplitMix64's mixing steps on ``z`` (uint64) in place: one temporary instead of six, which
    matters for the (n, k) uniform blocks of whole chunks."""
    t = np.empty_like(z)
    with np.errstate(over="ignore"):
        for shift, mult in ((30, _M1), (27, _M2)):
            np.right_shift(z, np.uint64(shift), out=t)
            z ^= t
            z *= mult
    np.right_shift(z, np.uint64(31), out=t)
    z ^= t
    return z


def stream_key(seed: int, stream: str) -> np.uint64:
    """A 64-bit key for a named stream of a table seed (independent streams per name)."""
    digest = hashlib.sha256(f"assetkit:{int(seed)}:{stream}".encode()).digest()
    return np.uint64(int.from_bytes(digest[:8], "little"))


def derive_seeds(seed: int, stream: str, index: np.ndarray) -> np.ndarray:
    """(n,) uint64 seeds of items ``index`` (n,) int in the named stream of ``seed``."""
    idx = np.asarray(index, dtype=np.uint64)
    with np.errstate(over="ignore"):
        return splitmix64(splitmix64(idx ^ stream_key(seed, stream)) + idx)


def uniforms(seeds: np.ndarray, k: int) -> np.ndarray:
    """(n, k) float64 uniforms in [0, 1), column j a pure function of (seed, j)."""
    s = np.asarray(seeds, dtype=np.uint64)[:, None]
    with np.errstate(over="ignore"):
        bits = s + (np.arange(1, k + 1, dtype=np.uint64) * _GOLDEN + _GOLDEN)  # splitmix64's increment folded in
    _mix_inplace(bits)
    bits >>= np.uint64(11)
    u = bits.astype(np.float64)
    u *= 1.0 / 9007199254740992.0  # 53-bit mantissa: exact, so the same values as a divide
    return u


def normals(seeds: np.ndarray, k: int, offset: int = 0) -> np.ndarray:
    """(n, k) standard normal draws by inverse CDF of :func:`uniforms` columns ``offset..offset+k``."""
    from scipy.special import ndtri

    u = uniforms(seeds, offset + k)[:, offset:]
    np.clip(u, 2.0**-60, 1.0 - 2.0**-53, out=u)
    return ndtri(u, out=u)


def seed_column(seeds: np.ndarray) -> np.ndarray:
    """The uint64 seeds as int64 with the same 64 bits (Parquet readers handle signed integers
    best); ``column.view(np.uint64)`` gives the seeds back exactly."""
    return np.ascontiguousarray(seeds, dtype=np.uint64).view(np.int64)
