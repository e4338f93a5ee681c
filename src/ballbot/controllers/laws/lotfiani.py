"""Lotfiani et al.'s CTM and SMC body-angle laws behind the fuzzy planner (law subset).

The derivation, the coordinates and the choices the paper leaves open are in
:mod:`ballbot.controllers.lotfiani` (which also sizes the records and fills the parameters) and
``docs/controller-lotfiani.md``. Per sample, with no state kept between samples:

1. the sphere-angle errors ``e = [-(y_ref - y) / r, (x_ref - x) / r]`` and their rates from
   the reference's position and velocity;
2. per axis, the fuzzy planner (:func:`ballbot.controllers.laws.fuzzy.plan`) turns them into
   the body-angle set point ``q_d = [phi_d, theta_d]`` (``q_d_dot = q_d_ddot = 0``); a reference
   with six more entries (``[phi_d, theta_d]`` and their first and second derivatives) is a
   prescribed body trajectory, used instead of the planner;
3. the body-angle acceleration ``v``: CTM (``law`` 0), eq. (16),
   ``v = q_d_ddot + k_v (q_d_dot - q_dot) + k_p (q_d - q)``, or SMC (``law`` 1), eq. (18)-(19),
   ``s = q~_dot + lambda q~``, ``v = q_d_ddot - lambda q~_dot - eta sat(s / phi_b)``;
4. eq. (17) on the nominal model ``M q_ddot + h = B tau`` in ``q' = P^-1 q``
   (:func:`partial_linearization`): ``tau = B'_a^-1 (M_bar v + H_bar)``;
5. the torques clipped to ``+-torque_limit``.

The nominal model's mass matrix, forcing and drive Jacobian are the generated functions of the
nominal robot's 3D model (declared here, supplied by the definition: :mod:`ballbot.law.
externals`); the three small systems are solved by :func:`solve_small`.
"""

from __future__ import annotations

import math

from ballbot.controllers.laws.common import clip
from ballbot.controllers.laws.fuzzy import plan
from ballbot.law.externals import extern
from ballbot.law.types import Command, Measurement, Params, Reference, Signals, State, Work
from ballbot.models.states import IX

nom_mass_matrix = extern(
    "nom_mass_matrix", "lower triangle of the nominal model's M (5 x 5), row by row")
nom_forcing = extern("nom_forcing", "the nominal model's F(x, T) (5): M q_ddot = F")
nom_drive_jacobian = extern(
    "nom_drive_jacobian", "the nominal model's A = d omega_rel / d q_dot (3 x 5, row-major)")

SMC = 1
"""``p.law`` of the sliding-mode law (0: computed torque)."""
N_R = 6
"""Entries of the package's reference vector; six more are a prescribed body trajectory."""
N_Q = 5
"""Coordinates q = [x, y, phi, theta, psi]; q' = [phi, theta, psi, s_1, s_2]."""
N_UN = 3
"""Unactuated rows of q' (phi, theta, psi); the last two (s_1, s_2) are actuated."""
N_A = 2
"""Actuated rows, motor torques and controlled body angles."""
N_T = 3
"""Entries of the drive torque on the ball (body axes)."""
I_X = IX["x"]
I_Y = IX["y"]
I_XD = IX["x_dot"]
I_YD = IX["y_dot"]
I_PHI = IX["phi"]
I_THETA = IX["theta"]
I_PHID = IX["phi_dot"]
I_THETAD = IX["theta_dot"]


def reset(p: Params, s: State) -> None:
    """The law keeps no state: nothing to reset."""


def body_acceleration(p: Params, q: float, q_dot: float, q_d: float, q_d_dot: float,
                      q_d_ddot: float) -> tuple[float, float]:
    """(v [rad/s^2], s [rad/s]) of one body angle: SMC eq. (18)-(19) or CTM eq. (16).

    ``s`` is the sliding variable ``q~_dot + lambda q~`` (SMC) or nan (CTM).
    """
    if p.law == SMC:
        qt = q - q_d
        qt_dot = q_dot - q_d_dot
        s = qt_dot + p.lam * qt
        return q_d_ddot - p.lam * qt_dot - p.eta * clip(s / p.boundary_layer, -1.0, 1.0), s
    return q_d_ddot + p.k_v * (q_d_dot - q_dot) + p.k_p * (q_d - q), math.nan


def solve_small(w: Work, n: int, m: int) -> None:
    """``w.sb[:n, :m] <- w.sa[:n, :n]^-1 w.sb[:n, :m]``: Gaussian elimination, partial pivoting.

    ``w.sa`` is overwritten. A zero pivot gives non-finite values.
    """
    for k in range(n):
        piv = k
        big = abs(w.sa[k, k])
        for i in range(k + 1, n):
            if abs(w.sa[i, k]) > big:
                big = abs(w.sa[i, k])
                piv = i
        if piv != k:
            for j in range(n):
                t = w.sa[k, j]
                w.sa[k, j] = w.sa[piv, j]
                w.sa[piv, j] = t
            for j in range(m):
                t = w.sb[k, j]
                w.sb[k, j] = w.sb[piv, j]
                w.sb[piv, j] = t
        for i in range(k + 1, n):
            f = w.sa[i, k] / w.sa[k, k]
            for j in range(k + 1, n):
                w.sa[i, j] -= f * w.sa[k, j]
            for j in range(m):
                w.sb[i, j] -= f * w.sb[k, j]
    for k in range(n - 1, -1, -1):
        for j in range(m):
            acc = w.sb[k, j]
            for i in range(k + 1, n):
                acc -= w.sa[k, i] * w.sb[i, j]
            w.sb[k, j] = acc / w.sa[k, k]


def nominal_model(p: Params, w: Work, y: Measurement) -> None:
    """The nominal model at ``y`` in q: ``w.m`` = M, ``w.h`` = h = -F(x, 0), ``w.b`` = A^T W^T."""
    mm = nom_mass_matrix(y, p.model)
    for i in range(N_T):
        w.t_zero[i] = 0.0
    ff = nom_forcing(y, w.t_zero, p.model)
    aa = nom_drive_jacobian(y, p.model)
    k = 0
    for i in range(N_Q):
        for j in range(i + 1):
            w.m[i, j] = mm[k]
            w.m[j, i] = mm[k]
            k += 1
    for i in range(N_Q):
        w.h[i] = -ff[i]
        for c in range(N_A):
            acc = 0.0
            for a in range(N_T):
                acc += aa[a * N_Q + i] * p.Wt[a, c]
            w.b[i, c] = acc


def partial_linearization(p: Params, w: Work) -> float:
    """The terms of eq. (17) from ``w.m``, ``w.h``, ``w.b``; returns the input coupling.

    Writes ``w.mp``, ``w.hp``, ``w.bp`` (M' = P^T M P, h' = P^T h, B' = P^T B), ``w.xu``
    (``(B'_u B'_a^-1)^T``), ``w.gg`` (``M_z^-1 [M_c, h_u]`` = [G, g]: the passive accelerations
    are ``-G v - g``), ``w.mbar`` and ``w.hbar`` (``M_bar``, ``H_bar``). The input coupling is
    ``max |B'_u| / max |B'_a|`` (0 at upright).
    """
    # The partition is sparse (7 of its 25 entries are nonzero): zero entries of P are skipped,
    # which leaves every sum equal to the dense one (for finite terms) at a third of the work
    for i in range(N_Q):
        w.hp[i] = 0.0
        for j in range(N_Q):
            w.pm[i, j] = 0.0
            w.mp[i, j] = 0.0
        for c in range(N_A):
            w.bp[i, c] = 0.0
    for k in range(N_Q):
        for i in range(N_Q):
            pki = p.P[k, i]
            if pki != 0.0:
                for j in range(N_Q):
                    w.pm[i, j] += pki * w.m[k, j]
                w.hp[i] += pki * w.h[k]
                for c in range(N_A):
                    w.bp[i, c] += pki * w.b[k, c]
    for k in range(N_Q):
        for j in range(N_Q):
            pkj = p.P[k, j]
            if pkj != 0.0:
                for i in range(N_Q):
                    w.mp[i, j] += w.pm[i, k] * pkj
    # X = B'_u B'_a^-1 from B'_a^T X^T = B'_u^T
    for i in range(N_A):
        for j in range(N_A):
            w.sa[i, j] = w.bp[N_UN + j, i]
        for j in range(N_UN):
            w.sb[i, j] = w.bp[j, i]
    solve_small(w, N_A, N_UN)
    for i in range(N_A):
        for j in range(N_UN):
            w.xu[i, j] = w.sb[i, j]
    # N M' = M'_u - X M'_a, N h' = h'_u - X h'_a: M_z (columns psi, s_1, s_2) into sa,
    # [M_c, h_u] into sb, then [G, g] = M_z^-1 [M_c, h_u]
    for i in range(N_UN):
        x0 = w.xu[0, i]
        x1 = w.xu[1, i]
        for c in range(N_Q):
            val = w.mp[i, c] - (x0 * w.mp[N_UN, c] + x1 * w.mp[N_UN + 1, c])
            if c < N_A:
                w.sb[i, c] = val
            else:
                w.sa[i, c - N_A] = val
        w.sb[i, N_A] = w.hp[i] - (x0 * w.hp[N_UN] + x1 * w.hp[N_UN + 1])
    solve_small(w, N_UN, N_UN)
    for i in range(N_UN):
        for j in range(N_UN):
            w.gg[i, j] = w.sb[i, j]
    # M_bar = M'_ac - M'_az G, H_bar = h'_a - M'_az g
    for i in range(N_A):
        for c in range(N_UN):
            acc = 0.0
            for k in range(N_UN):
                acc += w.mp[N_UN + i, N_A + k] * w.gg[k, c]
            if c < N_A:
                w.mbar[i, c] = w.mp[N_UN + i, c] - acc
            else:
                w.hbar[i] = w.hp[N_UN + i] - acc
    bu = 0.0
    ba = 0.0
    for c in range(N_A):
        for i in range(N_UN):
            bu = max(abs(w.bp[i, c]), bu)
        for i in range(N_A):
            ba = max(abs(w.bp[N_UN + i, c]), ba)
    return bu / ba


def pfl_torque(w: Work, v0: float, v1: float) -> tuple[float, float]:
    """``tau = B'_a^-1 (M_bar v + H_bar)`` [N m] from :func:`partial_linearization`'s terms."""
    for i in range(N_A):
        w.sb[i, 0] = (w.mbar[i, 0] * v0 + w.mbar[i, 1] * v1) + w.hbar[i]
        for j in range(N_A):
            w.sa[i, j] = w.bp[N_UN + i, j]
    solve_small(w, N_A, 1)
    return w.sb[0, 0], w.sb[1, 0]


def step(p: Params, s: State, w: Work, y: Measurement, r: Reference, u: Command,
         o: Signals) -> None:
    """One sample of the law (module docstring)."""
    if len(r) > N_R:  # a prescribed body trajectory
        qd0 = r[N_R]
        qd1 = r[N_R + 1]
        qd_dot0 = r[N_R + 2]
        qd_dot1 = r[N_R + 3]
        qd_ddot0 = r[N_R + 4]
        qd_ddot1 = r[N_R + 5]
        e0 = math.nan
        e1 = math.nan
        e_dot0 = math.nan
        e_dot1 = math.nan
    else:
        # sphere angles theta_s = -y / r (about x), phi_s = x / r (about y): desired - actual
        rad = p.ball_radius
        e0 = -(r[1] - y[I_Y]) / rad
        e1 = (r[0] - y[I_X]) / rad
        e_dot0 = -(r[3] - y[I_YD]) / rad
        e_dot1 = (r[2] - y[I_XD]) / rad
        qd0 = plan(e0, e_dot0, p.error_scale, p.rate_scale, p.output_peaks, p.rules, w.mu_e,
                   w.mu_r)
        qd1 = plan(e1, e_dot1, p.error_scale, p.rate_scale, p.output_peaks, p.rules, w.mu_e,
                   w.mu_r)
        qd_dot0 = 0.0
        qd_dot1 = 0.0
        qd_ddot0 = 0.0
        qd_ddot1 = 0.0
    v0, s0 = body_acceleration(p, y[I_PHI], y[I_PHID], qd0, qd_dot0, qd_ddot0)
    v1, s1 = body_acceleration(p, y[I_THETA], y[I_THETAD], qd1, qd_dot1, qd_ddot1)
    nominal_model(p, w, y)
    coupling = partial_linearization(p, w)
    tau0, tau1 = pfl_torque(w, v0, v1)
    u[0] = clip(tau0, -p.torque_limit, p.torque_limit)
    u[1] = clip(tau1, -p.torque_limit, p.torque_limit)
    # as numpy's any(clip(tau) != tau): a nan torque counts as clipped
    saturated = 0.0
    if u[0] != tau0 or u[1] != tau1:
        saturated = 1.0
    o.q_des[0] = qd0
    o.q_des[1] = qd1
    o.acc_cmd[0] = v0
    o.acc_cmd[1] = v1
    o.s[0] = s0
    o.s[1] = s1
    o.e_s[0] = e0
    o.e_s[1] = e1
    o.e_s_dot[0] = e_dot0
    o.e_s_dot[1] = e_dot1
    o.input_coupling[0] = coupling
    o.saturated[0] = saturated
    o.demand[0] = tau0
    o.demand[1] = tau1
