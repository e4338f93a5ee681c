"""The Dormand-Prince 5(4) pair as in scipy.integrate.RK45: tableau, error norm, dense output."""

import math

import numpy as np
from numba import njit

from ballbot.fastsim.kernel.common import _JIT

# Dormand-Prince 5(4), as scipy.integrate.RK45 (same tableau, error estimate and step control).
_C2, _C3, _C4, _C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
_A21 = 1.0 / 5.0
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63, _A64, _A65 = (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0,
                                -5103.0 / 18656.0)
_B1, _B3, _B4, _B5, _B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
_E1, _E3, _E4, _E5, _E6, _E7 = (-71.0 / 57600.0, 71.0 / 16695.0, -71.0 / 1920.0,
                                17253.0 / 339200.0, -22.0 / 525.0, 1.0 / 40.0)
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0
_DP_P = np.array([
    [1.0, -8048581381.0 / 2820520608.0, 8663915743.0 / 2820520608.0,
     -12715105075.0 / 11282082432.0],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200.0 / 32700410799.0, -68118460800.0 / 10900136933.0,
     87487479700.0 / 32700410799.0],
    [0.0, -1754552775.0 / 470086768.0, 14199869525.0 / 1410260304.0,
     -10690763975.0 / 1880347072.0],
    [0.0, 127303824393.0 / 49829197408.0, -318862633887.0 / 49829197408.0,
     701980252875.0 / 199316789632.0],
    [0.0, -282668133.0 / 205662961.0, 2019193451.0 / 616988883.0, -1453857185.0 / 822651844.0],
    [0.0, 40617522.0 / 29380423.0, -110615467.0 / 29380423.0, 69997945.0 / 29380423.0],
])


@njit(**_JIT)
def _rms(v, n):
    acc = 0.0
    for i in range(n):
        acc += v[i] * v[i]
    return math.sqrt(acc) / math.sqrt(float(n))


@njit(**_JIT)
def _dense(rk, t, out):
    """RK45 dense output (scipy's RkDenseOutput with Q = K^T P) at time t.

    ``rk = [t_old, h, K (7 x n), y_old]`` with n = len(out) (N_X, or N_X + wheels when the
    wheel angles are integrated with the plant).
    """
    n = out.shape[0]
    t_old = rk[0]
    h = rk[1]
    xx = (t - t_old) / h
    p1 = xx
    p2 = p1 * xx
    p3 = p2 * xx
    p4 = p3 * xx
    for i in range(n):
        q0 = 0.0
        q1 = 0.0
        q2 = 0.0
        q3 = 0.0
        for s in range(7):
            kv = rk[2 + s * n + i]
            q0 += kv * _DP_P[s, 0]
            q1 += kv * _DP_P[s, 1]
            q2 += kv * _DP_P[s, 2]
            q3 += kv * _DP_P[s, 3]
        out[i] = h * (q0 * p1 + q1 * p2 + q2 * p3 + q3 * p4) + rk[2 + 7 * n + i]
