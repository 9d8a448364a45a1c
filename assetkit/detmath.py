"""``log`` and ``exp`` of float64 arrays with the same bits whichever CPU numpy runs on.

numpy picks a ufunc loop by the CPU it runs on: on a CPU with AVX-512 its float64 ``np.log``,
``np.exp``, ``np.power``, ``np.log1p`` and ``np.arccos`` give other last bits than on one with
AVX2 only (measured with ``NPY_DISABLE_CPU_FEATURES``: of 1,000,000 values, 4.6 % for ``exp``,
0.26 % for ``log``). Sampling weights computed with them made the ``weight`` column of
``sample-poses`` depend on the machine (and, rarely, a drawn frame: a draw that falls between
two CDF values differing in the last bit), also between two Dask workers.

These two are built only from operations IEEE 754 rounds the same everywhere (``+ − × ÷``) and
ones that do not round (``frexp``, ``rint``, a power of two built from its bits), one ufunc
pass each, so no loop fuses two of them into an FMA; the constants are exact or rounded once,
in software. Both are within 2 ulp of the correctly rounded value (tested against
:mod:`math`): the weights need agreement, not the last ulp. Cost: about 10x numpy's (9 and 7 ns
a value here, against 1), ~30 ms for the weights of 2 M frames. Tested under every numpy loop
level of one AVX-512 x86-64 machine (tests/test_detmath.py); libm's own CPU variants (glibc
picks ``sin``, ``atan``, … by CPU) are not numpy's and not covered here.
"""

from __future__ import annotations

import decimal
import math

import numpy as np

# ln 2 split so that k * LN2_HI is exact for |k| < 2**21 (its low 21 significand bits are zero).
LN2_HI = float.fromhex("0x1.62e42fee00000p-1")
LN2_LO = float.fromhex("0x1.a39ef35793c76p-33")
_SQRT_HALF = 0.7071067811865476
# exp overflows above ~709.78 and is 0 below ~-745.13: clipping to ±1100 keeps every result and
# keeps the integer exponent in range.
_EXP_CLIP = 1100.0
_EXP_STEPS = 32  # exp(x) = 2**(n / 32) * exp(r), |r| <= ln2 / 64

# log(m) = 2 atanh(s) = 2s (1 + z/3 + z²/5 + …), s = (m − 1)/(m + 1), z = s², |s| <= 0.1716:
# terms to z^10/21 leave a relative error below 1e-18.
_ATANH = [1.0 / (2 * k + 1) for k in range(10, 0, -1)]  # 1/21, 1/19, …, 1/3 (Horner order)
# exp(r) = Σ r^j / j!, |r| <= 0.0109: terms to r^6/6! leave a relative error below 4e-18.
_EXP = [1.0 / math.factorial(j) for j in range(6, -1, -1)]  # 1/6!, …, 1/1!, 1 (Horner order)


def _two_to_the_steps() -> np.ndarray:
    """2**(j/32), j = 0..31, correctly rounded: in decimal arithmetic at 40 digits (software,
    so the same on every machine), then one correctly rounded conversion each."""
    with decimal.localcontext() as ctx:
        ctx.prec = 40
        ln2 = decimal.Decimal(2).ln()
        return np.array([float((ln2 * j / _EXP_STEPS).exp()) for j in range(_EXP_STEPS)])


_TWO_TO = _two_to_the_steps()


def _power_of_two(k: np.ndarray) -> np.ndarray:
    """2.0**k for int64 ``k`` in [-1022, 1023], from its bits (``k`` is overwritten)."""
    k += 1023
    k <<= 52
    return k.view(np.float64)


def _horner(z: np.ndarray, coefficients: list[float]) -> np.ndarray:
    p = np.full_like(z, coefficients[0])
    for c in coefficients[1:]:
        p *= z
        p += c
    return p


def log(x: np.ndarray) -> np.ndarray:
    """Natural logarithm, float64 of the shape of ``x`` (taken as float64): ``-inf`` at 0, NaN
    below 0 and for NaN, ``inf`` at ``inf``; subnormal inputs are exact inputs like any other."""
    x = np.asarray(x, dtype=np.float64)
    shape, x = x.shape, x.reshape(-1)
    # In place where it can be: fresh temporaries of a block cost page faults here.
    with np.errstate(all="ignore"):
        f, e = np.frexp(x)  # x = f * 2**e, f in [0.5, 1) (subnormals normalised)
        low = f < _SQRT_HALF
        np.add(f, f, out=f, where=low)  # f in [sqrt(1/2), sqrt(2)): exact
        e -= low
        f -= 1.0  # exact (Sterbenz)
        s = f + 2.0
        np.divide(f, s, out=s)
        z = s * s
        out = _horner(z, _ATANH)
        out *= z
        out *= s
        out *= 2.0
        s *= 2.0
        out += s  # log m = 2s + 2s·z·P(z), the small part first
        k = e.astype(np.float64)
        np.multiply(k, LN2_LO, out=z)
        out += z
        k *= LN2_HI
        out += k
    special = ~(x > 0.0) | (x == np.inf)  # 0, negative, NaN, inf: rare, fixed after the pass
    if special.any():
        xs = x[special]
        out[special] = np.where(xs == 0.0, -np.inf, np.where(xs == np.inf, np.inf, np.nan))
    return out.reshape(shape)


def exp(x: np.ndarray) -> np.ndarray:
    """``e**x``, float64 of the shape of ``x`` (taken as float64): 0 at ``-inf`` and below ~-745.13,
    ``inf`` above ~709.78, NaN for NaN. A subnormal result is rounded twice (the 53-bit value,
    then into the subnormal): within 1 ulp of the subnormal spacing there."""
    x = np.asarray(x, dtype=np.float64)
    shape, x = x.shape, x.reshape(-1)
    with np.errstate(all="ignore"):
        r = np.clip(x, -_EXP_CLIP, _EXP_CLIP)
        nan = np.isnan(r)
        r[nan] = 0.0
        n = r * (_EXP_STEPS / LN2_HI)
        np.rint(n, out=n)  # nearest multiple of ln2/32 (the quotient only picks n)
        j = n.astype(np.int64)
        n *= LN2_HI / _EXP_STEPS
        r -= n  # exact: n * LN2_HI/32 is, and r is far smaller than x
        np.multiply(j, LN2_LO / _EXP_STEPS, out=n)
        r -= n  # |r| <= ~0.0109
        out = _horner(r, _EXP)
        out *= _TWO_TO[j & (_EXP_STEPS - 1)]
        # times 2**k, k = floor(n / 32) in about ±1590, as two powers of two (each normal): the
        # first product is exact, the second rounds (into the subnormals where the result is
        # one). np.ldexp does the same at ~10 ns a value, more than all the rest.
        j >>= 5
        half = j >> 1
        j -= half
        out *= _power_of_two(half)
        out *= _power_of_two(j)
    out[nan] = np.nan
    return out.reshape(shape)
