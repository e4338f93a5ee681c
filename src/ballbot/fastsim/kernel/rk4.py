"""The classical RK4 step of one rollout, and the disturbance forces of a block's lanes."""

from numba import njit

from ballbot.fastsim.kernel.common import _JIT, _deriv_one, _generalized_force
from ballbot.fastsim.kernel.generated import N_Q, N_X


@njit(**_JIT)
def _rk4_one(x, h, T1, p1, qbuf, a, scratch, out):
    """One classical RK4 step of length h (the arithmetic of simulate._rk4_step); ``a``: the
    run's Active disturbances; ``scratch`` (6, n) keeps the stages k1..k4 in rows 1..4."""
    k1 = scratch[1]
    k2 = scratch[2]
    k3 = scratch[3]
    k4 = scratch[4]
    xt = scratch[5]
    _deriv_one(x, T1, p1, a, qbuf, k1)
    hh = 0.5 * h
    for i in range(N_X):
        xt[i] = x[i] + hh * k1[i]
    _deriv_one(xt, T1, p1, a, qbuf, k2)
    for i in range(N_X):
        xt[i] = x[i] + hh * k2[i]
    _deriv_one(xt, T1, p1, a, qbuf, k3)
    for i in range(N_X):
        xt[i] = x[i] + h * k3[i]
    _deriv_one(xt, T1, p1, a, qbuf, k4)
    h6 = h / 6.0
    for i in range(N_X):
        out[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(**_JIT)
def _lane_forces(L, x, lane_dist, runs, params, dist, act, x1, q1, Q):
    """Q of the lanes with an active disturbance (the others keep zeros); ``dist``: the
    batch's Disturbances, ``act[j]``: which of lane j's act."""
    for j in range(L):
        if lane_dist[j]:
            r = runs[j]
            for i in range(N_X):
                x1[i] = x[i * L + j]
            _generalized_force(x1, params[r], dist.n[r], act[j], dist.force[r],
                               dist.height[r], dist.torque[r], q1)
            for m in range(N_Q):
                Q[m * L + j] = q1[m]
