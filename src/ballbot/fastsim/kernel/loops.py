"""The entry points: a block of rollouts with fixed-step RK4, one rollout with RK45.

Both sample the controller at every interval start of the time grid (``grid``, from
:mod:`ballbot.simulation.grid`), hold its clipped torques over the interval's segments and stop a
run as :func:`ballbot.simulation.simulate` does (fell, diverged, failed). Their arguments are
the named layouts of :mod:`ballbot.fastsim.layouts`: ``grid`` (Grid), ``plant`` (Runs),
``dist`` (Disturbances), ``law`` (Law), ``out`` (Outcome), ``rec`` (Record) and ``hw``
(Hardware, or None: no run has sensors, wheel angles or a delay) and ``raw`` (Raw, or None:
no run has raw sensors and an estimator; with them ``hw`` is on too); ``dist`` is None too when
no run has a disturbance. Per-run data are read through the block's ``runs`` (run of each lane);
the law's rows are ``row0 + lane``.

Compile-time variants. numba compiles one version of a function per argument types and prunes
the branches that test an argument against None, so ``hw=None`` compiles none of the hardware
code, ``dist=None`` none of the disturbances' (forces, Jacobians, the stage-by-stage RK4 of a lone
rollout), and ``lane_scratch=None`` (a lone rollout, L = 1) none of the vectorised lanes' code:
the first call compiles only what it runs.
"""

import math

import numpy as np
from numba import njit

from ballbot.fastsim.kernel.common import (
    _JIT_ENTRY_NO_RC,
    _JIT_NO_RC,
    _cos_product,
    _tilt_bound,
    _unliteral,
)
from ballbot.fastsim.kernel.controller import (
    _controller_reset,
    _controller_sample,
    _record,
    _record_state,
    _unrecord,
)
from ballbot.fastsim.kernel.crossing import _crossing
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
    N_Y,
    OK,
    prepare_parameters,
    rhs_lanes,
    rhs_one,
    rk4_step_one,
)
from ballbot.fastsim.kernel.hardware import (
    H_AUG,
    _hw_apply,
    _hw_measure,
    _hw_record,
    _hw_record_wheels,
    _rk4_wheels,
    _wheel_block,
    _wheel_speeds,
)
from ballbot.fastsim.kernel.raw import _raw_hold, _raw_record, _raw_reset, _raw_sample
from ballbot.fastsim.kernel.rk4 import _lane_forces, _rk4_one
from ballbot.fastsim.kernel.rk45 import _rk45_segment
from ballbot.fastsim.layouts import Active, Rk45Work, StepContext


# --------------------------------------------------------------------------- fixed-step RK4
@njit(**_JIT_NO_RC, inline="always")  # inlined: numba would compile it once per literal code
def _stop_lane(L, j, code, t, status, t_end, alive, x):
    """Lane j of a block stops at time t with status ``code``; its entries of the lane-minor
    state are zeroed (the lane goes on computing zeros with the others: no branch per lane)."""
    status[j] = code
    t_end[j] = t
    alive[j] = False
    for i in range(N_X):
        x[i * L + j] = 0.0


@njit(**_JIT_NO_RC)
def _block_imu(raw, rec, dist, L, j, r, row, k, t, xj, T, p1, lane_dist, act, x1, t1, q1, wa,
               held, yin, xdot, reading, est):
    """IMU sample k of lane j (run r) of a block at time t: the lane's state ``xj``, its drive
    torque in the lane-minor ``T`` and its disturbances of the last segment (``lane_dist``,
    ``act``) give the derivative (:func:`_raw_sample`)."""
    for i in range(N_X):
        x1[i] = xj[i]
    for a in range(3):
        t1[a] = T[a * L + j]
    if dist is None:  # one type per variant: None, or an Active
        a_j = None
    else:
        a_j = Active(lane_dist[j], dist.n[r], act[j], dist.force[r], dist.height[r],
                     dist.torque[r])
    _raw_sample(raw, rec, r, row, k, t, x1, t1, p1, a_j, q1, wa, held, yin, xdot, reading, est)


@njit(**_JIT_ENTRY_NO_RC)
def run_block_rk4(runs, row0, i0, i1, lane_scratch, work, grid, plant, dist, law, out, rec,
                  hw, raw, falls):
    """Integrate one block of rollouts over intervals [i0, i1) of the time grid (RK4).

    ``lane_scratch``: None for a lone rollout (L = 1, run ``runs[0]``), else the
    ``W_ROWS * LANES`` scratch of ``rhs_lanes`` for a block of L = LANES lanes; ``work``: the
    block's work arrays for L lanes, zeros (a BlockWork, ``layouts.block_work``); ``falls``:
    the steps in which runs fell (a Falls, ``layouts.falls``), for :func:`finish_falls`, which
    the caller runs after the blocks if a run fell.
    """
    L = 1 if lane_scratch is None else LANES
    n_x = N_X
    n_u = plant.wheels.shape[2]
    # the work arrays come from the caller (layouts.block_work): no allocation compiled here
    x = work.x
    xn = work.xn
    xt = work.xt
    ks = work.ks
    p = work.p
    T = work.T
    Q = work.Q
    xs = work.xs
    u_ctl = work.u_ctl
    u_app = work.u_app
    alive = work.alive
    status = work.status
    t_end = work.t_end
    cmin = work.cmin
    tbound = work.tbound
    pxl = work.pxl
    umax = work.umax
    nsteps = work.nsteps
    nrows = work.nrows
    last_t = work.last_t
    act = work.act
    lane_dist = work.lane_dist
    x1 = work.x1
    q1 = work.q1
    t1 = work.t1
    jac = work.jac
    aug = work.aug
    if hw is not None:
        mem = work.mem
    if raw is not None:
        reading = work.raw.reading
        est = work.raw.est
        yin = work.raw.yin
        xdot = work.raw.xdot
        nimu = work.raw.nimu
    n_alive = 0
    for j in range(L):
        r = runs[j]
        last_t[j] = -np.inf
        if hw is not None:
            aug[j] = hw.flags[r, H_AUG] != 0
        prepare_parameters(plant.params[r], pxl[j])
        for i in range(N_PX):
            p[i * L + j] = pxl[j, i]
        for i in range(n_x):
            xs[j, i] = plant.x0[r, i]
            x[i * L + j] = plant.x0[r, i]
        cmin[j] = _cos_product(xs[j, I_PHI], xs[j, I_THETA])
        tbound[j] = _tilt_bound(cmin[j], plant.cos_fall[r])
        alive[j] = True
        n_alive += 1
        _controller_reset(law, row0 + j)
        if raw is not None:
            _raw_reset(raw, row0 + j)
        if cmin[j] - plant.cos_fall[r] < 0.0:
            # Already beyond the limit: the status says so to the loop, which stops the lane
            # after its first controller sample (at it0[i0] = 0, as simulate).
            status[j] = FELL
    for k in range(i0, i1):
        if n_alive == 0:
            break
        t_k = grid.it0[k]
        for j in range(L):
            if not alive[j]:
                continue
            r = runs[j]
            yv = xs[j, :N_Y]
            if raw is not None:  # the IMU samples before the new command acts
                _block_imu(raw, rec, dist, L, j, r, row0 + j, nimu[j], t_k, xs[j], T, pxl[j],
                           lane_dist, act, x1, t1, q1, mem.zw[j], u_app[j], yin, xdot,
                           reading[j], est[j])
                nimu[j] += 1
            if hw is not None and aug[j]:
                _hw_measure(j, r, row0 + j, xs[j], mem.zw[j], plant.params[r],
                            plant.wheels[r], hw, mem)
                if raw is not None:
                    for i in range(N_Y):
                        mem.meas[j, i] = est[j, i]
                yv = mem.meas[j]
            ok = _controller_sample(law, row0 + j, yv, grid.refs[k], u_ctl[j])
            # fallen at the start (set-up): this sample is its last, and with a non-finite
            # command it still ends FELL, with zero torque (as simulate)
            fell0 = status[j] == FELL
            if ok or fell0:
                for i in range(n_u):
                    u_app[j, i] = min(max(u_ctl[j, i], -plant.limit[r, i]), plant.limit[r, i]) \
                        if ok else 0.0
                if hw is not None and aug[j]:
                    _hw_apply(j, r, u_ctl[j], u_app[j], hw, mem)
            if ok and not fell0:  # the command acts over the interval
                if raw is not None:
                    _raw_hold(rec, r, nimu[j] - 1, u_app[j])
                for i in range(n_u):
                    umax[j] = max(umax[j], abs(u_app[j, i]))
                for a in range(3):
                    acc = 0.0
                    for i in range(n_u):
                        acc += plant.wheels[r, a, i] * u_app[j, i]
                    T[a * L + j] = acc
            if rec.on:
                _record(rec, r, nrows[j], t_k, xs[j], u_app[j], u_ctl[j], law, row0 + j)
                if hw is not None and aug[j]:
                    _hw_record(rec, r, nrows[j], j, mem.zw[j], mem.true_speeds[j], mem)
                if raw is not None:
                    _raw_record(rec, r, nrows[j], raw, row0 + j, reading[j], est[j])
            nrows[j] += 1
            last_t[j] = t_k
            if fell0 or not ok:
                _stop_lane(L, j, FELL if fell0 else FAILED, t_k, status, t_end, alive, x)
                n_alive -= 1
        for g in range(grid.iseg0[k], grid.iseg1[k]):
            if n_alive == 0:
                break
            s0 = grid.st0[g]
            if raw is not None and grid.ssample[g] and g != grid.iseg0[k]:
                # an IMU sample inside the period: the last segment's torques and disturbances
                for j in range(L):
                    if alive[j]:
                        r = runs[j]
                        _block_imu(raw, rec, dist, L, j, r, row0 + j, nimu[j], s0, xs[j], T,
                                   pxl[j], lane_dist, act, x1, t1, q1, mem.zw[j], u_app[j], yin,
                                   xdot, reading[j], est[j])
                        _raw_hold(rec, r, nimu[j], u_app[j])
                        nimu[j] += 1
            s1 = grid.st1[g]
            n_sub = grid.sn[g]
            mid = 0.5 * (s0 + s1)
            has_d = False
            if dist is not None:
                for j in range(L):
                    r = runs[j]
                    lane_dist[j] = False
                    for m in range(N_Q):
                        Q[m * L + j] = 0.0
                    for d in range(dist.n[r]):
                        act[j, d] = (alive[j] and (dist.start[r, d] <= mid)
                                     and (mid < dist.end[r, d]))
                        if act[j, d]:
                            lane_dist[j] = True
                            has_d = True
            h = (s1 - s0) / n_sub
            for s in range(n_sub):
                if n_alive == 0:
                    break
                t = s0 + s * h
                h_i = (s1 - t) if s == n_sub - 1 else h
                hh = 0.5 * h_i
                h6 = h_i / 6.0
                if lane_scratch is None and hw is None and (dist is None or not has_d):
                    # The four stages as one scheduled straight line: the mass matrix and
                    # factorisation of a stage overlap the stage before (fastsim/schedule.py).
                    rk4_step_one(x, T, Q, p, h_i, hh, h6, xn)
                else:
                    for st in range(4):  # the stages: k_st = f(x + c_st k_{st-1}), c = h/2, h/2, h
                        xin = x if st == 0 else xt
                        k_st = ks[st]
                        if dist is not None and has_d:
                            _lane_forces(L, xin, lane_dist, runs, plant.params, dist, act, x1, q1,
                                         Q)
                        if lane_scratch is None:
                            rhs_one(xin, T, Q, p, k_st)
                        else:
                            rhs_lanes(xin, T, Q, p, k_st, lane_scratch)
                        if hw is not None:  # after rhs_lanes: drive_lanes reads its sin, cos
                            _wheel_block(L, xin, p, aug, alive, runs, plant.params,
                                         plant.wheels, x1, jac, lane_scratch, mem.wk[st])
                        if st < 3:
                            c = h_i if st == 2 else hh
                            if lane_scratch is None:  # a fixed trip count: unrolled
                                for i in range(N_X):
                                    xt[i] = x[i] + c * k_st[i]
                            else:
                                for i in range(n_x * L):
                                    xt[i] = x[i] + c * k_st[i]
                    k1, k2, k3, k4 = ks[0], ks[1], ks[2], ks[3]
                    if lane_scratch is None:  # a fixed trip count: unrolled
                        for i in range(N_X):
                            xn[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                    else:
                        for i in range(n_x * L):
                            xn[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                if hw is not None:
                    for j in range(L):
                        if aug[j]:
                            for i in range(n_u):
                                mem.zwn[j, i] = mem.zw[j, i] + h6 * (
                                    mem.wk[0, j, i] + 2.0 * mem.wk[1, j, i]
                                    + 2.0 * mem.wk[2, j, i] + mem.wk[3, j, i])
                for j in range(L):
                    if not alive[j]:
                        continue
                    r = runs[j]
                    acc = 0.0
                    for i in range(n_x):
                        acc += xn[i * L + j]
                    finite = math.isfinite(acc)
                    if not finite:  # the sum may overflow: look at each entry
                        finite = True
                        for i in range(n_x):
                            if not math.isfinite(xn[i * L + j]):
                                finite = False
                    if hw is not None and aug[j]:  # the reference checks its augmented state
                        for i in range(n_u):
                            if not math.isfinite(mem.zwn[j, i]):
                                finite = False
                    if not finite:
                        _stop_lane(L, j, DIVERGED, t, status, t_end, alive, x)
                        n_alive -= 1
                        continue
                    # tilt <= |phi| + |theta| (triangle inequality on the sphere): below the
                    # bound the step can neither fall nor raise the peak tilt.
                    ap = abs(xn[I_PHI * L + j]) + abs(xn[I_THETA * L + j])
                    if ap >= tbound[j]:
                        cp = _cos_product(xn[I_PHI * L + j], xn[I_THETA * L + j])
                        if cp - plant.cos_fall[r] < 0.0:
                            # Fell inside the step. The lane ends, for now, at the step's end
                            # (as if the fall were there); the crossing inside the step is
                            # searched after the block, by finish_falls, from what ``falls``
                            # keeps of the step: the search is compiled only when a run falls.
                            falls.pending[r] = True
                            falls.t[r] = t
                            falls.h[r] = h_i
                            falls.last_t[r] = last_t[j]
                            falls.cmin[r] = cmin[j]
                            for i in range(n_x):
                                falls.x[r, i] = xs[j, i]
                                xs[j, i] = xn[i * L + j]
                            for a in range(3):
                                falls.T[r, a] = T[a * L + j]
                            if dist is not None:
                                falls.lane_dist[r] = lane_dist[j]
                                for d in range(act.shape[1]):
                                    falls.act[r, d] = act[j, d]
                            if hw is not None and aug[j]:
                                for i in range(n_u):
                                    falls.zw[r, i] = mem.zw[j, i]
                                    mem.zw[j, i] = mem.zwn[j, i]
                            cmin[j] = min(cmin[j], cp)
                            nsteps[j] += 1
                            _stop_lane(L, j, FELL, t + h_i, status, t_end, alive, x)
                            n_alive -= 1
                            continue
                        if cp < cmin[j]:
                            cmin[j] = cp
                            tbound[j] = _tilt_bound(cmin[j], plant.cos_fall[r])
                    for i in range(n_x):
                        v = xn[i * L + j]
                        xs[j, i] = v
                        x[i * L + j] = v
                    if hw is not None and aug[j]:
                        for i in range(n_u):
                            mem.zw[j, i] = mem.zwn[j, i]
                    nsteps[j] += 1
    t_final = grid.it1[i1 - 1]
    for j in range(L):
        r = runs[j]
        if alive[j]:
            status[j] = OK
            t_end[j] = t_final
        if t_end[j] > last_t[j]:
            if rec.on:
                _record(rec, r, nrows[j], t_end[j], xs[j], u_app[j], u_ctl[j], law, row0 + j)
                if hw is not None and aug[j]:
                    _wheel_speeds(xs[j], plant.params[r], plant.wheels[r], mem.true_speeds[j])
                    _hw_record(rec, r, nrows[j], j, mem.zw[j], mem.true_speeds[j], mem)
                if raw is not None:
                    _raw_record(rec, r, nrows[j], raw, row0 + j, reading[j], est[j])
            nrows[j] += 1
        if hw is not None and aug[j]:
            hw.n_samples[r] = mem.samples[j]
        if raw is not None:
            raw.n_imu[r] = nimu[j]
        out.status[r] = status[j]
        out.t_end[r] = t_end[j]
        for i in range(n_x):
            out.x_end[r, i] = xs[j, i]
        out.cos_min[r] = cmin[j]
        out.torque_max[r] = umax[j]
        out.n_steps[r] = nsteps[j]
        out.n_rows[r] = nrows[j]


@njit(**_JIT_ENTRY_NO_RC)
def finish_falls(falls, work, plant, dist, out, rec, hw):
    """Finish the runs that fell inside an RK4 step of :func:`run_block_rk4`: the crossing.

    The block stopped such a run at the end of its step. Here Brent's method finds where in the
    step the fall margin crosses zero (:func:`_crossing`, as the reference loop), and the run's
    end time and state, least cosine, last recorded row (time, state, wheel angles and speeds)
    become those at the crossing: what :func:`ballbot.simulation.simulate` gives. The
    crossing at the step's end changes nothing; one at the last controller sample drops the
    row the block added after it. ``work``: a BlockWork of one lane, for its scratch.
    """
    x1 = work.x1
    t1 = work.t1
    q1 = work.q1
    pxl = work.pxl[0]
    xs = work.xs[0]
    scratch = work.scratch
    for r in range(falls.pending.shape[0]):
        if not falls.pending[r]:
            continue
        h = falls.h[r]
        prepare_parameters(plant.params[r], pxl)
        for i in range(N_X):
            x1[i] = falls.x[r, i]
        for a in range(3):
            t1[a] = falls.T[r, a]
        for m in range(N_Q):
            q1[m] = 0.0
        if dist is None:  # one type per variant: None, or an Active
            a_r = None
        else:
            a_r = Active(falls.lane_dist[r], dist.n[r], falls.act[r], dist.force[r],
                         dist.height[r], dist.torque[r])
        sc = _crossing(0.0, h, StepContext(x1, t1, pxl, q1, a_r, plant.cos_fall[r], scratch),
                       None)
        if not sc < h:
            continue
        _rk4_one(x1, sc, t1, pxl, q1, a_r, scratch, xs)
        t_end = falls.t[r] + sc
        out.t_end[r] = t_end
        for i in range(N_X):
            out.x_end[r, i] = xs[i]
        out.cos_min[r] = min(falls.cmin[r], _cos_product(xs[I_PHI], xs[I_THETA]))
        row = out.n_rows[r] - 1
        if not t_end > falls.last_t[r]:
            _unrecord(rec, r, row)
            out.n_rows[r] = row
            continue
        _record_state(rec, r, row, t_end, xs)
        if hw is not None and hw.flags[r, H_AUG] != 0:
            zw = work.mem.zw[0]
            speeds = work.mem.true_speeds[0]
            for i in range(zw.shape[0]):
                zw[i] = falls.zw[r, i]
            _rk4_wheels(x1, sc, plant.params[r], plant.wheels[r], scratch, zw)
            _wheel_speeds(xs, plant.params[r], plant.wheels[r], speeds)
            _hw_record_wheels(rec, r, row, zw, speeds)


# --------------------------------------------------------------------------- RK45 (per run)
@njit(**_JIT_ENTRY_NO_RC)
def run_one_rk45(r, row, i0, i1, tol, arrays, grid, plant, dist, law, out, rec, hw, raw):
    """One rollout (run r, law row ``row``) with the error-controlled Dormand-Prince integrator
    (``tol``: an Rk45; ``arrays``: its work arrays, zeros, an Rk45Arrays for this run).

    With wheel angles (``hw``) they are the last entries of the integrated state y, as in the
    reference's augmented ODE.
    """
    n_x = N_X
    n_u = plant.wheels.shape[2]
    aug = False
    if hw is not None:
        aug = hw.flags[r, H_AUG] != 0
        mem = arrays.mem
    # the work arrays come from the caller (layouts.rk45_arrays): no allocation compiled here;
    # their length is the integrated state's, n_x plus the n_u wheel angles with them (aug)
    y2 = arrays.y2
    for i in range(n_x):
        y2[0, i] = plant.x0[r, i]
    y = y2[0]
    zw = y[n_x:]
    uc2 = arrays.uc2
    u_ctl = uc2[0]
    u_app = uc2[1]
    T1 = arrays.T1
    qbuf = arrays.qbuf
    work = Rk45Work(arrays.ks, arrays.ynew, arrays.tmp, arrays.rk, arrays.scratch)
    act = arrays.act
    px = arrays.px
    prepare_parameters(plant.params[r], px)
    if aug:
        for a in range(3):
            for i in range(n_u):
                px[N_PX + a * n_u + i] = plant.wheels[r, a, i]
    status = OK
    t_end = grid.it1[i1 - 1]
    cmin = _cos_product(y[I_PHI], y[I_THETA])
    cm = arrays.cm
    cm[0] = cmin
    umax = 0.0
    nsteps = 0
    # the row and the lane (0) as run-time ints: the callees' compiles are the RK4 loop's
    nrows = _unliteral(0)
    lane = _unliteral(0)
    last_t = -np.inf
    h_hint = -1.0
    stopped = False
    _controller_reset(law, row)
    if dist is None:  # the last segment's disturbances (none before the first)
        a_r = None
    else:
        none_yet = dist.n[r] < 0  # False, typed as the segments' flag (not a literal)
        a_r = Active(none_yet, dist.n[r], act, dist.force[r], dist.height[r], dist.torque[r])
    if raw is not None:
        _raw_reset(raw, row)
        reading = arrays.raw.reading[0]
        est = arrays.raw.est[0]
        yin = arrays.raw.yin
        xdot = arrays.raw.xdot
        x1 = arrays.raw.x1
        nimu = 0
    # already beyond the limit: the loop stops the run after its first controller sample (at
    # it0[i0] = 0, as simulate)
    fell0 = cmin - plant.cos_fall[r] < 0.0
    for k in range(i0, i1):
        if stopped:
            break
        t_k = grid.it0[k]
        yv = y2[0, :N_Y]
        if raw is not None:  # the IMU samples before the new command acts
            for i in range(n_x):
                x1[i] = y[i]
            _raw_sample(raw, rec, r, row, nimu, t_k, x1, T1, px, a_r, qbuf, zw, u_app, yin,
                        xdot, reading, est)
            nimu += 1
        if hw is not None and aug:
            _hw_measure(lane, r, row, y, zw, plant.params[r], plant.wheels[r], hw, mem)
            if raw is not None:
                for i in range(N_Y):
                    mem.meas[0, i] = est[i]
            yv = mem.meas[0]
        ok = _controller_sample(law, row, yv, grid.refs[k], u_ctl)
        # fallen at the start: this sample is its last, and with a non-finite command it still
        # ends FELL, with zero torque (as simulate)
        if ok or fell0:
            for i in range(n_u):
                u_app[i] = min(max(u_ctl[i], -plant.limit[r, i]), plant.limit[r, i]) \
                    if ok else 0.0
            if hw is not None and aug:
                _hw_apply(lane, r, u_ctl, u_app, hw, mem)
        if ok and not fell0:  # the command acts over the interval
            if raw is not None:
                _raw_hold(rec, r, nimu - 1, u_app)
            for i in range(n_u):
                umax = max(umax, abs(u_app[i]))
        if rec.on:
            _record(rec, r, nrows, t_k, y, u_app, u_ctl, law, row)
            if hw is not None and aug:
                _hw_record(rec, r, nrows, lane, zw, mem.true_speeds[0], mem)
            if raw is not None:
                _raw_record(rec, r, nrows, raw, row, reading, est)
        nrows += 1
        last_t = t_k
        if fell0 or not ok:
            status = FELL if fell0 else FAILED
            t_end = t_k
            break
        for a in range(3):
            acc = 0.0
            for i in range(n_u):
                acc += plant.wheels[r, a, i] * u_app[i]
            T1[a] = acc
        for g in range(grid.iseg0[k], grid.iseg1[k]):
            s0 = grid.st0[g]
            s1 = grid.st1[g]
            if raw is not None and grid.ssample[g] and g != grid.iseg0[k]:
                # an IMU sample inside the period: the last segment's torques and disturbances
                for i in range(n_x):
                    x1[i] = y[i]
                _raw_sample(raw, rec, r, row, nimu, s0, x1, T1, px, a_r, qbuf, zw, u_app, yin,
                            xdot, reading, est)
                _raw_hold(rec, r, nimu, u_app)
                nimu += 1
            mid = 0.5 * (s0 + s1)
            for m in range(N_Q):
                qbuf[m] = 0.0
            if dist is None:  # one type per variant: None, or an Active
                a_r = None
            else:
                has_d = False
                for d in range(dist.n[r]):
                    act[d] = (dist.start[r, d] <= mid) and (mid < dist.end[r, d])
                    has_d = has_d or act[d]
                a_r = Active(has_d, dist.n[r], act, dist.force[r], dist.height[r],
                             dist.torque[r])
            st, ts, h_hint, ns = _rk45_segment(s0, s1, y, h_hint, tol, T1, px, plant.cos_fall[r],
                                               a_r, qbuf, work, cm)
            nsteps += ns
            if st != OK:
                status = st
                t_end = ts
                stopped = True
                break
    cmin = cm[0]
    if status == FELL:
        cmin = min(cmin, _cos_product(y[I_PHI], y[I_THETA]))
    if t_end > last_t:
        if rec.on:
            _record(rec, r, nrows, t_end, y, u_app, u_ctl, law, row)
            if hw is not None and aug:
                _wheel_speeds(y, plant.params[r], plant.wheels[r], mem.true_speeds[0])
                _hw_record(rec, r, nrows, lane, zw, mem.true_speeds[0], mem)
            if raw is not None:
                _raw_record(rec, r, nrows, raw, row, reading, est)
        nrows += 1
    if hw is not None and aug:
        hw.n_samples[r] = mem.samples[0]
    if raw is not None:
        raw.n_imu[r] = nimu
    out.status[r] = status
    out.t_end[r] = t_end
    for i in range(n_x):
        out.x_end[r, i] = y[i]
    out.cos_min[r] = cmin
    out.torque_max[r] = umax
    out.n_steps[r] = nsteps
    out.n_rows[r] = nrows
