"""Wheel angles and speeds, the sensor model and the computation delay: the real robot's effects.

The effects of :func:`ballbot.simulation.simulate` (its _Hardware) that the compiled loop has:
wheel angles integrated with the plant, the sensor model and the computation delay. The sensor
model is the law of :func:`ballbot.sensors.sensing_definition` (``_sens_reset``, ``_sens_step``,
printed from its one definition, the law :class:`ballbot.sensors.SensorSuite` runs): here only
its plumbing (the lane's measurement input, the sample's pre-drawn noise, the law's row).
:mod:`ballbot.fastsim.sensors` fills the per-run tables (a Hardware of
:mod:`ballbot.fastsim.layouts`): columns of ``flags``: the run has hardware (wheel angles,
signals), a sensor model, computation delay (``H_*``). Each lane keeps its LaneMemory rows
(:func:`ballbot.fastsim.layouts.lane_memory`, made by the caller).
"""

from numba import njit

from ballbot.fastsim.kernel.common import _JIT_ENTRY, _JIT_NO_RC
from ballbot.fastsim.kernel.generated import (
    N_Q,
    N_X,
    N_Y,
    _sens_reset,
    _sens_step,
    drive_jacobian,
    drive_lanes,
)

H_AUG, H_SENS, H_CDELAY = range(3)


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


@njit(**_JIT_NO_RC)
def _hw_measure(j, r, row, x1, wa, p1, wt1, hw, mem):
    """Take a controller sample of lane j (run r, sensor law row ``row``): mem.meas[j] is what
    the controller receives.

    With a sensor model, a step of the sensor law on ``[x, wheel angles, true wheel speeds]``
    and this sample's pre-drawn standard normals (its reset first, at the run's first sample);
    its encoder readings and wheel-speed estimates are kept for the recorded rows. Without one
    the controller receives the true state. Also keeps the true wheel speeds
    (mem.true_speeds[j]).
    """
    wtrue = mem.true_speeds[j]
    meas = mem.meas[j]
    k = mem.samples[j]
    mem.samples[j] = k + 1
    _wheel_speeds(x1, p1, wt1, wtrue)
    if not hw.flags[r, H_SENS]:
        for i in range(N_Y):
            meas[i] = x1[i]
        return
    law = hw.sens
    if k == 0:
        _sens_reset(law.params, law.state, row)
    n_u = wa.shape[0]
    y = mem.sens_y[j]
    for i in range(N_X):
        y[i] = x1[i]
    for i in range(n_u):
        y[N_X + i] = wa[i]
        y[N_X + n_u + i] = wtrue[i]
    # the noise table has one row of zeros when no run is noisy (a sample beyond the table
    # reads its last row rather than past its end)
    z = hw.noise[r, min(k, hw.noise.shape[1] - 1)]
    _sens_step(law.params, law.state, law.work, y, z, meas, law.signals, row)
    for i in range(n_u):
        mem.encoder[j, i] = law.signals.encoder[row, i]
        mem.speeds[j, i] = law.signals.speeds[row, i]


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
    _hw_record_wheels(rec, r, row, wa, speeds)
    for i in range(n_u):
        out[N_Y + 2 * n_u + i] = mem.speeds[j, i]
        out[N_Y + 3 * n_u + i] = mem.encoder[j, i]
    out[N_Y + 4 * n_u] = 1.0 if mem.limited[j] else 0.0


@njit(**_JIT_NO_RC)
def _hw_record_wheels(rec, r, row, wa, speeds):
    """The wheel angles ``wa`` and true wheel speeds ``speeds`` of recorded row ``row`` of run r
    (their columns of ``rec.hw``)."""
    q = rec.offset[r]
    if q < 0 or row >= rec.hw.shape[1]:
        return
    n_u = wa.shape[0]
    out = rec.hw[q, row]
    for i in range(n_u):
        out[N_Y + i] = wa[i]
        out[N_Y + n_u + i] = speeds[i]
