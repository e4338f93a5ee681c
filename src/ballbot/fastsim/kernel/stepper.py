"""One control period of many learning environments: the caller's torques, held, with RK4.

The entry points of :mod:`ballbot.fastsim.stepper` (the environments of :mod:`ballbot.envs`):
``env_reset`` starts an environment's episode, ``env_step`` advances a block of them by one
control period. The arithmetic is the compiled loop's: the same model functions (``rhs_one``,
``rhs_lanes``: a lane computes bit for bit what ``rhs_one`` computes), the same RK4 stage
combinations, wheel angles integrated with the plant (``_wheel_block``, as the loop's hardware
variant), the same sensor model, computation delay and controller sample (``_hw_measure``,
``_hw_apply``, ``_controller_sample``: the law printed from its one definition) and the same
divergence and fall tests per RK4 step. What differs from a rollout: the torques come from the
caller once per period (plus the law's command in residual mode), a push acts over whole periods
(the kernel tests each period's midpoint against its start and end), and a fall stops the
environment at the end of the RK4 step whose state is beyond the fall tilt (no crossing search:
the episode ends there).

Arguments: ``env`` an EnvBatch (:mod:`ballbot.fastsim.layouts`), ``law`` the law's records (one
row per environment), ``hw`` the Hardware tables and ``mem`` a LaneMemory, both with one row per
environment, ``dist`` Disturbances with one row per environment (its pushes).
"""

import math

import numpy as np
from numba import njit

from ballbot.fastsim.kernel.common import _JIT_ENTRY, _cos_product
from ballbot.fastsim.kernel.controller import _controller_reset, _controller_sample
from ballbot.fastsim.kernel.generated import (
    DIVERGED,
    FAILED,
    FELL,
    I_PHI,
    I_THETA,
    LANES,
    N_PX,
    N_Q,
    N_X,
    OK,
    prepare_parameters,
    rhs_lanes,
    rhs_one,
)
from ballbot.fastsim.kernel.hardware import H_SENS, _hw_apply, _hw_measure, _wheel_block
from ballbot.fastsim.kernel.rk4 import _lane_forces


@njit(**_JIT_ENTRY)
def env_reset(e, env, law, hw, mem):
    """Environment e starts an episode at ``env.x0[e]``: prepared parameters, the law's reset,
    wheel angles and sensor memory zeroed, the first measurement (``mem.meas[e]``; the sensor
    law starts over at this first sample)."""
    prepare_parameters(env.params[e], env.px[e])
    for i in range(N_X):
        env.x[e, i] = env.x0[e, i]
    env.t[e] = 0.0
    env.status[e] = OK
    if _cos_product(env.x[e, I_PHI], env.x[e, I_THETA]) - env.cos_fall[e] < 0.0:
        env.status[e] = FELL
    _controller_reset(law, e)
    for i in range(mem.zw.shape[1]):
        mem.zw[e, i] = 0.0
        mem.zwn[e, i] = 0.0
        mem.encoder[e, i] = 0.0
        mem.speeds[e, i] = 0.0
        mem.true_speeds[e, i] = 0.0
        env.base[e, i] = 0.0
        env.applied[e, i] = 0.0
    mem.cmd_ring[e, :, :] = 0.0
    mem.clip_ring[e, :] = False
    mem.limited[e] = False
    mem.samples[e] = 0
    _hw_measure(e, e, e, env.x[e], mem.zw[e], env.params[e], env.wheels[e], hw, mem)


@njit(**_JIT_ENTRY)
def env_step(e0, n_sub, h, dt, env, law, hw, mem, dist, lane_scratch):
    """Advance environments e0 .. e0 + L - 1 by one control period (L = 1 with ``lane_scratch``
    None, else LANES, vectorised across lanes) and take their next measurement.

    Per environment that is ``ok``: the base command (the law's sample on its measurement and
    reference, residual mode only), the command ``base + action`` clipped to the torque limit,
    the computation delay, then ``n_sub`` RK4 steps of length ``h`` with the torques held; an
    environment stops (status fell or diverged) at the first step that ends beyond the fall
    tilt or non-finite. Returns nothing: everything is written into ``env`` and ``mem``.
    """
    L = 1 if lane_scratch is None else LANES
    n_u = env.wheels.shape[2]
    x = np.zeros(N_X * L)
    xn = np.empty(N_X * L)
    xt = np.empty(N_X * L)
    ks = np.empty((4, N_X * L))
    p = np.empty(N_PX * L)
    T = np.zeros(3 * L)
    Q = np.zeros(N_Q * L)
    xs = np.empty((L, N_X))
    zw = np.zeros((L, n_u))
    zwn = np.zeros((L, n_u))
    wk = np.zeros((4, L, n_u))
    jac = np.empty(3 * N_Q * L)  # the block's drive Jacobians (_wheel_block)
    alive = np.zeros(L, dtype=np.bool_)
    stepped = np.zeros(L, dtype=np.bool_)   # stepped this period (measured at its end)
    aug = np.zeros(L, dtype=np.bool_)      # wheel angles integrated: only the encoders read them
    runs = np.empty(L, dtype=np.int64)
    act = np.zeros((L, dist.start.shape[1]), dtype=np.bool_)
    lane_dist = np.zeros(L, dtype=np.bool_)
    x1 = np.empty(N_X)
    q1 = np.empty(N_Q)
    u_cmd = np.empty(n_u)
    has_d = False
    n_alive = 0
    for j in range(L):
        e = e0 + j
        runs[j] = e
        for i in range(N_PX):
            p[i * L + j] = env.px[e, i]
        if env.status[e] != OK:
            continue
        ok = True
        if env.residual[e]:
            ok = _controller_sample(law, e, mem.meas[e], env.ref[e], env.base[e])
        else:
            for i in range(n_u):
                env.base[e, i] = 0.0
        if not ok:
            env.status[e] = FAILED
            continue
        for i in range(n_u):
            u_cmd[i] = env.base[e, i] + env.action[e, i]
            env.applied[e, i] = min(max(u_cmd[i], -env.limit[e, i]), env.limit[e, i])
        _hw_apply(e, e, u_cmd, env.applied[e], hw, mem)
        for a in range(3):
            acc = 0.0
            for i in range(n_u):
                acc += env.wheels[e, a, i] * env.applied[e, i]
            T[a * L + j] = acc
        for i in range(N_X):
            xs[j, i] = env.x[e, i]
            x[i * L + j] = env.x[e, i]
        for i in range(n_u):
            zw[j, i] = mem.zw[e, i]
        mid = env.t[e] + 0.5 * dt
        for d in range(dist.n[e]):
            if dist.start[e, d] <= mid < dist.end[e, d]:
                act[j, d] = True
                lane_dist[j] = True
                has_d = True
        aug[j] = hw.flags[e, H_SENS] != 0
        alive[j] = True
        stepped[j] = True
        n_alive += 1
    for _ in range(n_sub):
        if n_alive == 0:
            break
        hh = 0.5 * h
        h6 = h / 6.0
        for st in range(4):  # the loop's stages: k_st = f(x + c_st k_{st-1}), c = h/2, h/2, h
            xin = x if st == 0 else xt
            k_st = ks[st]
            if has_d:
                _lane_forces(L, xin, lane_dist, runs, env.params, dist, act, x1, q1, Q)
            if lane_scratch is None:
                rhs_one(xin, T, Q, p, k_st)
            else:
                rhs_lanes(xin, T, Q, p, k_st, lane_scratch)
            # after rhs_lanes: drive_lanes reads the sines and cosines it left in the scratch
            _wheel_block(L, xin, p, aug, alive, runs, env.params, env.wheels, x1, jac,
                         lane_scratch, wk[st])
            if st < 3:
                c = h if st == 2 else hh
                for i in range(N_X * L):
                    xt[i] = x[i] + c * k_st[i]
        k1, k2, k3, k4 = ks[0], ks[1], ks[2], ks[3]
        for i in range(N_X * L):
            xn[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        for j in range(L):
            if not alive[j]:
                continue
            e = e0 + j
            finite = True
            for i in range(n_u if aug[j] else 0):
                zwn[j, i] = zw[j, i] + h6 * (wk[0, j, i] + 2.0 * wk[1, j, i]
                                             + 2.0 * wk[2, j, i] + wk[3, j, i])
                if not math.isfinite(zwn[j, i]):
                    finite = False
            for i in range(N_X):
                if not math.isfinite(xn[i * L + j]):
                    finite = False
            code = OK
            if not finite:
                code = DIVERGED
            else:
                for i in range(N_X):
                    xs[j, i] = xn[i * L + j]
                for i in range(n_u if aug[j] else 0):
                    zw[j, i] = zwn[j, i]
                if _cos_product(xs[j, I_PHI], xs[j, I_THETA]) - env.cos_fall[e] < 0.0:
                    code = FELL
            if code != OK:
                # the lane stops; its entries compute zeros with the others from here on
                env.status[e] = code
                alive[j] = False
                n_alive -= 1
                lane_dist[j] = False
                for i in range(N_X):
                    xn[i * L + j] = 0.0
                for a in range(3):
                    T[a * L + j] = 0.0
                for m in range(N_Q):
                    Q[m * L + j] = 0.0
        for i in range(N_X * L):
            x[i] = xn[i]
    for j in range(L):
        e = e0 + j
        if not stepped[j]:
            continue
        for i in range(N_X):
            env.x[e, i] = xs[j, i]
        for i in range(n_u):
            mem.zw[e, i] = zw[j, i]
        env.t[e] = env.t[e] + dt
        _hw_measure(e, e, e, env.x[e], mem.zw[e], env.params[e], env.wheels[e], hw, mem)


@njit(**_JIT_ENTRY)
def env_step_range(e0, e1, n_sub, h, dt, env, law, hw, mem, dist, lane_scratch):
    """``env_step`` over environments [e0, e1): blocks of LANES, then one by one (one call
    from Python for a thread's share: no dispatch per block)."""
    e = e0
    while e + LANES <= e1:
        env_step(e, n_sub, h, dt, env, law, hw, mem, dist, lane_scratch)
        e += LANES
    while e < e1:
        env_step(e, n_sub, h, dt, env, law, hw, mem, dist, None)
        e += 1
