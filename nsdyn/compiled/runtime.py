"""Scalar helpers of the generated kernels that no Python path needs.

- :func:`pow2_bits`, :func:`pow2_pair`: the nearest power of two (and its
  reciprocal) from the bits of a float (the closed-form contact and the
  unrolled enumeration scale by them every step);
- :func:`sin_positive`: the sign of a square wave without calling ``sin``
  where it is certain.

Everything else a kernel calls is shared with the Python path
(:mod:`nsdyn.contact_step`, :mod:`nsdyn.solvers.kernels`).
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from nsdyn.solvers.kernels import jit, pow2

__all__ = ["pow2_bits", "pow2_pair", "sin_positive"]

_PI = math.pi
_INV_PI = 1.0 / math.pi


@intrinsic
def _bits(typingctx, x):
    """The IEEE bits of a float64 as an int64."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def _from_bits(typingctx, b):
    """The float64 with the IEEE bits ``b``."""
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


_MANT = (1 << 52) - 1
# mantissa bits of 0.7071067811865476 (1/sqrt(2)), the threshold of nsdyn.solvers.kernels.pow2
_F_SQRT2 = 0x6A09E667F3BCD


@jit
def pow2_bits(x):
    """:func:`nsdyn.solvers.kernels.pow2` read off the bits where ``x`` > 0 is normal (no library call)."""
    b = _bits(x)
    E = ((b >> 52) & 0x7FF) - 1023
    if not (x > 0.0) or E <= -1000 or E >= 1000:
        return pow2(x)
    return _from_bits((E + ((b & _MANT) >= _F_SQRT2) + 1023) << 52)


@jit
def pow2_pair(x):
    """``(pow2(x), 1 / pow2(x))`` for a finite ``x`` > 0, from the binary exponent.

    With ``x = 1.f * 2**E``, the nearest power of two is ``2**E`` or
    ``2**(E + 1)`` as the mantissa bits ``f`` are below or at least those of
    ``1/sqrt(2)``: the rule of :func:`nsdyn.solvers.kernels.pow2`, read off the
    bits (no library call); subnormal and huge ``x`` go through that function.
    """
    b = _bits(x)
    E = ((b >> 52) & 0x7FF) - 1023
    if E <= -1000 or E >= 1000:
        p = pow2(x)
        return p, 1.0 / p
    k = E + ((b & _MANT) >= _F_SQRT2)  # no branch: the mantissa is as good as random
    return _from_bits((k + 1023) << 52), _from_bits((1023 - k) << 52)


@jit
def sin_positive(x):
    """``math.sin(x) > 0.0``, without calling ``sin`` where the sign is certain.

    The argument is reduced by ``pi``; when the remainder is more than 1e-7
    from a zero crossing (the reduction error is below 1e-9 for
    ``|x| < 1e6``), the sign of ``sin`` follows from the parity of the
    quotient. Otherwise ``sin`` decides, so the answer is always that of
    ``math.sin(x) > 0.0``.
    """
    if -1e6 < x < 1e6:
        k = math.floor(x * _INV_PI)
        r = x - k * _PI
        if 1e-7 < r < _PI - 1e-7:
            return (int(k) & 1) == 0
    return math.sin(x) > 0.0
