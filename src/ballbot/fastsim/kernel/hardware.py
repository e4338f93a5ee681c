"""Wheel angles and speeds, the sensor model and the computation delay: the real robot's effects.

The effects of :func:`ballbot.simulation.simulate` (its _Hardware) that the compiled loop has:
wheel angles integrated with the plant, the sensor model of :class:`ballbot.sensors.SensorSuite`
and the computation delay. :mod:`ballbot.fastsim.sensors` fills the per-run tables (a Hardware of
:mod:`ballbot.fastsim.layouts`): columns of ``flags``: the run has hardware (wheel angles,
signals), a sensor model, planar kinematics, exact wheel speeds, measurement delay, computation
delay, IMU angle noise, IMU rate noise, a quantising encoder (``H_*``); columns of ``real``: IMU
angle bias (3), rate bias (3), count q, sample period, ball radius (``R_*``). Each lane keeps its
LaneMemory rows (:func:`_hw_alloc`).
"""

import math

import numpy as np
from numba import njit

from ballbot.fastsim.kernel.common import _JIT, _JIT_ENTRY, _JIT_NO_RC
from ballbot.fastsim.kernel.generated import (
    I_PHI,
    I_PSID,
    N_Q,
    N_X,
    N_Y,
    drive_jacobian,
    drive_lanes,
)
from ballbot.fastsim.layouts import LaneMemory

H_AUG, H_SENS, H_PLANAR, H_EXACT, H_MDELAY, H_CDELAY, H_NA, H_NR, H_COUNTS = range(9)
R_ABIAS, R_RBIAS, R_Q, R_DT, R_RADIUS = 0, 3, 6, 7, 8


@njit(**_JIT_ENTRY, _nrt=False)  # tests call it from Python
def _wheel_speeds(x1, p1, wt1, out):
    """out = W (A(q) q_dot): Ballbot3D.wheel_speeds, the wheel speeds relative to the body.

    ``wt1`` is W^T (3, n_u); the sums run in the order of the two matrix products.
    """
    jac = drive_jacobian(x1, p1)
    o0 = 0.0
    o1 = 0.0
    o2 = 0.0
    for m in range(N_Q):
        v = x1[5 + m] if m < 5 else x1[11]  # q_dot: x[5:10], and the spin rate x[11]
        o0 += jac[m] * v
        o1 += jac[N_Q + m] * v
        o2 += jac[2 * N_Q + m] * v
    for i in range(out.shape[0]):
        out[i] = wt1[0, i] * o0 + wt1[1, i] * o1 + wt1[2, i] * o2


@njit(**_JIT_NO_RC)
def _wheel_lanes(L, x, aug, alive, runs, pr, wt, x1, out):
    """Wheel speeds (out[j]) of the lanes with wheel angles, from the lane-minor state x."""
    for j in range(L):
        if aug[j] and alive[j]:
            for i in range(N_X):
                x1[i] = x[i * L + j]
            _wheel_speeds(x1, pr[runs[j]], wt[runs[j]], out[j])


@njit(**_JIT_NO_RC)
def _wheel_block(L, x, p, aug, alive, runs, pr, wt, x1, jac, lane_scratch, out):
    """_wheel_lanes of a block: for L = LANES (``lane_scratch`` not None) the Jacobians of all
    lanes at once (``drive_lanes`` into ``jac``, 3 N_Q L; ``p`` the block's lane-minor
    parameters), then per lane the sums of _wheel_speeds in its order: bitwise the same.

    Call it after ``rhs_lanes(x, ..., lane_scratch)``: in exact mode ``drive_lanes`` reads the
    sines and cosines of x that ``rhs_lanes`` left in the scratch."""
    if lane_scratch is None:
        _wheel_lanes(L, x, aug, alive, runs, pr, wt, x1, out)
        return
    n_aug = 0
    for j in range(L):
        if aug[j] and alive[j]:
            n_aug += 1
    if n_aug == 0:  # no lane reads its wheel angles: nothing to compute
        return
    drive_lanes(x, p, jac, lane_scratch)
    for j in range(L):
        if not (aug[j] and alive[j]):
            continue
        o0 = 0.0
        o1 = 0.0
        o2 = 0.0
        for m in range(N_Q):
            v = x[(5 + m) * L + j] if m < 5 else x[11 * L + j]
            o0 += jac[m * L + j] * v
            o1 += jac[(N_Q + m) * L + j] * v
            o2 += jac[(2 * N_Q + m) * L + j] * v
        wt1 = wt[runs[j]]
        oj = out[j]
        for i in range(oj.shape[0]):
            oj[i] = wt1[0, i] * o0 + wt1[1, i] * o1 + wt1[2, i] * o2


@njit(**_JIT_NO_RC)
def _rk4_wheels(x, h, p1, wt1, scratch, zw):
    """Advance the wheel angles zw over the RK4 step of length h from x that _rk4_one just took.

    Its stages k1..k3 are still in scratch[1:4]; the stage states are rebuilt with the same
    arithmetic, so zw is what the augmented step of the reference gives. scratch[0] and [4]
    (the margin and k4, no longer needed) hold the stage speeds and their running sum, added
    in the order of w1 + 2 w2 + 2 w3 + w4.
    """
    n_u = zw.shape[0]
    w = scratch[0, :n_u]
    acc = scratch[4, :n_u]
    xt = scratch[5]
    hh = 0.5 * h
    _wheel_speeds(x, p1, wt1, acc)
    for i in range(N_X):
        xt[i] = x[i] + hh * scratch[1, i]
    _wheel_speeds(xt, p1, wt1, w)
    for i in range(n_u):
        acc[i] = acc[i] + 2.0 * w[i]
    for i in range(N_X):
        xt[i] = x[i] + hh * scratch[2, i]
    _wheel_speeds(xt, p1, wt1, w)
    for i in range(n_u):
        acc[i] = acc[i] + 2.0 * w[i]
    for i in range(N_X):
        xt[i] = x[i] + h * scratch[3, i]
    _wheel_speeds(xt, p1, wt1, w)
    h6 = h / 6.0
    for i in range(n_u):
        zw[i] = zw[i] + h6 * (acc[i] + w[i])


@njit(**_JIT)
def _hw_alloc(L, n_u, runs, hw):
    """The LaneMemory of a block of L lanes (runs[j] in lane j) for the Hardware tables ``hw``:
    its rings hold the longest measurement and computation delay of the block's runs."""
    dm = 0
    dc = 0
    for j in range(L):
        dm = max(dm, hw.flags[runs[j], H_MDELAY])
        dc = max(dc, hw.flags[runs[j], H_CDELAY])
    n = L
    return LaneMemory(
        np.zeros((n, n_u)), np.zeros((n, n_u)), np.zeros((4, n, n_u)), np.zeros((n, 3)),
        np.zeros((n, 2)), np.zeros((n, n_u)), np.zeros((n, n_u)), np.zeros((n, n_u)),
        np.zeros((n, dm + 1, N_Y)), np.zeros((n, N_Y)), np.zeros((n, dc + 1, n_u)),
        np.zeros((n, dc + 1), dtype=np.bool_), np.zeros(n, dtype=np.bool_),
        np.zeros(n, dtype=np.int64))


@njit(**_JIT_NO_RC)
def _omega_world(ph, th, ps, planar, v0, v1, v2, w0, w1, w2):
    """The first two entries of R v + E w (ballbot.sensors._world_maps; R = E = I if planar).

    R = Rz(psi) Ry(theta) Rx(phi) and E the Euler-rate matrix, written as
    ballbot.models.newton_euler.rotation and euler_rate_matrix write them.
    """
    if planar:
        return v0 + w0, v1 + w1
    cf = math.cos(ph)
    sf = math.sin(ph)
    ct = math.cos(th)
    st = math.sin(th)
    cp = math.cos(ps)
    sp = math.sin(ps)
    r0 = cp * ct * v0 + (cp * st * sf - sp * cf) * v1 + (cp * st * cf + sp * sf) * v2
    r1 = sp * ct * v0 + (sp * st * sf + cp * cf) * v1 + (sp * st * cf - cp * sf) * v2
    e0 = cp * ct * w0 + (-sp) * w1 + 0.0 * w2
    e1 = sp * ct * w0 + cp * w1 + 0.0 * w2
    return r0 + e0, r1 + e1


@njit(**_JIT_NO_RC)
def _hw_measure(j, r, x1, wa, p1, wt1, x0s, hw, mem):
    """Take a controller sample of lane j (run r): mem.meas[j] is what the controller receives.

    As ballbot.sensors.SensorSuite.measure, in its order of operations: IMU angles and rates
    with bias and the pre-drawn noise of this sample, encoders ``floor(angle / q) q``, wheel
    speeds (backward difference, zero at the first sample, or exact), ball velocity through
    pinv(W), odometry by the midpoint rule, then the measurement delay. Without a sensor model
    the controller receives the true state. Also keeps the true wheel speeds (mem.true_speeds[j]).
    """
    h_int = hw.flags
    hr = hw.real[r]
    jm = hw.J[r]
    prev_ang = mem.angles[j]
    pos = mem.position[j]
    enc = mem.encoder[j]
    spd = mem.speeds[j]
    wtrue = mem.true_speeds[j]
    ring = mem.meas_ring[j]
    meas = mem.meas[j]
    nsamp = mem.samples
    k = nsamp[j]
    nsamp[j] = k + 1
    _wheel_speeds(x1, p1, wt1, wtrue)
    if not h_int[r, H_SENS]:
        for i in range(N_Y):
            meas[i] = x1[i]
        return
    ph = x1[I_PHI] + hr[R_ABIAS]
    th = x1[I_PHI + 1] + hr[R_ABIAS + 1]
    ps = x1[I_PHI + 2] + hr[R_ABIAS + 2]
    pd = x1[I_PSID - 2] + hr[R_RBIAS]
    td = x1[I_PSID - 1] + hr[R_RBIAS + 1]
    sd = x1[I_PSID] + hr[R_RBIAS + 2]
    if h_int[r, H_NA]:
        noise = hw.noise[r, k]
        ph = ph + noise[0]
        th = th + noise[1]
        ps = ps + noise[2]
    if h_int[r, H_NR]:
        noise = hw.noise[r, k]
        pd = pd + noise[3]
        td = td + noise[4]
        sd = sd + noise[5]
    q = hr[R_Q]
    dt = hr[R_DT]
    rad = hr[R_RADIUS]
    planar = h_int[r, H_PLANAR] != 0
    # encoder increments over the sample: pinv(W) of them for the odometry
    j0 = 0.0
    j1 = 0.0
    j2 = 0.0
    n_u = enc.shape[0]
    for i in range(n_u):
        e = math.floor(wa[i] / q) * q if h_int[r, H_COUNTS] else wa[i]
        d = e - enc[i]
        enc[i] = e
        if h_int[r, H_EXACT]:
            spd[i] = wtrue[i]
        elif k == 0:
            spd[i] = 0.0
        else:
            spd[i] = d / dt
        j0 += jm[0, i] * d
        j1 += jm[1, i] * d
        j2 += jm[2, i] * d
    o0 = 0.0
    o1 = 0.0
    o2 = 0.0
    for i in range(n_u):
        o0 += jm[0, i] * spd[i]
        o1 += jm[1, i] * spd[i]
        o2 += jm[2, i] * spd[i]
    b0, b1 = _omega_world(ph, th, ps, planar, o0, o1, o2, pd, td, sd)
    if k == 0:
        pos[0] = x0s[r, 0]
        pos[1] = x0s[r, 1]
    else:
        d0, d1 = _omega_world(0.5 * (ph + prev_ang[0]), 0.5 * (th + prev_ang[1]),
                              0.5 * (ps + prev_ang[2]), planar, j0, j1, j2,
                              ph - prev_ang[0], th - prev_ang[1], ps - prev_ang[2])
        pos[0] = pos[0] + rad * d1
        pos[1] = pos[1] + rad * (-d0)
    prev_ang[0] = ph
    prev_ang[1] = th
    prev_ang[2] = ps
    dm = h_int[r, H_MDELAY]
    row = ring[k % (dm + 1)]
    row[0] = pos[0]
    row[1] = pos[1]
    row[2] = ph
    row[3] = th
    row[4] = ps
    row[5] = rad * b1
    row[6] = rad * (-b0)
    row[7] = pd
    row[8] = td
    row[9] = sd
    src = ring[max(0, k - dm) % (dm + 1)]
    for i in range(N_Y):
        meas[i] = src[i]


@njit(**_JIT_NO_RC)
def _hw_apply(j, r, u_ctl, u_app, hw, mem):
    """Computation delay of lane j: the clipped command u_app joins the queue and u_app becomes
    the command of d samples ago (zeros before the first one arrives), as simulate's
    _Hardware.apply; mem.limited[j] is its clip flag (u != the controller's output)."""
    d = hw.flags[r, H_CDELAY]
    ring = mem.cmd_ring[j]
    clip = mem.clip_ring[j]
    k = mem.samples[j] - 1
    slot = k % (d + 1)
    clipped = False
    for i in range(u_app.shape[0]):
        ring[slot, i] = u_app[i]
        if u_app[i] != u_ctl[i]:
            clipped = True
    clip[slot] = clipped
    if k >= d:
        src = (k - d) % (d + 1)
        for i in range(u_app.shape[0]):
            u_app[i] = ring[src, i]
        mem.limited[j] = clip[src]
    else:
        for i in range(u_app.shape[0]):
            u_app[i] = 0.0
        mem.limited[j] = False


@njit(**_JIT_NO_RC)
def _hw_record(rec, r, row, j, wa, speeds, mem):
    """The hardware signals of recorded row ``row`` of run r (lane j) into ``rec.hw``: what the
    controller received, wheel angles and speeds at the row, the encoder readings and wheel-speed
    estimates of the last sample, the limit flag."""
    q = rec.offset[r]
    if q < 0 or row >= rec.hw.shape[1]:
        return
    n_u = wa.shape[0]
    out = rec.hw[q, row]
    for i in range(N_Y):
        out[i] = mem.meas[j, i]
    for i in range(n_u):
        out[N_Y + i] = wa[i]
        out[N_Y + n_u + i] = speeds[i]
        out[N_Y + 2 * n_u + i] = mem.speeds[j, i]
        out[N_Y + 3 * n_u + i] = mem.encoder[j, i]
    out[N_Y + 4 * n_u] = 1.0 if mem.limited[j] else 0.0
