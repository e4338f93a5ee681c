"""sin, cos and tanh in plain arithmetic, for the compiled loop's ``fast`` math mode.

The ``exact`` mode (the default) calls libm, one call per value: glibc's bits, the reference
simulator's to rounding. These functions compute the same three functions with multiplications,
additions, one division (``tanh``) and selects only, so LLVM vectorises them across the 16 lanes
of a block (``rhs_lanes``: 4 doubles per AVX2 instruction) instead of calling libm 16 times.
Intel's SVML, the vector library numba can use, is not available to this numba: the pip wheel of
llvmlite is built without the SVML patch (``llvmlite.binding.has_svml`` is False even with
``icc_rt`` installed; docs/performance.md).

Error bounds against libm (glibc; asserted in ``tests/test_fastsim_mathmode.py`` over dense
grids, random samples, the points next to the multiples of pi/2 and the edge cases), in units in
the last place (ulp) of the larger of the two results:

* ``tanh_fast(x)``, every double ``x``: within :data:`TANH_ULPS` (5) of libm's ``tanh`` (the
  sign of zero included; NaN gives NaN; ``|x| >= 22`` gives +-1 as libm). Derivation: the
  relative error against the true tanh is below about 2.8 * 2^-53 (``expm1(r)`` within
  1.2 * 2^-53: its polynomial's 0.27 * 2^-53 and the roundings of ``r + r^2 p``; ``e`` within
  2.1 * 2^-53 where ``k = 1`` and 1.2 * 2^-53 where ``k = 0``, damped by ``2 / (e + 2)``,
  then the rounding of ``e + 2`` and of the division), glibc's ``tanh`` is documented within
  2 ulp; measured: 2.55 ulp from the true value (glibc's: 2.14), 4 ulp from glibc's.
* ``sin_reduced(x)``, ``cos_reduced(x)``, ``|x| < REDUCE_MAX``: within :data:`TRIG_ULPS` (2)
  of libm's result (fdlibm's reduction is exact to far below an ulp of the result in this
  range, next to the zeros too, and its kernels are below 1 ulp; glibc's sin and cos are
  correctly rounded but for 0.52 ulp; measured: 1.48 ulp from the true value, 2 from glibc's,
  and 0 at the doubles next to the multiples of pi/2). ``sin_fast`` and ``cos_fast`` call libm
  beyond ``REDUCE_MAX`` (and for inf and NaN), so the bound holds for every double.

How: ``tanh(x) = sign(x) e / (e + 2)`` with ``e = expm1(2 |x|)``; ``expm1(y) = 2^k expm1(r) +
(2^k - 1)`` with ``k = round(y / ln 2)`` and ``|r| <= ln(2) / 2`` (Cody-Waite: ``ln 2`` in two
parts, the first with 32 bits so that ``k ln2_hi`` is exact), ``expm1(r) = r + r^2 p(r)``
with ``p`` the minimax polynomial of degree 9 (``benchmarks/vecmath_fit.py``; Estrin's scheme),
``2^k`` by shifting the low bits of the rounded ``k`` into the exponent field;
``|x|`` is clamped to 22, where ``tanh`` rounds to 1. ``sin`` and ``cos``: ``x = n pi/2 + r``
with ``pi/2`` in three 33-bit parts and their tails (fdlibm's ``__ieee754_rem_pio2``
for medium arguments, all three steps always: 151 bits of ``pi/2``, the
reduced argument as a head and tail ``y0 + y1``), then fdlibm's kernels on ``[-pi/4, pi/4]``
(``__kernel_sin``, ``__kernel_cos``: polynomials of degree 13 and 14 with error below 2^-58) and
the quadrant ``n mod 4`` by selects. Rounding is IEEE (the kernel is compiled without
``fastmath``), so a value is the same bits in a vector lane and in a scalar call: a block and
its single runs agree bitwise in ``fast`` mode too.
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

# error_model="numpy": no zero-division check (it would stop the vectoriser); no division here
# can be by zero (e + 2 >= 2).
_JIT = dict(cache=True, error_model="numpy", nogil=True, no_cfunc_wrapper=True)

TANH_ULPS = 5
"""Largest difference of :func:`tanh_fast` from libm's ``tanh`` [ulp] (module docstring)."""
TRIG_ULPS = 2
"""Largest difference of :func:`sin_fast`, :func:`cos_fast` from libm [ulp]."""
REDUCE_MAX = 1.0e6
"""Below this ``|x|`` [rad] sin and cos reduce the argument in arithmetic (fdlibm's medium
range is 2^20 pi/2 = 1.65e6); above, and for inf and NaN, they call libm."""

SMALL_MAX = 0.785
"""Below this ``|x|`` [rad] (just under pi/4: ``round(x 2/pi)`` is 0) the reduction of sin and
cos is the identity: :func:`sincos_small` skips it and gives the same bits."""

_ROUND = 6755399441055744.0  # 1.5 * 2^52: (v + _ROUND) - _ROUND rounds v to an integer (|v| < 2^51)

# tanh
_TANH_CLAMP = 22.0  # 1 - tanh(22) = 1.6e-19 < 2^-54: tanh rounds to 1 beyond
_INV_LN2 = 1.44269504088896338700e00
_LN2_HI = 6.93147180369123816490e-01  # 32 bits: k * _LN2_HI is exact for k < 2^21
_LN2_LO = 1.90821492927058770002e-10
# expm1(r) = r + r^2 p(r), |r| <= ln(2) / 2: p the minimax polynomial of degree 9 for the
# relative error of expm1, printed by `python benchmarks/vecmath_fit.py --degree 9` (Remez in
# 60 digits, coefficients rounded to doubles): 0.27 x 2^-53 (Taylor's of degree 13, before:
# 0.01 x 2^-53, two more multiply-adds; tanh 0.2 ns faster per value in the lanes)
_P0 = 0.5000000000000007
_P1 = 0.16666666666666696
_P2 = 0.0416666666665625
_P3 = 0.008333333333293249
_P4 = 0.0013888888936151155
_P5 = 0.00019841269986843162
_P6 = 2.4801499787519962e-05
_P7 = 2.7557116972372375e-06
_P8 = 2.7628216429333127e-07
_P9 = 2.516134416798723e-08

# sin, cos: fdlibm (e_rem_pio2.c, k_sin.c, k_cos.c; Sun Microsystems, freely redistributable)
_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00  # first 33 bits of pi/2
_PIO2_2 = 6.07710050630396597660e-11  # next 33 bits
_PIO2_2T = 2.02226624879595063154e-21  # pi/2 - (_PIO2_1 + _PIO2_2)
_PIO2_3 = 2.02226624871116645580e-21  # next 33 bits
_PIO2_3T = 8.47842766036889956997e-32  # pi/2 - (_PIO2_1 + _PIO2_2 + _PIO2_3)
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11


@intrinsic
def _pow2_rounded(typingctx, t):
    """2^k from ``t = v + _ROUND`` (k = round(v) in the low bits of t's significand, |k| < 1023):
    the low 12 bits of t shifted into the exponent field of 1.0 (integer shift and add on the
    bits: exact, and AVX2 has them for 4 lanes, vpsllq and vpaddq)."""
    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        bits = builder.bitcast(args[0], i64)
        e = builder.add(builder.shl(bits, ir.Constant(i64, 52)),
                        ir.Constant(i64, 0x3FF0000000000000))
        return builder.bitcast(e, ir.DoubleType())
    return types.float64(types.float64), codegen


@njit(**_JIT)
def tanh_fast(x):
    """tanh(x) within :data:`TANH_ULPS` of libm, for every double (no call, no branch)."""
    a = abs(x)
    a = _TANH_CLAMP if a > _TANH_CLAMP else a  # NaN stays NaN
    y = a + a
    t = y * _INV_LN2 + _ROUND
    kf = t - _ROUND  # k in [0, 64]
    r = (y - kf * _LN2_HI) - kf * _LN2_LO  # the first difference is exact (Sterbenz)
    # expm1(r) = r + r^2 p(r), p by Estrin's scheme: a third of Horner's latency (the lone
    # rollout waits on it), the same operation count in the lanes
    r2 = r * r
    r4 = r2 * r2
    b0 = (_P0 + r * _P1) + r2 * (_P2 + r * _P3)
    b1 = (_P4 + r * _P5) + r2 * (_P6 + r * _P7)
    b2 = _P8 + r * _P9
    p = (b0 + r4 * b1) + (r4 * r4) * b2
    u = r + r2 * p  # expm1(r)
    # s = 2^k from the bits of t (an integer shift and add: exact). A chain of 7 selects on
    # the bits of k, as before, computed the same value at 1.3 ns more per value in the lanes;
    # finding the bits by rounding k / 2^i stopped LLVM vectorising the lanes' loop.
    s = _pow2_rounded(t)
    e = s * u + (s - 1.0)  # expm1(y)
    return math.copysign(e / (e + 2.0), x)


@njit(**_JIT)
def _reduce(x):
    """(n mod 4, y0, y1): x = n pi/2 + y0 + y1, |y0 + y1| <= pi/4 (fdlibm, |x| < 2^20 pi/2)."""
    fn = (x * _INV_PIO2 + _ROUND) - _ROUND
    r = x - fn * _PIO2_1  # exact
    t = r
    w = fn * _PIO2_2
    r = t - w
    w = fn * _PIO2_2T - ((t - r) - w)
    t = r
    w = fn * _PIO2_3
    r = t - w
    w = fn * _PIO2_3T - ((t - r) - w)
    y0 = r - w
    y1 = (r - y0) - w
    m = ((fn - 1.5) * 0.25 + _ROUND) - _ROUND  # floor(fn / 4), exact
    return fn - 4.0 * m, y0, y1


@njit(**_JIT)
def _kernel_sin(x, y):
    """sin(x + y), |x + y| <= pi/4, y the tail (fdlibm's __kernel_sin)."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


@njit(**_JIT)
def _kernel_cos(x, y):
    """cos(x + y), |x + y| <= pi/4, y the tail (fdlibm's __kernel_cos, 2008 version)."""
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


@njit(**_JIT)
def sincos_reduced(x):
    """(sin(x), cos(x)) for |x| < :data:`REDUCE_MAX` (no call, no branch: vectorises)."""
    q, y0, y1 = _reduce(x)
    s = _kernel_sin(y0, y1)
    c = _kernel_cos(y0, y1)
    odd = (q == 1.0) | (q == 3.0)
    sv = c if odd else s
    cv = s if odd else c
    return (-sv if q >= 2.0 else sv), (-cv if (q == 1.0) | (q == 2.0) else cv)


@njit(**_JIT)
def sincos_small(x):
    """(sin(x), cos(x)) for ``|x| <`` :data:`SMALL_MAX`: the kernels on x itself, bitwise
    :func:`sincos_reduced` there (its reduction gives n = 0, y0 = x and y1 = +0 exactly: every
    step subtracts a product of fn = +0; measured on every test point too)."""
    return _kernel_sin(x, 0.0), _kernel_cos(x, 0.0)


@njit(**_JIT)
def sin_reduced(x):
    """sin(x) for |x| < :data:`REDUCE_MAX` (no call, no branch: vectorises)."""
    return sincos_reduced(x)[0]


@njit(**_JIT)
def cos_reduced(x):
    """cos(x) for |x| < :data:`REDUCE_MAX` (no call, no branch: vectorises)."""
    return sincos_reduced(x)[1]


@njit(**_JIT)
def sincos_fast(x):
    """(sin_fast(x), cos_fast(x)): :func:`sincos_small`, :func:`sincos_reduced` (the reduction
    and both kernels once) or libm, by ``|x|``; the lanes choose per block the same way, so a
    value is the same bits in both (the first two agree where both apply)."""
    a = abs(x)
    if a < SMALL_MAX:
        return sincos_small(x)
    if a < REDUCE_MAX:
        return sincos_reduced(x)
    return math.sin(x), math.cos(x)


@njit(**_JIT)
def sin_fast(x):
    """sin(x) for every double: :func:`sincos_fast`'s sine."""
    return sincos_fast(x)[0]


@njit(**_JIT)
def cos_fast(x):
    """cos(x) for every double: :func:`sincos_fast`'s cosine."""
    return sincos_fast(x)[1]


@njit(**_JIT)
def apply(kind, x, out):
    """out[i] = f(x[i]) for the arrays of a test or benchmark: kind 0 tanh_fast, 1 sin_fast,
    2 cos_fast, 3 sin_reduced, 4 cos_reduced, 5 libm tanh, 6 libm sin, 7 libm cos, 8 and 9
    sincos_fast's sine and cosine, 10 and 11 sincos_small's (the loops over the arithmetic
    ones vectorise as in the kernel)."""
    n = x.shape[0]
    if kind == 0:
        for i in range(n):
            out[i] = tanh_fast(x[i])
    elif kind == 1:
        for i in range(n):
            out[i] = sin_fast(x[i])
    elif kind == 2:
        for i in range(n):
            out[i] = cos_fast(x[i])
    elif kind == 3:
        for i in range(n):
            out[i] = sin_reduced(x[i])
    elif kind == 4:
        for i in range(n):
            out[i] = cos_reduced(x[i])
    elif kind == 5:
        for i in range(n):
            out[i] = math.tanh(x[i])
    elif kind == 6:
        for i in range(n):
            out[i] = math.sin(x[i])
    elif kind == 7:
        for i in range(n):
            out[i] = math.cos(x[i])
    elif kind == 8:
        for i in range(n):
            out[i] = sincos_fast(x[i])[0]
    elif kind == 9:
        for i in range(n):
            out[i] = sincos_fast(x[i])[1]
    elif kind == 10:
        for i in range(n):
            out[i] = sincos_small(x[i])[0]
    else:
        for i in range(n):
            out[i] = sincos_small(x[i])[1]
