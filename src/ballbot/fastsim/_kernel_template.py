"""Template of the compiled closed loop; :mod:`ballbot.fastsim.compiled` fills in the model.

This file is never imported by the package. :func:`ballbot.fastsim.compiled.kernel_source`
reads it as text, replaces the block between the ``>>> model`` and ``<<< model`` markers with
the numba version of the 3D model's generated code (``rhs_one``, ``rhs_lanes``,
``prepare_parameters``, ``external_jacobians`` and the size constants), and writes the result to
the model cache directory, where numba caches the machine code next to it (``cache=True``).

Layout
------
A *block* is ``L`` rollouts integrated in lock-step on one time grid, ``L = 1`` or
``L = LANES``. Per-lane vectors are stored lane-minor: entry ``i`` of lane ``j`` is at
``a[i * L + j]``, so the model's arithmetic vectorises across lanes (``rhs_lanes``); the
transcendental functions (libm ``sin``, ``cos``, ``tanh``) are evaluated per lane in separate
loops, so every lane computes exactly what ``rhs_one`` computes for that rollout alone: a block
and ``L`` single runs give bitwise identical numbers.

Per-run data (shape ``(N, ...)``, indexed by run) are read through each block's ``runs`` table;
everything a block writes goes to its runs' rows of the output arrays.

Status codes: 0 ok, 1 fell, 2 diverged, 3 failed (the order of
:data:`ballbot.simulation.result.STATUSES`).
"""

import math

import numpy as np
from numba import njit

# >>> model: replaced by the generator (these stubs only document the interface).
N_Q = 5
N_X = 10
N_P = 24
N_PX = 24
N_Y = 10
LANES = 16
W_ROWS = 1
I_X, I_Y, I_PHI, I_THETA, I_PSI, I_XD, I_YD, I_PSID = 0, 1, 2, 3, 4, 5, 6, 9


@njit(cache=True, error_model="numpy", nogil=True)
def rhs_one(x, T, Q, p, dx):
    """dx = f(x, T, Q, p) for one rollout (all arrays contiguous float64)."""
    raise NotImplementedError


@njit(cache=True, error_model="numpy", nogil=True)
def rk4_step_one(x, T, Q, p, h, hh, h6, xn):
    """xn = one RK4 step of length h from x for one rollout, T and Q the same at all stages.

    hh = 0.5 * h and h6 = h / 6.0; the arithmetic of the four rhs_one calls and the
    combinations of run_block_rk4, printed as one scheduled straight line (bitwise the same).
    """
    raise NotImplementedError


@njit(cache=True, error_model="numpy", nogil=True)
def rhs_lanes(x, T, Q, p, dx, W):
    """The same for LANES rollouts, lane-minor; W is scratch of W_ROWS * LANES floats."""
    raise NotImplementedError


@njit(cache=True, error_model="numpy", nogil=True)
def prepare_parameters(p, px):
    """px = [p, the model's parameter-only subexpressions] (N_PX entries)."""
    raise NotImplementedError


@njit(cache=True, error_model="numpy", nogil=True)
def external_jacobians(x, p):
    """(J0, J1, Jw), each 3 x N_Q row-major, flattened into one tuple."""
    raise NotImplementedError


@njit(cache=True, error_model="numpy", nogil=True)
def drive_jacobian(x, p):
    """A = d omega_rel / d q_dot, 3 x N_Q row-major, as a tuple of floats (wheel speeds)."""
    raise NotImplementedError


# The controller the loops sample: 0 the discrete LTI system (controller_update), 1 Lotfiani's
# CTM / SMC (lotfiani_update). A compile-time constant, so that numba prunes the other branch
# and a kernel module compiles only its own controller (the LTI path is unchanged by the other).
CONTROLLER = 0
# With CONTROLLER = 1 only: the layout of the per-run rows lf (ballbot.fastsim.lotfiani.FIELDS)
# and the controller's internal (nominal) model, 5 DOF, evaluated with lfp = [p (N_P), W^T, P].
LF_LAW, LF_K_P, LF_K_V, LF_LAMBDA, LF_ETA, LF_BOUNDARY_LAYER, LF_ERROR_SCALE = range(7)
LF_RATE_SCALE, LF_BALL_RADIUS, LF_TORQUE_LIMIT, LF_PEAKS = range(7, 11)
I_PHID, I_THETAD = 7, 8


@njit(cache=True, error_model="numpy", nogil=True)
def nom_mass_matrix(x, p):
    """Lower triangle of the nominal model's M (5 x 5), row by row, as floats."""
    raise NotImplementedError


@njit(cache=True, error_model="numpy", nogil=True)
def nom_forcing(x, T, p):
    """The nominal model's F(x, T) (5), as floats."""
    raise NotImplementedError


@njit(cache=True, error_model="numpy", nogil=True)
def nom_drive_jacobian(x, p):
    """The nominal model's A = d omega_rel / d q_dot, 3 x 5 row-major, as floats."""
    raise NotImplementedError
# <<< model

OK, FELL, DIVERGED, FAILED = 0, 1, 2, 3
_EPS = 2.220446049250313e-16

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

_JIT = dict(cache=True, error_model="numpy", nogil=True)
# For leaf functions that only read and write the arrays they are given and allocate nothing:
# no reference counting. numba otherwise increments and decrements (atomically) the count of
# the array arguments on each call: ~40 atomic operations in controller_update, which took it
# from ~245 to ~410 ns per call (measured alone, with the caller's slices). Same arithmetic;
# an allocation in such a function fails at compile time.
_JIT_NO_RC = dict(_JIT, _nrt=False)


# --------------------------------------------------------------------------- small pieces
@njit(**_JIT)
def _wrap(a):
    """Angle in [-pi, pi), as ballbot.controllers.discrete.wrap_angle."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(**_JIT)
def _cos_product(phi, theta):
    """cos(tilt) = cos(phi) cos(theta)."""
    return math.cos(phi) * math.cos(theta)


@njit(**_JIT)
def _tilt_bound(cmin, cos_fall):
    """Below this |phi| + |theta| [rad] a state is neither fallen nor a new peak tilt.

    min(fall tilt, peak tilt so far) less 1e-9 rad, so that rounding of the cosines never
    decides otherwise than the exact test would.
    """
    peak = math.acos(min(1.0, max(-1.0, cmin)))
    fall = math.acos(cos_fall) if cos_fall >= -1.0 else np.inf
    bound = min(peak, fall) - 1e-9
    return bound if fall > 1e-6 else -1.0


@njit(**_JIT)
def _generalized_force(x1, p1, n_d, active, d_force, d_height, d_torque, q_out):
    """q_out = sum over active disturbances of J_P^T F + J_w^T tau (one rollout)."""
    any_active = False
    for m in range(N_Q):
        q_out[m] = 0.0
    for d in range(n_d):
        if active[d]:
            any_active = True
    if not any_active:
        return
    jac = external_jacobians(x1, p1)
    for d in range(n_d):
        if not active[d]:
            continue
        h = d_height[d]
        for m in range(N_Q):
            acc_f = 0.0
            acc_t = 0.0
            for i in range(3):
                acc_f += (jac[i * N_Q + m] + h * jac[3 * N_Q + i * N_Q + m]) * d_force[d, i]
                acc_t += jac[6 * N_Q + i * N_Q + m] * d_torque[d, i]
            q_out[m] += acc_f + acc_t


@njit(**_JIT_NO_RC)
def controller_update(first, y, r, xc, c_ad, c_b, c_c, c_d, c_u0, c_umax, c_aw, c_xc0, c_x0,
                      flags, pair, w, xh, dxc, u_cmd, u_ctl):
    """One sample of a linear controller with saturation and anti-windup.

    ``flags = [anti_windup, wrap_yaw, yaw_frame]``; ``pair[k] = (partner, role)`` of the
    controller states that form world-frame vectors (role 0: x, 1: y; partner -1: none). As
    ballbot.fastsim.linear_controller.LinearControllerRunner.step_vector: ``w = [y~; r~]``,
    ``xh`` = xc in the heading frame, ``u_cmd = u0 + C xh + D w``, ``u_ctl = clip(u_cmd)``,
    ``dxh = (A - I) xh + B w`` (zero where anti-windup holds), ``xc += H^T dxh``. On the first
    sample ``xc = xc0 + X0 y`` first. Returns False if u_cmd is not finite.
    """
    n_c = xc.shape[0]
    n_u = u_cmd.shape[0]
    n_y = y.shape[0]
    n_w = w.shape[0]
    if first:
        for k in range(n_c):
            acc = c_xc0[k]
            for i in range(n_y):
                acc += c_x0[k, i] * y[i]
            xc[k] = acc
    for i in range(n_y):
        w[i] = y[i]
    for i in range(6):
        w[n_y + i] = r[i]
    c = 1.0
    s = 0.0
    for k in range(n_c):
        xh[k] = xc[k]
    if flags[2]:
        c = math.cos(y[I_PSI])
        s = math.sin(y[I_PSI])
        for a, b in ((I_X, I_Y), (I_XD, I_YD), (n_y, n_y + 1), (n_y + 2, n_y + 3)):
            va = w[a]
            vb = w[b]
            w[a] = c * va + s * vb
            w[b] = -s * va + c * vb
        for k in range(n_c):
            q = pair[k, 0]
            if q >= 0:
                if pair[k, 1] == 0:
                    xh[k] = c * xc[k] + s * xc[q]
                else:
                    xh[k] = -s * xc[q] + c * xc[k]
    if flags[1]:
        w[I_PSI] = r[4] + _wrap(y[I_PSI] - r[4])
    finite = True
    any_clipped = False
    for i in range(n_u):
        acc = c_u0[i]
        for k in range(n_c):
            acc += c_c[i, k] * xh[k]
        for k in range(n_w):
            acc += c_d[i, k] * w[k]
        u_cmd[i] = acc
        if not math.isfinite(acc):
            finite = False
        m = c_umax[i]
        # a non-finite command stays non-finite (as numpy.clip leaves it): it is recorded so
        u_ctl[i] = min(max(acc, -m), m) if math.isfinite(acc) else acc
        if abs(acc) > m:
            any_clipped = True
    for k in range(n_c):
        acc = 0.0
        for m in range(n_c):
            acc += c_ad[k, m] * xh[m]
        for m in range(n_w):
            acc += c_b[k, m] * w[m]
        dxc[k] = acc
    if flags[0] and any_clipped:
        for k in range(n_c):
            hold = False
            for i in range(n_u):
                if abs(u_cmd[i]) > c_umax[i] and np.sign(u_cmd[i]) * (c_aw[i, k] * dxc[k]) > 0.0:
                    hold = True
            if hold:
                dxc[k] = 0.0
    for k in range(n_c):
        q = pair[k, 0]
        if flags[2] and q >= 0:
            if pair[k, 1] == 0:
                xc[k] += c * dxc[k] + (-s) * dxc[q]
            else:
                xc[k] += s * dxc[q] + c * dxc[k]
        else:
            xc[k] += dxc[k]
    return finite


# --------------------------------------------------------------------------- Lotfiani
@njit(**_JIT_NO_RC)
def _solve_small(a, b, n, m):
    """b[:n, :m] <- a[:n, :n]^-1 b[:n, :m]: Gaussian elimination with partial pivoting.

    ``a`` is overwritten. numpy.linalg.solve (LAPACK getrf/getrs) pivots the same way but may
    order its sums differently: the results agree to rounding, not bitwise. A zero pivot gives
    non-finite values (the loop then reports 'failed', where the reference raises).
    """
    for k in range(n):
        piv = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                piv = i
        if piv != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[piv, j]
                a[piv, j] = tmp
            for j in range(m):
                tmp = b[k, j]
                b[k, j] = b[piv, j]
                b[piv, j] = tmp
        for i in range(k + 1, n):
            f = a[i, k] / a[k, k]
            for j in range(k + 1, n):
                a[i, j] -= f * a[k, j]
            for j in range(m):
                b[i, j] -= f * b[k, j]
    for k in range(n - 1, -1, -1):
        for j in range(m):
            acc = b[k, j]
            for i in range(k + 1, n):
                acc -= a[k, i] * b[i, j]
            b[k, j] = acc / a[k, k]


@njit(**_JIT_NO_RC)
def _fuzzy(e, e_dot, lf):
    """ballbot.controllers.fuzzy.FuzzyPlanner.__call__ for one axis [rad].

    Memberships as _memberships_fast (``max(0, 1 - |u - k|)``, ``u = 2 (clip(z) + 1)``); rule
    (i, j) concludes peak i + j; ``(a T b) / (sum a sum b)`` with the sums in NumPy's order
    (a T first, then the product with b).
    """
    za = e / lf[LF_ERROR_SCALE]
    zb = e_dot / lf[LF_RATE_SCALE]
    ua = 2.0 * (min(max(za, -1.0), 1.0) + 1.0)
    ub = 2.0 * (min(max(zb, -1.0), 1.0) + 1.0)
    num = 0.0
    sa = 0.0
    sb = 0.0
    for i in range(5):
        sa += max(0.0, 1.0 - abs(ua - i))
    for j in range(5):
        bj = max(0.0, 1.0 - abs(ub - j))
        sb += bj
        c = 0.0
        for i in range(5):
            c += max(0.0, 1.0 - abs(ua - i)) * lf[LF_PEAKS + i + j]
        num += c * bj
    return num / (sa * sb)


@njit(**_JIT_NO_RC)
def lotfiani_update(y, r, lf, lfp, ws, u_cmd, u_ctl):
    """One sample of Lotfiani's controller: planner, CTM or SMC law, eq. (17), clip.

    As ballbot.controllers.lotfiani.LotfianiController.step (without a prescribed body
    reference): the sphere-angle errors ``[-(y_ref - y) / r, (x_ref - x) / r]`` and their rates
    feed the planner, whose output is the body-angle set point (``q_d_dot = q_d_ddot = 0``);
    the law gives v; partial_feedback_linearization on the nominal model (nom_*, parameters
    lfp) gives ``tau = B_a^-1 (M_bar v + H_bar)``; ``u_ctl`` is tau clipped to the controller's
    limit. ``ws`` is scratch of shape (8, 5, 5). Returns False if tau is not finite.
    """
    rad = lf[LF_BALL_RADIUS]
    qd0 = _fuzzy(-(r[1] - y[I_Y]) / rad, -(r[3] - y[I_YD]) / rad, lf)
    qd1 = _fuzzy((r[0] - y[I_X]) / rad, (r[2] - y[I_XD]) / rad, lf)
    q0 = y[I_PHI]
    q1 = y[I_THETA]
    w0 = y[I_PHID]
    w1 = y[I_THETAD]
    # Both laws term by term as LotfianiController.body_acceleration with q_d_dot = q_d_ddot
    # = 0 (the explicit zeros keep its order of operations, and so its signed zeros).
    if lf[LF_LAW] == 1.0:  # SMC, eq. (18)-(19): q~ = q - q_d, s = q~_dot + lambda q~
        lam = lf[LF_LAMBDA]
        eta = lf[LF_ETA]
        t0 = q0 - qd0
        t1 = q1 - qd1
        td0 = w0 - 0.0
        td1 = w1 - 0.0
        s0 = td0 + lam * t0
        s1 = td1 + lam * t1
        v0 = 0.0 - lam * td0 - eta * min(max(s0 / lf[LF_BOUNDARY_LAYER], -1.0), 1.0)
        v1 = 0.0 - lam * td1 - eta * min(max(s1 / lf[LF_BOUNDARY_LAYER], -1.0), 1.0)
    else:  # CTM, eq. (16)
        v0 = 0.0 + lf[LF_K_V] * (0.0 - w0) + lf[LF_K_P] * (qd0 - q0)
        v1 = 0.0 + lf[LF_K_V] * (0.0 - w1) + lf[LF_K_P] * (qd1 - q1)
    # The nominal model in q = [x, y, phi, theta, psi]: M, h = -F(x, 0), B = A^T W^T.
    mm = nom_mass_matrix(y, lfp)
    ff = nom_forcing(y, (0.0, 0.0, 0.0), lfp)
    aa = nom_drive_jacobian(y, lfp)
    m_full = ws[0]
    pm = ws[1]
    mp = ws[2]
    pmat = ws[3]
    vec = ws[4]    # rows: 0 h, 1 h', 2..3 B^T, 4 scratch
    bp = ws[5]     # B' (5 x 2)
    sa = ws[6]
    sb = ws[7]
    k = 0
    for i in range(5):
        for j in range(i + 1):
            m_full[i, j] = mm[k]
            m_full[j, i] = mm[k]
            k += 1
    for i in range(5):
        vec[0, i] = -ff[i]
        for c in range(2):
            acc = 0.0
            for a in range(3):
                acc += aa[a * 5 + i] * lfp[N_P + a * 2 + c]
            vec[2 + c, i] = acc
    # P: q = P q', q' = [phi, theta, psi, s_1, s_2] (partition_matrix, row-major after W^T)
    for i in range(5):
        for j in range(5):
            pmat[i, j] = lfp[N_P + 6 + i * 5 + j]
    # M' = (P^T M) P, h' = P^T h, B' = P^T B
    for i in range(5):
        for j in range(5):
            acc = 0.0
            for m in range(5):
                acc += pmat[m, i] * m_full[m, j]
            pm[i, j] = acc
    for i in range(5):
        for j in range(5):
            acc = 0.0
            for m in range(5):
                acc += pm[i, m] * pmat[m, j]
            mp[i, j] = acc
        acc = 0.0
        for m in range(5):
            acc += pmat[m, i] * vec[0, m]
        vec[1, i] = acc
        for c in range(2):
            acc = 0.0
            for m in range(5):
                acc += pmat[m, i] * vec[2 + c, m]
            bp[i, c] = acc
    # X = B'_u B'_a^-1: solve B'_a^T X^T = B'_u^T
    for i in range(2):
        for j in range(2):
            sa[i, j] = bp[3 + j, i]
        for j in range(3):
            sb[i, j] = bp[j, i]
    _solve_small(sa, sb, 2, 3)  # sb[:2, :3] = X^T
    # [M_c, h_u] and M_z of N M' (rows phi, theta, psi), then M_z^-1 [M_c, h_u] -> sb
    for i in range(3):
        x0_ = sb[0, i]
        x1_ = sb[1, i]
        for c in range(5):
            u = mp[i, c] - (x0_ * mp[3, c] + x1_ * mp[4, c])
            if c < 2:
                pm[i, c] = u        # M_c
            else:
                sa[i, c - 2] = u    # M_z
        pm[i, 2] = vec[1, i] - (x0_ * vec[1, 3] + x1_ * vec[1, 4])   # h_u
    for i in range(3):
        for c in range(3):
            sb[i, c] = pm[i, c]
    _solve_small(sa, sb, 3, 3)  # sb[:3, :2] = G, sb[:3, 2] = g
    # rhs = M_bar v + H_bar; tau = B'_a^-1 rhs
    for i in range(2):
        mb0 = mp[3 + i, 0] - (mp[3 + i, 2] * sb[0, 0] + mp[3 + i, 3] * sb[1, 0]
                              + mp[3 + i, 4] * sb[2, 0])
        mb1 = mp[3 + i, 1] - (mp[3 + i, 2] * sb[0, 1] + mp[3 + i, 3] * sb[1, 1]
                              + mp[3 + i, 4] * sb[2, 1])
        hb = vec[1, 3 + i] - (mp[3 + i, 2] * sb[0, 2] + mp[3 + i, 3] * sb[1, 2]
                              + mp[3 + i, 4] * sb[2, 2])
        vec[4, i] = (mb0 * v0 + mb1 * v1) + hb
    for i in range(2):
        for j in range(2):
            sa[i, j] = bp[3 + i, j]
        sb[i, 0] = vec[4, i]
    _solve_small(sa, sb, 2, 1)
    lim = lf[LF_TORQUE_LIMIT]
    finite = True
    for i in range(2):
        tau = sb[i, 0]
        u_cmd[i] = tau
        if math.isfinite(tau):
            u_ctl[i] = min(max(tau, -lim), lim)
        else:  # numpy.clip keeps a non-finite command: it is recorded so
            u_ctl[i] = tau
            finite = False
    return finite


@njit(**_JIT)
def _brentq(kind, a, b, xtol, rtol, maxiter, ctx_x, ctx_t, ctx_p, ctx_q, ctx_dist, ctx_rk,
            scratch):
    """Root of the fall margin on [a, b] (scipy's brentq, same iteration); see _margin_at."""
    xpre = a
    xcur = b
    xblk = 0.0
    fblk = 0.0
    spre = 0.0
    scur = 0.0
    fpre = _margin_at(kind, xpre, ctx_x, ctx_t, ctx_p, ctx_q, ctx_dist, ctx_rk, scratch)
    fcur = _margin_at(kind, xcur, ctx_x, ctx_t, ctx_p, ctx_q, ctx_dist, ctx_rk, scratch)
    if fpre == 0.0:
        return xpre
    if fcur == 0.0:
        return xcur
    if (fpre < 0.0) == (fcur < 0.0):
        return b
    for _ in range(maxiter):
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
        fcur = _margin_at(kind, xcur, ctx_x, ctx_t, ctx_p, ctx_q, ctx_dist, ctx_rk, scratch)
    return xcur


@njit(**_JIT)
def _crossing(kind, a, b, ctx_x, ctx_t, ctx_p, ctx_q, ctx_dist, ctx_rk, scratch):
    """As ballbot.simulation.loop._crossing: b if the root cannot be bracketed."""
    ga = _margin_at(kind, a, ctx_x, ctx_t, ctx_p, ctx_q, ctx_dist, ctx_rk, scratch)
    if not math.isfinite(ga) or ga < 0.0:
        return b
    if ga == 0.0:
        return a
    xtol = max(1e-13, 4.0 * _EPS * max(abs(a), abs(b)))
    return _brentq(kind, a, b, xtol, 4.0 * _EPS, 200, ctx_x, ctx_t, ctx_p, ctx_q, ctx_dist,
                   ctx_rk, scratch)


@njit(**_JIT)
def _margin_at(kind, s, ctx_x, ctx_t, ctx_p, ctx_q, ctx_dist, ctx_rk, scratch):
    """Fall margin cos(tilt) - cos(fall) at a point of the current step.

    kind 0: the RK4 step of length s from ctx_x; kind 1: the RK45 dense output at time s
    (ctx_rk holds [t_old, h, K (7 x n), y_old], n the length of the integrated state).
    """
    out = scratch[0]
    if kind == 0:
        _rk4_one(ctx_x, s, ctx_t, ctx_p, ctx_q, ctx_dist, scratch, out)
    else:
        _dense(ctx_rk, s, out)
    return _cos_product(out[I_PHI], out[I_THETA]) - ctx_dist[0][0]


@njit(**_JIT)
def _deriv_one(x1, T1, p1, dist, qbuf, dx):
    """State derivative of one rollout with its active disturbances.

    ``dist = (cos_fall (1,), has_active, n_d, active, force, height, torque)``; with no active
    disturbance ``qbuf`` must hold zeros.
    """
    if dist[1]:
        _generalized_force(x1, p1, dist[2], dist[3], dist[4], dist[5], dist[6], qbuf)
    rhs_one(x1, T1, qbuf, p1, dx)


@njit(**_JIT)
def _rk4_one(x, h, T1, p1, qbuf, dist, scratch, out):
    """One classical RK4 step of length h (the arithmetic of simulate._rk4_step)."""
    k1 = scratch[1]
    k2 = scratch[2]
    k3 = scratch[3]
    k4 = scratch[4]
    xt = scratch[5]
    _deriv_one(x, T1, p1, dist, qbuf, k1)
    hh = 0.5 * h
    for i in range(N_X):
        xt[i] = x[i] + hh * k1[i]
    _deriv_one(xt, T1, p1, dist, qbuf, k2)
    for i in range(N_X):
        xt[i] = x[i] + hh * k2[i]
    _deriv_one(xt, T1, p1, dist, qbuf, k3)
    for i in range(N_X):
        xt[i] = x[i] + h * k3[i]
    _deriv_one(xt, T1, p1, dist, qbuf, k4)
    h6 = h / 6.0
    for i in range(N_X):
        out[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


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


@njit(**_JIT)
def _lane_forces(L, x, lane_dist, runs, pr, d_n, act, d_force, d_height, d_torque, x1, q1, Q):
    """Q of the lanes with an active disturbance (the others keep zeros)."""
    for j in range(L):
        if lane_dist[j]:
            r = runs[j]
            for i in range(N_X):
                x1[i] = x[i * L + j]
            _generalized_force(x1, pr[r], d_n[r], act[j], d_force[r], d_height[r], d_torque[r],
                               q1)
            for m in range(N_Q):
                Q[m * L + j] = q1[m]


# --------------------------------------------------------------------------- sensors and delay
# The real-robot effects of ballbot.simulation.simulate (its _Hardware) that the compiled loop
# has: wheel angles integrated with the plant, the sensor model of ballbot.sensors.SensorSuite
# and the computation delay. ballbot.fastsim.sensors fills the per-run tables ``hw``:
#   hw = (h_int (N, 9), h_real (N, 9), h_J (N, 3, n_u), h_noise (N, S, 6), o_sig (N_rec, R,
#         N_Y + 4 n_u + 1), o_nsamp (N,))
# Columns of h_int: the run has hardware (wheel angles, signals), a sensor model, planar
# kinematics, exact wheel speeds, measurement delay, computation delay, IMU angle noise, IMU rate
# noise, a quantising encoder. Columns of h_real: IMU angle bias (3), rate bias (3), count q,
# sample period, ball radius.
H_AUG, H_SENS, H_PLANAR, H_EXACT, H_MDELAY, H_CDELAY, H_NA, H_NR, H_COUNTS = range(9)
R_ABIAS, R_RBIAS, R_Q, R_DT, R_RADIUS = 0, 3, 6, 7, 8


@njit(**_JIT_NO_RC)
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
def _hw_alloc(L, n_u, runs, h_int, hw_on):
    """Per-lane memory of the wheel angles, sensors and delays (empty unless hw_on).

    ``(zw, zwn, wk, angles, position, encoder, speeds, true speeds, measurement ring,
    measurement, command ring, clipped ring, limited, samples)``: wheel angles now and after the
    step, wheel speeds at the 4 RK4 stages, the estimator's last IMU angles, position estimate,
    encoder readings and wheel-speed estimates, the true wheel speeds at the last sample, the
    last d_m + 1 measurements, what the controller received, the last d_c + 1 commands and
    their clip flags, the limit flag of the held command, and samples taken.
    """
    dm = 0
    dc = 0
    if hw_on:
        for j in range(L):
            dm = max(dm, h_int[runs[j], H_MDELAY])
            dc = max(dc, h_int[runs[j], H_CDELAY])
    n = L if hw_on else 0
    return (np.zeros((n, n_u)), np.zeros((n, n_u)), np.zeros((4, n, n_u)), np.zeros((n, 3)),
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
    """Take a controller sample of lane j (run r): mem[9][j] is what the controller receives.

    As ballbot.sensors.SensorSuite.measure, in its order of operations: IMU angles and rates
    with bias and the pre-drawn noise of this sample, encoders ``floor(angle / q) q``, wheel
    speeds (backward difference, zero at the first sample, or exact), ball velocity through
    pinv(W), odometry by the midpoint rule, then the measurement delay. Without a sensor model
    the controller receives the true state. Also keeps the true wheel speeds (mem[7][j]).
    """
    h_int = hw[0]
    hr = hw[1][r]
    jm = hw[2][r]
    prev_ang = mem[3][j]
    pos = mem[4][j]
    enc = mem[5][j]
    spd = mem[6][j]
    wtrue = mem[7][j]
    ring = mem[8][j]
    meas = mem[9][j]
    nsamp = mem[13]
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
        noise = hw[3][r, k]
        ph = ph + noise[0]
        th = th + noise[1]
        ps = ps + noise[2]
    if h_int[r, H_NR]:
        noise = hw[3][r, k]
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
    _Hardware.apply; mem[12][j] is its clip flag (u != the controller's output)."""
    d = hw[0][r, H_CDELAY]
    ring = mem[10][j]
    clip = mem[11][j]
    k = mem[13][j] - 1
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
        mem[12][j] = clip[src]
    else:
        for i in range(u_app.shape[0]):
            u_app[i] = 0.0
        mem[12][j] = False


@njit(**_JIT_NO_RC)
def _hw_record(rec_off, r, row, j, wa, speeds, mem, o_sig):
    """Signals of a recorded row: what the controller received, wheel angles and speeds at the
    row, the encoder readings and wheel-speed estimates of the last sample, the limit flag."""
    q = rec_off[r]
    if q < 0 or row >= o_sig.shape[1]:
        return
    n_u = wa.shape[0]
    out = o_sig[q, row]
    for i in range(N_Y):
        out[i] = mem[9][j, i]
    for i in range(n_u):
        out[N_Y + i] = wa[i]
        out[N_Y + n_u + i] = speeds[i]
        out[N_Y + 2 * n_u + i] = mem[6][j, i]
        out[N_Y + 3 * n_u + i] = mem[5][j, i]
    out[N_Y + 4 * n_u] = 1.0 if mem[12][j] else 0.0


# --------------------------------------------------------------------------- fixed-step RK4
@njit(**_JIT)
def run_block_rk4(L, runs, i0, i1, it0, it1, iseg0, iseg1, st0, st1, sn, refs, rec_off,
                  x0s, pr, wt, lim, cos_fall,
                  c_ad, c_b, c_c, c_d, c_u0, c_umax, c_aw, c_xc0, c_x0, c_flags, c_pair,
                  lf, lfp,
                  d_n, d_start, d_end, d_force, d_height, d_torque,
                  o_status, o_tend, o_xend, o_cmin, o_umax, o_nsteps, o_nrows,
                  record, o_t, o_x, o_u, o_uc, hw_on, hw):
    """Integrate one block of L rollouts over intervals [i0, i1) of the time grid (RK4).

    ``hw_on``: some run has wheel angles, sensors or a delay (``hw``: see _hw_alloc); without
    it none of that work is done.
    """
    n_x = N_X
    n_u = wt.shape[2]
    n_c = c_ad.shape[1]
    n_w = c_d.shape[2]
    n_dmax = d_start.shape[1]
    x = np.zeros(n_x * L)
    xn = np.empty(n_x * L)
    xt = np.empty(n_x * L)
    k1 = np.empty(n_x * L)
    k2 = np.empty(n_x * L)
    k3 = np.empty(n_x * L)
    k4 = np.empty(n_x * L)
    p = np.empty(N_PX * L)
    T = np.zeros(3 * L)
    Q = np.zeros(N_Q * L)
    W = np.empty(W_ROWS * L)
    xs = np.empty((L, n_x))       # each lane's own state (kept when the lane stops)
    xc = np.zeros((L, max(n_c, 1)))
    u_ctl = np.zeros((L, n_u))
    u_app = np.zeros((L, n_u))
    u_cmd = np.zeros((L, n_u))
    wbuf = np.empty(n_w)
    dxc = np.empty(max(n_c, 1))
    xhb = np.empty(max(n_c, 1))
    if CONTROLLER == 1:  # lotfiani_update's scratch; none in the LTI variant, where a live
        ws = np.empty((8, 5, 5))  # array through the loop cost it 4 % (measured)
    alive = np.zeros(L, dtype=np.bool_)
    status = np.zeros(L, dtype=np.int64)
    t_end = np.zeros(L)
    cmin = np.ones(L)
    tbound = np.zeros(L)
    pxl = np.empty((L, N_PX))
    umax = np.zeros(L)
    nsteps = np.zeros(L, dtype=np.int64)
    nrows = np.zeros(L, dtype=np.int64)
    last_t = np.full(L, -np.inf)
    act = np.zeros((L, max(n_dmax, 1)), dtype=np.bool_)
    lane_dist = np.zeros(L, dtype=np.bool_)
    x1 = np.empty(n_x)
    q1 = np.empty(N_Q)
    t1 = np.empty(3)
    scratch = np.empty((6, n_x))
    mem = _hw_alloc(L, n_u, runs, hw[0], hw_on)
    zw = mem[0]
    zwn = mem[1]
    wk = mem[2]
    aug = np.zeros(L, dtype=np.bool_)
    n_alive = 0
    for j in range(L):
        r = runs[j]
        aug[j] = hw_on and hw[0][r, H_AUG] != 0
        prepare_parameters(pr[r], pxl[j])
        for i in range(N_PX):
            p[i * L + j] = pxl[j, i]
        for i in range(n_x):
            xs[j, i] = x0s[r, i]
            x[i * L + j] = x0s[r, i]
        cmin[j] = _cos_product(xs[j, I_PHI], xs[j, I_THETA])
        tbound[j] = _tilt_bound(cmin[j], cos_fall[r])
        alive[j] = True
        n_alive += 1
        if cmin[j] - cos_fall[r] < 0.0:
            # Already beyond the limit: one controller sample, then stop (as simulate).
            first = i1 > i0  # True, as a run-time bool: one compiled signature for both calls
            yv = xs[j, :N_Y]
            if aug[j]:
                _hw_measure(j, r, xs[j], zw[j], pr[r], wt[r], x0s, hw, mem)
                yv = mem[9][j]
            if CONTROLLER == 1:
                ok = lotfiani_update(yv, refs[i0], lf[r], lfp[r], ws, u_cmd[j], u_ctl[j])
            else:
                ok = controller_update(first, yv, refs[i0], xc[j, :n_c], c_ad[r], c_b[r],
                                       c_c[r], c_d[r], c_u0[r], c_umax[r], c_aw[r], c_xc0[r],
                                       c_x0[r], c_flags[r], c_pair[r], wbuf, xhb, dxc, u_cmd[j],
                                       u_ctl[j])
            for i in range(n_u):
                u_app[j, i] = min(max(u_ctl[j, i], -lim[r, i]), lim[r, i]) if ok else 0.0
            if aug[j]:
                _hw_apply(j, r, u_ctl[j], u_app[j], hw, mem)
            if record:
                _record(rec_off, r, nrows[j], 0.0, xs[j], u_app[j], u_ctl[j], o_t, o_x, o_u,
                        o_uc)
                if aug[j]:
                    _hw_record(rec_off, r, nrows[j], j, zw[j], mem[7][j], mem, hw[4])
            nrows[j] = 1
            last_t[j] = 0.0
            status[j] = FELL
            t_end[j] = 0.0
            alive[j] = False
            n_alive -= 1
            for i in range(n_x):
                x[i * L + j] = 0.0
    for k in range(i0, i1):
        if n_alive == 0:
            break
        t_k = it0[k]
        for j in range(L):
            if not alive[j]:
                continue
            r = runs[j]
            yv = xs[j, :N_Y]
            if aug[j]:
                _hw_measure(j, r, xs[j], zw[j], pr[r], wt[r], x0s, hw, mem)
                yv = mem[9][j]
            if CONTROLLER == 1:
                ok = lotfiani_update(yv, refs[k], lf[r], lfp[r], ws, u_cmd[j], u_ctl[j])
            else:
                ok = controller_update(k == i0, yv, refs[k], xc[j, :n_c], c_ad[r], c_b[r],
                                       c_c[r], c_d[r], c_u0[r], c_umax[r], c_aw[r], c_xc0[r],
                                       c_x0[r], c_flags[r], c_pair[r], wbuf, xhb, dxc, u_cmd[j],
                                       u_ctl[j])
            if not ok:
                if record:
                    _record(rec_off, r, nrows[j], t_k, xs[j], u_app[j], u_ctl[j], o_t, o_x, o_u,
                            o_uc)
                    if aug[j]:
                        _hw_record(rec_off, r, nrows[j], j, zw[j], mem[7][j], mem, hw[4])
                nrows[j] += 1
                last_t[j] = t_k
                status[j] = FAILED
                t_end[j] = t_k
                alive[j] = False
                n_alive -= 1
                for i in range(n_x):
                    x[i * L + j] = 0.0
                continue
            for i in range(n_u):
                u_app[j, i] = min(max(u_ctl[j, i], -lim[r, i]), lim[r, i])
            if aug[j]:
                _hw_apply(j, r, u_ctl[j], u_app[j], hw, mem)
            for i in range(n_u):
                umax[j] = max(umax[j], abs(u_app[j, i]))
            for a in range(3):
                acc = 0.0
                for i in range(n_u):
                    acc += wt[r, a, i] * u_app[j, i]
                T[a * L + j] = acc
            if record:
                _record(rec_off, r, nrows[j], t_k, xs[j], u_app[j], u_ctl[j], o_t, o_x, o_u,
                        o_uc)
                if aug[j]:
                    _hw_record(rec_off, r, nrows[j], j, zw[j], mem[7][j], mem, hw[4])
            nrows[j] += 1
            last_t[j] = t_k
        for g in range(iseg0[k], iseg1[k]):
            if n_alive == 0:
                break
            s0 = st0[g]
            s1 = st1[g]
            n_sub = sn[g]
            mid = 0.5 * (s0 + s1)
            has_d = False
            for j in range(L):
                r = runs[j]
                lane_dist[j] = False
                for m in range(N_Q):
                    Q[m * L + j] = 0.0
                for d in range(d_n[r]):
                    act[j, d] = alive[j] and (d_start[r, d] <= mid) and (mid < d_end[r, d])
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
                if L == 1 and not (has_d or hw_on):
                    # The four stages as one scheduled straight line: the mass matrix and
                    # factorisation of a stage overlap the stage before (compiled/schedule.py).
                    rk4_step_one(x, T, Q, p, h_i, hh, h6, xn)
                else:
                    if has_d:
                        _lane_forces(L, x, lane_dist, runs, pr, d_n, act, d_force, d_height,
                                     d_torque, x1, q1, Q)
                    if hw_on:
                        _wheel_lanes(L, x, aug, alive, runs, pr, wt, x1, wk[0])
                    if L == 1:
                        rhs_one(x, T, Q, p, k1)
                    else:
                        rhs_lanes(x, T, Q, p, k1, W)
                    if L == 1:  # a fixed trip count: unrolled
                        for i in range(N_X):
                            xt[i] = x[i] + hh * k1[i]
                    else:
                        for i in range(n_x * L):
                            xt[i] = x[i] + hh * k1[i]
                    if has_d:
                        _lane_forces(L, xt, lane_dist, runs, pr, d_n, act, d_force, d_height,
                                     d_torque, x1, q1, Q)
                    if hw_on:
                        _wheel_lanes(L, xt, aug, alive, runs, pr, wt, x1, wk[1])
                    if L == 1:
                        rhs_one(xt, T, Q, p, k2)
                    else:
                        rhs_lanes(xt, T, Q, p, k2, W)
                    if L == 1:  # a fixed trip count: unrolled
                        for i in range(N_X):
                            xt[i] = x[i] + hh * k2[i]
                    else:
                        for i in range(n_x * L):
                            xt[i] = x[i] + hh * k2[i]
                    if has_d:
                        _lane_forces(L, xt, lane_dist, runs, pr, d_n, act, d_force, d_height,
                                     d_torque, x1, q1, Q)
                    if hw_on:
                        _wheel_lanes(L, xt, aug, alive, runs, pr, wt, x1, wk[2])
                    if L == 1:
                        rhs_one(xt, T, Q, p, k3)
                    else:
                        rhs_lanes(xt, T, Q, p, k3, W)
                    if L == 1:  # a fixed trip count: unrolled
                        for i in range(N_X):
                            xt[i] = x[i] + h_i * k3[i]
                    else:
                        for i in range(n_x * L):
                            xt[i] = x[i] + h_i * k3[i]
                    if has_d:
                        _lane_forces(L, xt, lane_dist, runs, pr, d_n, act, d_force, d_height,
                                     d_torque, x1, q1, Q)
                    if hw_on:
                        _wheel_lanes(L, xt, aug, alive, runs, pr, wt, x1, wk[3])
                    if L == 1:
                        rhs_one(xt, T, Q, p, k4)
                    else:
                        rhs_lanes(xt, T, Q, p, k4, W)
                    if L == 1:  # a fixed trip count: unrolled
                        for i in range(N_X):
                            xn[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                    else:
                        for i in range(n_x * L):
                            xn[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                if hw_on:
                    for j in range(L):
                        if aug[j]:
                            for i in range(n_u):
                                zwn[j, i] = zw[j, i] + h6 * (wk[0, j, i] + 2.0 * wk[1, j, i]
                                                             + 2.0 * wk[2, j, i] + wk[3, j, i])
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
                    if hw_on and aug[j]:  # the reference checks its augmented state
                        for i in range(n_u):
                            if not math.isfinite(zwn[j, i]):
                                finite = False
                    if not finite:
                        status[j] = DIVERGED
                        t_end[j] = t
                        alive[j] = False
                        n_alive -= 1
                        for i in range(n_x):
                            x[i * L + j] = 0.0
                        continue
                    # tilt <= |phi| + |theta| (triangle inequality on the sphere): below the
                    # bound the step can neither fall nor raise the peak tilt.
                    ap = abs(xn[I_PHI * L + j]) + abs(xn[I_THETA * L + j])
                    if ap >= tbound[j]:
                        cp = _cos_product(xn[I_PHI * L + j], xn[I_THETA * L + j])
                        if cp - cos_fall[r] < 0.0:
                            for i in range(n_x):
                                x1[i] = xs[j, i]
                            for a in range(3):
                                t1[a] = T[a * L + j]
                            for m in range(N_Q):
                                q1[m] = 0.0
                            dist = (cos_fall[r:r + 1], lane_dist[j], d_n[r], act[j], d_force[r],
                                    d_height[r], d_torque[r])
                            sc = _crossing(0, 0.0, h_i, x1, t1, pxl[j], q1, dist, x1, scratch)
                            if sc < h_i:
                                _rk4_one(x1, sc, t1, pxl[j], q1, dist, scratch, xs[j])
                                if aug[j]:
                                    _rk4_wheels(x1, sc, pr[r], wt[r], scratch, zw[j])
                            else:
                                for i in range(n_x):
                                    xs[j, i] = xn[i * L + j]
                                if aug[j]:
                                    for i in range(n_u):
                                        zw[j, i] = zwn[j, i]
                            cmin[j] = min(cmin[j], _cos_product(xs[j, I_PHI], xs[j, I_THETA]))
                            nsteps[j] += 1
                            status[j] = FELL
                            t_end[j] = t + sc
                            alive[j] = False
                            n_alive -= 1
                            for i in range(n_x):
                                x[i * L + j] = 0.0
                            continue
                        if cp < cmin[j]:
                            cmin[j] = cp
                            tbound[j] = _tilt_bound(cmin[j], cos_fall[r])
                    for i in range(n_x):
                        v = xn[i * L + j]
                        xs[j, i] = v
                        x[i * L + j] = v
                    if hw_on and aug[j]:
                        for i in range(n_u):
                            zw[j, i] = zwn[j, i]
                    nsteps[j] += 1
    t_final = it1[i1 - 1]
    for j in range(L):
        r = runs[j]
        if alive[j]:
            status[j] = OK
            t_end[j] = t_final
        if t_end[j] > last_t[j]:
            if record:
                _record(rec_off, r, nrows[j], t_end[j], xs[j], u_app[j], u_ctl[j], o_t, o_x,
                        o_u, o_uc)
                if aug[j]:
                    _wheel_speeds(xs[j], pr[r], wt[r], mem[7][j])
                    _hw_record(rec_off, r, nrows[j], j, zw[j], mem[7][j], mem, hw[4])
            nrows[j] += 1
        if aug[j]:
            hw[5][r] = mem[13][j]
        o_status[r] = status[j]
        o_tend[r] = t_end[j]
        for i in range(n_x):
            o_xend[r, i] = xs[j, i]
        o_cmin[r] = cmin[j]
        o_umax[r] = umax[j]
        o_nsteps[r] = nsteps[j]
        o_nrows[r] = nrows[j]


@njit(**_JIT_NO_RC)
def _record(rec_off, r, row, t, x1, u1, uc1, o_t, o_x, o_u, o_uc):
    """Write one recorded row of run r (o_* are (N_rec, R, .) with run r at rec_off[r])."""
    q = rec_off[r]
    if q < 0 or row >= o_t.shape[1]:
        return
    o_t[q, row] = t
    for i in range(o_x.shape[2]):
        o_x[q, row, i] = x1[i]
    for i in range(o_u.shape[2]):
        o_u[q, row, i] = u1[i]
        o_uc[q, row, i] = uc1[i]


# --------------------------------------------------------------------------- RK45 (per run)
@njit(**_JIT)
def _rms(v, n):
    acc = 0.0
    for i in range(n):
        acc += v[i] * v[i]
    return math.sqrt(acc) / math.sqrt(float(n))


@njit(**_JIT)
def _deriv_checked(x1, T1, p1, dist, qbuf, dx):
    """Derivative; False if it is not finite (the reference raises and reports 'diverged').

    With a longer dx the state is augmented by the wheel angles: their derivative is the wheel
    speeds (simulate's _Hardware.rhs), with W^T stored after the parameters (p1[N_PX:]; not
    in ``dist``: a larger tuple passed at every evaluation slowed the plain path by 5 %).
    """
    _deriv_one(x1, T1, p1, dist, qbuf, dx)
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
def _initial_step(t0, y0, t_bound, max_step, f0, rtol, atol, T1, p1, dist, qbuf, y1, f1,
                  tmp):
    """scipy.integrate._ivp.common.select_initial_step (order 4). Returns (h, ok)."""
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
    if not _deriv_checked(y1, T1, p1, dist, qbuf, f1):
        return h0, False
    for i in range(n):
        tmp[i] = (f1[i] - f0[i]) / (atol + abs(y0[i]) * rtol)
    d2 = _rms(tmp, n) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 5.0)
    return min(100.0 * h0, h1, interval, max_step), True


@njit(**_JIT)
def _rk45_segment(t0, t1, y, h_hint, rtol, atol, max_step, T1, p1, dist, qbuf, ks, ynew, tmp,
                  rk, scratch, cm):
    """Integrate [t0, t1] from y (updated in place) as scipy's RK45 restarted at t0.

    Returns (status, t_stop, h_next, n_steps): status OK, FELL (y at the crossing), DIVERGED
    or FAILED (y the last finite state at t_stop). ``cm[0]``: least cos(tilt) of the steps.
    y may be augmented by the wheel angles (longer than N_X): the error norm then covers them,
    as in the reference's augmented ODE. The stage states are formed for the first N_X entries
    only: no derivative depends on the wheel angles.
    """
    n = y.shape[0]
    f = ks[7]
    if not _deriv_checked(y, T1, p1, dist, qbuf, f):
        return DIVERGED, t0, h_hint, 0
    if h_hint > 0.0:
        h_abs = min(h_hint, t1 - t0)
    else:
        h_abs, ok = _initial_step(t0, y, t1, max_step, f, rtol, atol, T1, p1, dist, qbuf,
                                  ynew, ks[0], tmp)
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
            if not _deriv_checked(tmp, T1, p1, dist, qbuf, ks[1]):
                return DIVERGED, t, h_abs, n_steps
            for i in range(N_X):
                tmp[i] = y[i] + (k0[i] * _A31 + ks[1][i] * _A32) * h
            if not _deriv_checked(tmp, T1, p1, dist, qbuf, ks[2]):
                return DIVERGED, t, h_abs, n_steps
            for i in range(N_X):
                tmp[i] = y[i] + (k0[i] * _A41 + ks[1][i] * _A42 + ks[2][i] * _A43) * h
            if not _deriv_checked(tmp, T1, p1, dist, qbuf, ks[3]):
                return DIVERGED, t, h_abs, n_steps
            for i in range(N_X):
                tmp[i] = y[i] + (k0[i] * _A51 + ks[1][i] * _A52 + ks[2][i] * _A53
                                 + ks[3][i] * _A54) * h
            if not _deriv_checked(tmp, T1, p1, dist, qbuf, ks[4]):
                return DIVERGED, t, h_abs, n_steps
            for i in range(N_X):
                tmp[i] = y[i] + (k0[i] * _A61 + ks[1][i] * _A62 + ks[2][i] * _A63
                                 + ks[3][i] * _A64 + ks[4][i] * _A65) * h
            if not _deriv_checked(tmp, T1, p1, dist, qbuf, ks[5]):
                return DIVERGED, t, h_abs, n_steps
            for i in range(n):
                ynew[i] = y[i] + h * (k0[i] * _B1 + ks[2][i] * _B3 + ks[3][i] * _B4
                                      + ks[4][i] * _B5 + ks[5][i] * _B6)
            if not _deriv_checked(ynew, T1, p1, dist, qbuf, ks[6]):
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
        if cp - dist[0][0] < 0.0:
            rk[0] = t
            rk[1] = h
            for s in range(7):
                for i in range(n):
                    rk[2 + s * n + i] = ks[s][i]
            for i in range(n):
                rk[2 + 7 * n + i] = y[i]
            tf = _crossing(1, t, t_new, y, T1, p1, qbuf, dist, rk, scratch)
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


@njit(**_JIT)
def run_one_rk45(r, i0, i1, it0, it1, iseg0, iseg1, st0, st1, refs, rec_off, rtol, atol,
                 max_step, x0s, pr, wt, lim, cos_fall,
                 c_ad, c_b, c_c, c_d, c_u0, c_umax, c_aw, c_xc0, c_x0, c_flags, c_pair,
                 lf, lfp,
                 d_n, d_start, d_end, d_force, d_height, d_torque,
                 o_status, o_tend, o_xend, o_cmin, o_umax, o_nsteps, o_nrows,
                 record, o_t, o_x, o_u, o_uc, hw_on, hw):
    """One rollout with the error-controlled Dormand-Prince integrator.

    With wheel angles (``hw``, see run_block_rk4) they are the last entries of the integrated
    state y, as in the reference's augmented ODE.
    """
    n_x = N_X
    n_u = wt.shape[2]
    n_c = c_ad.shape[1]
    n_w = c_d.shape[2]
    aug = hw_on and hw[0][r, H_AUG] != 0
    n_z = n_x + n_u if aug else n_x
    mem = _hw_alloc(1, n_u, np.full(1, r), hw[0], aug)
    y2 = np.zeros((1, n_z))
    for i in range(n_x):
        y2[0, i] = x0s[r, i]
    y = y2[0]
    zw = y[n_x:]
    xc2 = np.zeros((1, max(n_c, 1)))
    uc2 = np.zeros((3, n_u))
    u_ctl = uc2[0]
    u_app = uc2[1]
    u_cmd = uc2[2]
    wbuf = np.empty(n_w)
    dxc = np.empty(max(n_c, 1))
    xhb = np.empty(max(n_c, 1))
    if CONTROLLER == 1:  # lotfiani_update's scratch; none in the LTI variant, where a live
        ws = np.empty((8, 5, 5))  # array through the loop cost it 4 % (measured)
    T1 = np.zeros(3)
    qbuf = np.zeros(N_Q)
    ks = np.empty((8, n_z))
    ynew = np.empty(n_z)
    tmp = np.empty(n_z)
    rk = np.empty(2 + 8 * n_z)
    scratch = np.empty((6, n_z))
    act = np.zeros(max(d_start.shape[1], 1), dtype=np.bool_)
    px = np.empty(N_PX + (3 * n_u if aug else 0))
    prepare_parameters(pr[r], px)
    if aug:
        for a in range(3):
            for i in range(n_u):
                px[N_PX + a * n_u + i] = wt[r, a, i]
    status = OK
    t_end = it1[i1 - 1]
    cmin = _cos_product(y[I_PHI], y[I_THETA])
    cm = np.array([cmin])
    umax = 0.0
    nsteps = 0
    nrows = 0
    last_t = -np.inf
    h_hint = -1.0
    stopped = False
    if cmin - cos_fall[r] < 0.0:
        first = i1 > i0  # True, as a run-time bool: one compiled signature for both calls
        yv = y2[0, :N_Y]
        if aug:
            _hw_measure(0, r, y, zw, pr[r], wt[r], x0s, hw, mem)
            yv = mem[9][0]
        if CONTROLLER == 1:
            ok = lotfiani_update(yv, refs[i0], lf[r], lfp[r], ws, u_cmd, u_ctl)
        else:
            ok = controller_update(first, yv, refs[i0], xc2[0, :n_c], c_ad[r], c_b[r],
                                   c_c[r], c_d[r],
                                   c_u0[r], c_umax[r], c_aw[r], c_xc0[r], c_x0[r], c_flags[r],
                                   c_pair[r], wbuf, xhb, dxc, u_cmd, u_ctl)
        for i in range(n_u):
            u_app[i] = min(max(u_ctl[i], -lim[r, i]), lim[r, i]) if ok else 0.0
        if aug:
            _hw_apply(0, r, u_ctl, u_app, hw, mem)
        if record:
            _record(rec_off, r, 0, 0.0, y, u_app, u_ctl, o_t, o_x, o_u, o_uc)
            if aug:
                _hw_record(rec_off, r, 0, 0, zw, mem[7][0], mem, hw[4])
        nrows = 1
        last_t = 0.0
        status = FELL
        t_end = 0.0
        stopped = True
    for k in range(i0, i1):
        if stopped:
            break
        t_k = it0[k]
        yv = y2[0, :N_Y]
        if aug:
            _hw_measure(0, r, y, zw, pr[r], wt[r], x0s, hw, mem)
            yv = mem[9][0]
        if CONTROLLER == 1:
            ok = lotfiani_update(yv, refs[k], lf[r], lfp[r], ws, u_cmd, u_ctl)
        else:
            ok = controller_update(k == i0, yv, refs[k], xc2[0, :n_c], c_ad[r], c_b[r],
                                   c_c[r], c_d[r],
                                   c_u0[r], c_umax[r], c_aw[r], c_xc0[r], c_x0[r], c_flags[r],
                                   c_pair[r], wbuf, xhb, dxc, u_cmd, u_ctl)
        if not ok:
            if record:
                _record(rec_off, r, nrows, t_k, y, u_app, u_ctl, o_t, o_x, o_u, o_uc)
                if aug:
                    _hw_record(rec_off, r, nrows, 0, zw, mem[7][0], mem, hw[4])
            nrows += 1
            last_t = t_k
            status = FAILED
            t_end = t_k
            break
        for i in range(n_u):
            u_app[i] = min(max(u_ctl[i], -lim[r, i]), lim[r, i])
        if aug:
            _hw_apply(0, r, u_ctl, u_app, hw, mem)
        for i in range(n_u):
            umax = max(umax, abs(u_app[i]))
        if record:
            _record(rec_off, r, nrows, t_k, y, u_app, u_ctl, o_t, o_x, o_u, o_uc)
            if aug:
                _hw_record(rec_off, r, nrows, 0, zw, mem[7][0], mem, hw[4])
        nrows += 1
        last_t = t_k
        for a in range(3):
            acc = 0.0
            for i in range(n_u):
                acc += wt[r, a, i] * u_app[i]
            T1[a] = acc
        for g in range(iseg0[k], iseg1[k]):
            s0 = st0[g]
            s1 = st1[g]
            mid = 0.5 * (s0 + s1)
            has_d = False
            for d in range(d_n[r]):
                act[d] = (d_start[r, d] <= mid) and (mid < d_end[r, d])
                has_d = has_d or act[d]
            for m in range(N_Q):
                qbuf[m] = 0.0
            dist = (cos_fall[r:r + 1], has_d, d_n[r], act, d_force[r], d_height[r],
                    d_torque[r])
            st, ts, h_hint, ns = _rk45_segment(s0, s1, y, h_hint, rtol, atol, max_step, T1,
                                               px, dist, qbuf, ks, ynew, tmp, rk, scratch, cm)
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
        if record:
            _record(rec_off, r, nrows, t_end, y, u_app, u_ctl, o_t, o_x, o_u, o_uc)
            if aug:
                _wheel_speeds(y, pr[r], wt[r], mem[7][0])
                _hw_record(rec_off, r, nrows, 0, zw, mem[7][0], mem, hw[4])
        nrows += 1
    if aug:
        hw[5][r] = mem[13][0]
    o_status[r] = status
    o_tend[r] = t_end
    for i in range(n_x):
        o_xend[r, i] = y[i]
    o_cmin[r] = cmin
    o_umax[r] = umax
    o_nsteps[r] = nsteps
    o_nrows[r] = nrows
