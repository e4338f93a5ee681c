"""The fall crossing inside an integrator step: Brent's method, as scipy's brentq.

As ballbot.simulation.loop._crossing: the root of the fall margin ``cos(tilt) - cos(fall)`` over
the step, on the RK4 step of variable length (``rk`` None) or on the RK45 dense output of the
step ``rk`` (``[t_old, h, K (7 x n), y_old]``). Which of the two is a compile-time choice: the
RK4 loop's variant does not compile the dense output.
"""

import math

from numba import njit

from ballbot.fastsim.kernel.common import _EPS, _JIT, _cos_product
from ballbot.fastsim.kernel.dopri import _dense
from ballbot.fastsim.kernel.generated import I_PHI, I_THETA
from ballbot.fastsim.kernel.rk4 import _rk4_one

_MAXITER = 200  # scipy's default


@njit(**_JIT)
def _crossing(a, b, ctx, rk):
    """The root of the margin on [a, b] of the step (``ctx``, ``rk``); b if it cannot be
    bracketed."""
    ga = _margin_at(a, ctx, rk)
    if not math.isfinite(ga) or ga < 0.0:
        return b
    if ga == 0.0:
        return a
    xtol = max(1e-13, 4.0 * _EPS * max(abs(a), abs(b)))
    return _brentq(a, b, xtol, 4.0 * _EPS, ctx, rk)


@njit(**_JIT)
def _brentq(a, b, xtol, rtol, ctx, rk):
    """Root of the fall margin on [a, b] (scipy's brentq, the same iteration, at most
    ``_MAXITER`` of them)."""
    xpre = a
    xcur = b
    xblk = 0.0
    fblk = 0.0
    spre = 0.0
    scur = 0.0
    fpre = _margin_at(xpre, ctx, rk)
    fcur = _margin_at(xcur, ctx, rk)
    if fpre == 0.0:
        return xpre
    if fcur == 0.0:
        return xcur
    if (fpre < 0.0) == (fcur < 0.0):
        return b
    for _ in range(_MAXITER):
        if fpre != 0.0 and fcur != 0.0 and ((fpre < 0.0) != (fcur < 0.0)):
            xblk = xpre
            fblk = fpre
            spre = xcur - xpre
            scur = spre
        if abs(fblk) < abs(fcur):
            xpre = xcur
            xcur = xblk
            xblk = xpre
            fpre = fcur
            fcur = fblk
            fblk = fpre
        delta = (xtol + rtol * abs(xcur)) / 2.0
        sbis = (xblk - xcur) / 2.0
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2.0 * abs(stry) < min(abs(spre), 3.0 * abs(sbis) - delta):
                spre = scur
                scur = stry
            else:
                spre = sbis
                scur = sbis
        else:
            spre = sbis
            scur = sbis
        xpre = xcur
        fpre = fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0.0 else -delta
        fcur = _margin_at(xcur, ctx, rk)
    return xcur


@njit(**_JIT)
def _margin_at(s, ctx, rk):
    """Fall margin cos(tilt) - cos(fall) at a point of the step ``ctx`` (a StepContext): the
    RK4 step of length s from ctx.x (``rk`` None), or the RK45 dense output at time s."""
    out = ctx.scratch[0]
    if rk is None:
        _rk4_one(ctx.x, s, ctx.T, ctx.p, ctx.q, ctx.active, ctx.scratch, out)
    else:
        _dense(rk, s, out)
    return _cos_product(out[I_PHI], out[I_THETA]) - ctx.cos_fall
