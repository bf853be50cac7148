"""numpy's default generator, written out for compiled code: PCG64 (the 128-bit LCG with XSL-RR
output) and numpy's ziggurat ``random_standard_normal``, so the step kernel draws the noise inline,
UAV by UAV, instead of in a pass of its own before it.

The numbers are numpy's, in numpy's order: ``standard_normal`` called ``n`` times on the state of
``default_rng(seed)`` gives ``default_rng(seed).standard_normal(n)`` bit for bit, and the state
written back continues the generator exactly (tests/test_kernel.py checks millions of draws,
covering the ziggurat's rare tail and wedge paths). The ziggurat tables are numba's copy of numpy's
(``numba.np.random._constants``, what numba's own ``Generator.standard_normal`` uses).

Why: the noise is a large part of a vector step, and numba's ``Generator`` goes through a C
function pointer per number and unboxes the generator at every call. Drawn inline, the numbers
need no pass over memory of their own and the state stays in registers.

The state travels as a ``uint64`` array ``[hi, lo, inc_hi, inc_lo]`` (:func:`get_state`,
:func:`set_state`); the compiled functions take and return its halves as scalars, so the state
stays in registers.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic, register_jitable

try:  # numba's private copy of numpy's tables: without it the world draws with numpy instead
    from numba.np.random._constants import fi_double, ki_double, wi_double, ziggurat_nor_inv_r, ziggurat_nor_r

    AVAILABLE = True
except ImportError:  # pragma: no cover - a numba that moved them
    fi_double = ki_double = wi_double = np.zeros(256)  # type: ignore[assignment]
    ziggurat_nor_inv_r = ziggurat_nor_r = 0.0
    AVAILABLE = False

PCG64_MULTIPLIER = (2549297995355413924 << 64) | 4865540595714422341  # PCG_DEFAULT_MULTIPLIER_128
_MASK64 = (1 << 64) - 1
_U64 = np.uint64


@intrinsic
def _lcg128(typingctx, hi, lo, inc_hi, inc_lo):
    """``(state * PCG64_MULTIPLIER + inc) mod 2^128`` on 64-bit halves, as one 128-bit LLVM multiply."""
    u64 = types.uint64
    sig = types.UniTuple(u64, 2)(u64, u64, u64, u64)

    def codegen(context, builder, signature, args):
        i128, i64 = ir.IntType(128), ir.IntType(64)
        shift = ir.Constant(i128, 64)

        def join(h, l):
            return builder.or_(builder.shl(builder.zext(h, i128), shift), builder.zext(l, i128))

        s = builder.add(builder.mul(join(args[0], args[1]), ir.Constant(i128, PCG64_MULTIPLIER)), join(args[2], args[3]))
        halves = (builder.trunc(builder.lshr(s, shift), i64), builder.trunc(s, i64))
        return context.make_tuple(builder, signature.return_type, halves)

    return sig, codegen


@register_jitable
def next_uint64(hi, lo, inc_hi, inc_lo):
    """PCG64's next output and new state ``(r, hi, lo)``: step the LCG, then XSL-RR the new state."""
    hi, lo = _lcg128(hi, lo, inc_hi, inc_lo)  # type: ignore[call-arg]  # a numba intrinsic: typingctx is implicit
    x = hi ^ lo
    rot = hi >> _U64(58)
    return (x >> rot) | (x << ((_U64(64) - rot) & _U64(63))), hi, lo


@register_jitable
def next_double(hi, lo, inc_hi, inc_lo):
    """numpy's ``next_double``: the top 53 bits of :func:`next_uint64` in [0, 1)."""
    r, hi, lo = next_uint64(hi, lo, inc_hi, inc_lo)
    return np.float64(r >> _U64(11)) * (1.0 / 9007199254740992.0), hi, lo


@register_jitable
def _layer(hi, lo, inc_hi, inc_lo):
    """One try of the ziggurat from a 64-bit draw (layer ``idx``: 8 bits, then the sign, then 52
    bits ``rabs``): ``(x, inside, idx, rabs, hi, lo)``, ``inside`` when ``x`` is accepted at once."""
    r, hi, lo = next_uint64(hi, lo, inc_hi, inc_lo)
    idx = r & _U64(0xFF)
    r >>= _U64(8)
    rabs = (r >> _U64(1)) & _U64(0x000FFFFFFFFFFFFF)
    # the sign bit as a factor of +-1, not a branch: a coin flip the branch predictor misses half the
    # time, 8 times a UAV a step (x * -1.0 is -x exactly, so the numbers are numpy's)
    x = np.float64(rabs) * wi_double[idx] * (1.0 - 2.0 * np.float64(r & _U64(1)))
    return x, rabs < ki_double[idx], idx, rabs, hi, lo


@register_jitable
def standard_normal(hi, lo, inc_hi, inc_lo):
    """numpy's ziggurat standard normal ``(x, hi, lo)``: the common case (99.3 % of draws) here,
    small enough for the compiler to inline; the rest in :func:`_rejected`."""
    x, inside, idx, rabs, hi, lo = _layer(hi, lo, inc_hi, inc_lo)
    if inside:
        return x, hi, lo
    return _rejected(idx, rabs, x, hi, lo, inc_hi, inc_lo)


@register_jitable
def _rejected(idx, rabs, x, hi, lo, inc_hi, inc_lo):
    """The ziggurat past its first test: the tail (``idx == 0``) or the wedge of this try, then
    numpy's loop again from a fresh try while rejected."""
    while True:
        if idx == 0:
            while True:
                u1, hi, lo = next_double(hi, lo, inc_hi, inc_lo)
                xx = -ziggurat_nor_inv_r * np.log1p(-u1)
                u2, hi, lo = next_double(hi, lo, inc_hi, inc_lo)
                yy = -np.log1p(-u2)
                if yy + yy > xx * xx:
                    if (rabs >> _U64(8)) & _U64(1):
                        return -(ziggurat_nor_r + xx), hi, lo
                    return ziggurat_nor_r + xx, hi, lo
        u, hi, lo = next_double(hi, lo, inc_hi, inc_lo)
        if (fi_double[idx - 1] - fi_double[idx]) * u + fi_double[idx] < np.exp(-0.5 * x * x):
            return x, hi, lo
        x, inside, idx, rabs, hi, lo = _layer(hi, lo, inc_hi, inc_lo)
        if inside:
            return x, hi, lo


def is_pcg64(rng: np.random.Generator) -> bool:
    """Whether ``rng`` runs on PCG64 (``default_rng``'s), the bit generator written out here."""
    return AVAILABLE and type(rng.bit_generator) is np.random.PCG64


def get_state(rng: np.random.Generator) -> np.ndarray:
    """The PCG64 state of ``rng`` as ``uint64 [hi, lo, inc_hi, inc_lo]``."""
    s = rng.bit_generator.state["state"]
    v, inc = s["state"], s["inc"]
    return np.array([v >> 64, v & _MASK64, inc >> 64, inc & _MASK64], dtype=np.uint64)


def set_state(rng: np.random.Generator, st: np.ndarray) -> None:
    """Write the advanced state ``st`` (from :func:`get_state`) back into ``rng``."""
    state = rng.bit_generator.state
    state["state"]["state"] = (int(st[0]) << 64) | int(st[1])
    rng.bit_generator.state = state
