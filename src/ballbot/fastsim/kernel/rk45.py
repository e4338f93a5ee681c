"""scipy's RK45 over one segment: Dormand-Prince steps with its error norm and step control."""

import math

import numpy as np
from numba import njit

from ballbot.fastsim.kernel.common import _JIT, _cos_product, _deriv_one
from ballbot.fastsim.kernel.crossing import _crossing
from ballbot.fastsim.kernel.dopri import (
    _A21,
    _A31,
    _A32,
    _A41,
    _A42,
    _A43,
    _A51,
    _A52,
    _A53,
    _A54,
    _A61,
    _A62,
    _A63,
    _A64,
    _A65,
    _B1,
    _B3,
    _B4,
    _B5,
    _B6,
    _E1,
    _E3,
    _E4,
    _E5,
    _E6,
    _E7,
    _MAX_FACTOR,
    _MIN_FACTOR,
    _SAFETY,
    _dense,
    _rms,
)
from ballbot.fastsim.kernel.generated import DIVERGED, FAILED, FELL, I_PHI, I_THETA, N_PX, N_X, OK
from ballbot.fastsim.kernel.hardware import _wheel_speeds
from ballbot.fastsim.layouts import StepContext


@njit(**_JIT)
def _deriv_checked(x1, T1, p1, a, qbuf, dx):
    """Derivative; False if it is not finite (the reference raises and reports 'diverged').

    With a longer dx the state is augmented by the wheel angles: their derivative is the wheel
    speeds (simulate's _Hardware.rhs), with W^T stored after the parameters (p1[N_PX:]; not
    in ``a``: a larger tuple passed at every evaluation slowed the plain path by 5 %). ``a``:
    the run's Active disturbances.
    """
    _deriv_one(x1, T1, p1, a, qbuf, dx)
    for i in range(N_X):
        if not math.isfinite(dx[i]):
            return False
    n = dx.shape[0]
    if n > N_X:
        _wheel_speeds(x1, p1, p1[N_PX:].reshape((3, n - N_X)), dx[N_X:])
        for i in range(N_X, n):
            if not math.isfinite(dx[i]):
                return False
    return True


@njit(**_JIT)
def _initial_step(t0, y0, t_bound, tol, f0, T1, p1, a, qbuf, y1, f1, tmp):
    """scipy.integrate._ivp.common.select_initial_step (order 4); ``tol`` an Rk45. Returns
    (h, ok)."""
    rtol = tol.rtol
    atol = tol.atol
    interval = abs(t_bound - t0)
    if interval == 0.0:
        return 0.0, True
    n = y0.shape[0]
    for i in range(n):
        tmp[i] = y0[i] / (atol + abs(y0[i]) * rtol)
    d0 = _rms(tmp, n)
    for i in range(n):
        tmp[i] = f0[i] / (atol + abs(y0[i]) * rtol)
    d1 = _rms(tmp, n)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    h0 = min(h0, interval)
    for i in range(n):
        y1[i] = y0[i] + h0 * f0[i]
    if not _deriv_checked(y1, T1, p1, a, qbuf, f1):
        return h0, False
    for i in range(n):
        tmp[i] = (f1[i] - f0[i]) / (atol + abs(y0[i]) * rtol)
    d2 = _rms(tmp, n) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 5.0)
    return min(100.0 * h0, h1, interval, tol.max_step), True


@njit(**_JIT)
def _rk45_segment(t0, t1, y, h_hint, tol, T1, p1, cos_fall, a, qbuf, work, cm):
    """Integrate [t0, t1] from y (updated in place) as scipy's RK45 restarted at t0.

    ``tol``: the Rk45 settings; ``T1``, ``p1``, ``cos_fall``, ``a``: drive torque, prepared
    parameters, the fall limit's cosine and the Active disturbances of the segment (or None);
    ``work``: an Rk45Work.

    Returns (status, t_stop, h_next, n_steps): status OK, FELL (y at the crossing), DIVERGED
    or FAILED (y the last finite state at t_stop). ``cm[0]``: least cos(tilt) of the steps.
    y may be augmented by the wheel angles (longer than N_X): the error norm then covers them,
    as in the reference's augmented ODE. The stage states are formed for the first N_X entries
    only: no derivative depends on the wheel angles.
    """
    rtol = tol.rtol
    atol = tol.atol
    max_step = tol.max_step
    ks = work.ks
    ynew = work.ynew
    tmp = work.tmp
    rk = work.rk
    scratch = work.scratch
    n = y.shape[0]
    f = ks[7]
    if not _deriv_checked(y, T1, p1, a, qbuf, f):
        return DIVERGED, t0, h_hint, 0
    if h_hint > 0.0:
        h_abs = min(h_hint, t1 - t0)
    else:
        h_abs, ok = _initial_step(t0, y, t1, tol, f, T1, p1, a, qbuf, ynew, ks[0], tmp)
        if not ok:
            return DIVERGED, t0, h_hint, 0
    t = t0
    n_steps = 0
    while t != t1:
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if h_abs > max_step:
            h_abs = max_step
        elif h_abs < min_step:
            h_abs = min_step
        accepted = False
        rejected = False
        h = 0.0
        t_new = t
        while not accepted:
            if h_abs < min_step:
                return FAILED, t, h_abs, n_steps
            h = h_abs
            t_new = t + h
            if t_new - t1 > 0.0:
                t_new = t1
            h = t_new - t
            h_abs = abs(h)
            k0 = ks[0]
            for i in range(n):
                k0[i] = f[i]
            for i in range(N_X):
                tmp[i] = y[i] + (k0[i] * _A21) * h
            if not _deriv_checked(tmp, T1, p1, a, qbuf, ks[1]):
                return DIVERGED, t, h_abs, n_steps
            for i in range(N_X):
                tmp[i] = y[i] + (k0[i] * _A31 + ks[1][i] * _A32) * h
            if not _deriv_checked(tmp, T1, p1, a, qbuf, ks[2]):
                return DIVERGED, t, h_abs, n_steps
            for i in range(N_X):
                tmp[i] = y[i] + (k0[i] * _A41 + ks[1][i] * _A42 + ks[2][i] * _A43) * h
            if not _deriv_checked(tmp, T1, p1, a, qbuf, ks[3]):
                return DIVERGED, t, h_abs, n_steps
            for i in range(N_X):
                tmp[i] = y[i] + (k0[i] * _A51 + ks[1][i] * _A52 + ks[2][i] * _A53
                                 + ks[3][i] * _A54) * h
            if not _deriv_checked(tmp, T1, p1, a, qbuf, ks[4]):
                return DIVERGED, t, h_abs, n_steps
            for i in range(N_X):
                tmp[i] = y[i] + (k0[i] * _A61 + ks[1][i] * _A62 + ks[2][i] * _A63
                                 + ks[3][i] * _A64 + ks[4][i] * _A65) * h
            if not _deriv_checked(tmp, T1, p1, a, qbuf, ks[5]):
                return DIVERGED, t, h_abs, n_steps
            for i in range(n):
                ynew[i] = y[i] + h * (k0[i] * _B1 + ks[2][i] * _B3 + ks[3][i] * _B4
                                      + ks[4][i] * _B5 + ks[5][i] * _B6)
            if not _deriv_checked(ynew, T1, p1, a, qbuf, ks[6]):
                return DIVERGED, t, h_abs, n_steps
            for i in range(n):
                err = (k0[i] * _E1 + ks[2][i] * _E3 + ks[3][i] * _E4 + ks[4][i] * _E5
                       + ks[5][i] * _E6 + ks[6][i] * _E7) * h
                tmp[i] = err / (atol + max(abs(y[i]), abs(ynew[i])) * rtol)
            error_norm = _rms(tmp, n)
            if error_norm < 1.0:
                if error_norm == 0.0:
                    factor = _MAX_FACTOR
                else:
                    factor = min(_MAX_FACTOR, _SAFETY * error_norm ** (-0.2))
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                accepted = True
            else:
                h_abs *= max(_MIN_FACTOR, _SAFETY * error_norm ** (-0.2))
                rejected = True
        n_steps += 1
        for i in range(n):
            if not math.isfinite(ynew[i]):
                return DIVERGED, t, h_abs, n_steps
        cp = _cos_product(ynew[I_PHI], ynew[I_THETA])
        if cp - cos_fall < 0.0:
            rk[0] = t
            rk[1] = h
            for s in range(7):
                for i in range(n):
                    rk[2 + s * n + i] = ks[s][i]
            for i in range(n):
                rk[2 + 7 * n + i] = y[i]
            tf = _crossing(t, t_new, StepContext(y, T1, p1, qbuf, a, cos_fall, scratch), rk)
            if tf < t_new:
                _dense(rk, tf, y)
            else:
                for i in range(n):
                    y[i] = ynew[i]
            return FELL, tf, h_abs, n_steps
        cm[0] = min(cm[0], cp)
        for i in range(n):
            y[i] = ynew[i]
            f[i] = ks[6][i]
        t = t_new
    return OK, t1, h_abs, n_steps
