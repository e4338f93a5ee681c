"""Lotfiani's controller as hand-written kernel code: a stop-gap until its law is printed.

Not one of the kernel's parts (:data:`ballbot.fastsim.kernel.PARTS`): the generator adds it, with
the nominal model's functions (``nom_*``) and the ``LF_*`` indices, only to the kernel variant of
Lotfiani's controllers (:func:`ballbot.fastsim.compiled.lotfiani_kernel_law`), and binds the
loops' ``law_reset`` and ``law_step`` to :func:`lotfiani_reset` and :func:`lotfiani_step`. Its
records: parameters ``lf`` (:data:`ballbot.fastsim.lotfiani.FIELDS`) and ``lfp`` (the nominal
parameters, ``W^T`` and ``P``), work ``ws`` and ``u_cmd``, no state and no signals. To be
replaced by the law of ``ballbot.controllers.laws.lotfiani`` printed like the LTI law.
"""

import math

from numba import njit

from ballbot.fastsim.kernel.common import _JIT_ENTRY, _JIT_NO_RC
from ballbot.fastsim.kernel.generated import (
    I_PHI,
    I_PHID,
    I_THETA,
    I_THETAD,
    I_X,
    I_XD,
    I_Y,
    I_YD,
    LF_BALL_RADIUS,
    LF_BOUNDARY_LAYER,
    LF_ERROR_SCALE,
    LF_ETA,
    LF_K_P,
    LF_K_V,
    LF_LAMBDA,
    LF_LAW,
    LF_PEAKS,
    LF_RATE_SCALE,
    LF_TORQUE_LIMIT,
    N_P,
    nom_drive_jacobian,
    nom_forcing,
    nom_mass_matrix,
)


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


@njit(**_JIT_ENTRY, _nrt=False)  # tests call it from Python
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


@njit(**_JIT_NO_RC)
def lotfiani_reset(params, state, row):
    """The controller keeps no state."""


@njit(**_JIT_NO_RC)
def lotfiani_step(params, state, work, y, r, u, signals, row):
    """One sample of row ``row`` (lotfiani_update on the row's parameters and work)."""
    lotfiani_update(y, r, params.lf[row], params.lfp[row], work.ws[row], work.u_cmd[row], u)
