"""Pham et al.'s double-loop controller: design, sampled controller, anti-windup, simulation.

Two linearisations are used: an independent "textbook" one written here from Pham's planar
mass matrices (eq. 7-8 with errata D1-D3; yaw from errata D18, free ball spin), so that the
design tests do not depend on the plant module, and the plant's own
(``PlanarPlant(robot).linearize()``), which the library designs on by default.
"""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.linalg

from ballbot import simulation
from ballbot.controllers.base import ReferenceSample
from ballbot.controllers.lqr import lqr
from ballbot.controllers.pham import (
    PUBLISHED_OUTER_GAINS,
    PhamDoubleLoopController,
    augmented_model,
    closed_loop_matrix,
    derived_pi_gains,
    design_pham_double_loop,
    published_gain_comparison,
    published_gain_stability,
    virtual_input_matrix,
)
from ballbot.drives import pham_motor_torque_matrix
from ballbot.models.planar import PlanarPlant
from ballbot.models.states import IX
from ballbot.robotfile import load_robot

DT = 0.015  # Pham's control interval [s]


def textbook_linear_model(robot):
    """A (10, 10), B (10, 3 motors) at upright from Pham's planar equations, written out here.

    y-z plane, q = [y, phi] (body COM at y - l sin phi): M = [[m_k + I_k/r_k^2 + m_a + c,
    c r_k - m_a l], [c r_k - m_a l, m_a l^2 + c r_k^2 + I_x]], c = 3 I_w cos^2(a) / (2 r_w^2),
    gravity stiffness -m_a g l on phi, Q = [1, r_k] tau_x / r_w (Pham eq. 7). x-z plane,
    q = [x, theta] (COM at x + l sin theta): off-diagonal m_a l - c r_k, I_y,
    Q = [-1, r_k] tau_y / r_w (eq. 8). Yaw: errata D18 (free ball spin).
    """
    mk, rk, Ik = robot.ball.mass, robot.ball.radius, robot.ball.inertia
    ma, lc = robot.body.mass, robot.body.com_height
    Ix, Iy, Iz = robot.body.inertia
    a, rw, Iw = robot.drive.zenith_angle, robot.drive.wheel_radius, robot.drive.wheel_inertia
    c = 3 * Iw * math.cos(a) ** 2 / (2 * rw**2)
    A = np.zeros((10, 10))
    A[:5, 5:] = np.eye(5)
    Bv = np.zeros((10, 3))
    stiff = np.array([[0.0, 0.0], [0.0, -ma * robot.gravity * lc]])
    for (ip, ia), col, off, inertia, q in (
        ((IX["y"], IX["phi"]), 0, c * rk - ma * lc, Ix, [1 / rw, rk / rw]),
        ((IX["x"], IX["theta"]), 1, ma * lc - c * rk, Iy, [-1 / rw, rk / rw]),
    ):
        M = np.array([[mk + Ik / rk**2 + ma + c, off], [off, ma * lc**2 + c * rk**2 + inertia]])
        rows = [ip + 5, ia + 5]
        A[np.ix_(rows, [ip, ia])] = -np.linalg.solve(M, stiff)
        Bv[rows, col] = np.linalg.solve(M, q)
    Bv[IX["psi_dot"], 2] = -Ik * rk * rw / (
        rw**2 * Ik * Iz + 3 * Iw * rk**2 * math.sin(a) ** 2 * (Ik + Iz))
    return SimpleNamespace(A=A, B=Bv @ np.linalg.inv(pham_motor_torque_matrix(robot)))


@pytest.fixture(scope="module")
def robot():
    return load_robot("pham-ball-segway")


@pytest.fixture(scope="module", params=["textbook", "planar"])
def linear_model(request, robot):
    if request.param == "textbook":
        return textbook_linear_model(robot)
    return PlanarPlant(robot).linearize()


@pytest.fixture(scope="module")
def design(robot, linear_model):
    return design_pham_double_loop(robot, linear_model)


def assert_same_spectrum(E, F, rtol):
    """Eigenvalue sets equal to ``rtol`` of the spectral radius, matched one to one."""
    E, F = list(np.asarray(E, complex)), list(np.asarray(F, complex))
    assert len(E) == len(F)
    scale = max(1.0, max(abs(z) for z in F))
    for z in E:
        j = int(np.argmin([abs(z - w) for w in F]))
        assert abs(z - F[j]) <= rtol * scale, (z, F[j], E, F)
        F.pop(j)


def probe_controller(ctrl):
    """The controller's (unsaturated, zero-reference) linear map, read off ``step``.

    Returns tau = Tu @ z (n, 12) and x5_next = X5 @ z (2, 12) for z = [x (10), x5 (2)].
    """
    n = ctrl.n_outputs
    Tu, X5 = np.zeros((n, 12)), np.zeros((2, 12))
    for k in range(12):
        z = np.zeros(12)
        z[k] = 1.0
        ctrl.reset(x5=z[10:])
        Tu[:, k] = ctrl.step(0.0, z[:10], ReferenceSample())
        X5[:, k] = ctrl.x5
    return Tu, X5


def zoh(A, B, dt):
    """Exact zero-order-hold discretisation with the matrix exponential."""
    n, m = B.shape
    e = scipy.linalg.expm(np.block([[A, B], [np.zeros((m, n + m))]]) * dt)
    return e[:n, :n], e[:n, n:]


# ---------------------------------------------------------------------------------------------
# design


def test_g0_per_plane(robot, design):
    # g(0) from the model's B in Pham's virtual inputs. Our values: g_r3(0) = 0.16443,
    # g_p3(0) = -0.16622 (both linearisations agree to 1e-15 in the tilting planes). Pham prints
    # g_r3(x) = (0.06 cos + 0.21) / (0.075 cos - 0.65 cos^2 + 2.2), i.e. 0.27/1.625 = 0.1662 at 0
    # (1.1 % from ours: two-digit coefficients) and states g_r3(0) = g_p3(0) = 0.17; errata D8:
    # g_p3(0) < 0 (the paper's own printed g_p3 carries a minus sign).
    assert design.yz.g0 == pytest.approx(0.164431, rel=1e-5)
    assert design.xz.g0 == pytest.approx(-0.166219, rel=1e-5)
    assert design.yz.g0 == pytest.approx(0.27 / 1.625, rel=0.015)
    assert abs(design.xz.g0) == pytest.approx(0.27 / 1.625, rel=0.015)
    assert design.yz.f0 == 0.0 and design.xz.f0 == 0.0  # frictionless upright: u_f = 0
    assert design.yz.u_f == 0.0 and design.xz.u_f == 0.0


def test_published_pi_gains_take_the_sign_of_g0(design):
    # "published": magnitudes 6, 36 (numerical-simulation section) times sign(g(0)) (errata D9),
    # so both inner loops s^2 + g K_p s + g K_i are stable (negative feedback).
    assert (design.yz.K_p, design.yz.K_i) == (6.0, 36.0)
    assert (design.xz.K_p, design.xz.K_i) == (-6.0, -36.0)
    for p in design.planes:
        assert p.inner_loop_negative_feedback
        assert np.all(p.inner_loop_poles.real < 0)
    assert design.notes == ()


def test_derived_gain_arithmetic(robot, linear_model):
    # eq. (38)-(39) with Pham's g = 0.17, omega_n = 2.5, xi = 0.2: K_p = 1/0.17 = 5.882,
    # K_i = 6.25/0.17 = 36.76 (exact arithmetic, 1e-15): neither is the published 6 / 36 pair
    # (errata D9: 6 and 36 imply g = 1/6 and g = 0.1736).
    kp, ki = derived_pi_gains(0.17, 2.5, 0.2)
    assert kp == pytest.approx(2 * 0.2 * 2.5 / 0.17, rel=1e-15)
    assert ki == pytest.approx(6.25 / 0.17, rel=1e-15)
    # With our g(0): yz K_p = 6.0816, K_i = 38.010; xz K_p = -6.0162, K_i = -37.601 (negative:
    # eq. 41-42 with g_p3(0) < 0). 1e-12: the same arithmetic on our g(0).
    d = design_pham_double_loop(robot, linear_model, pi_gains="derived")
    for p in d.planes:
        assert p.pi_source == "derived"
        assert p.K_p == pytest.approx(2 * 0.2 * 2.5 / p.g0, rel=1e-12)
        assert p.K_i == pytest.approx(2.5**2 / p.g0, rel=1e-12)
        # the inner loop of eq. (33) then has exactly s^2 + 2 xi w s + w^2
        assert_same_spectrum(p.inner_loop_poles, np.roots([1, 2 * 0.2 * 2.5, 2.5**2]), 1e-12)
    assert d.yz.K_p == pytest.approx(6.0816, rel=1e-4)
    assert d.yz.K_i == pytest.approx(38.010, rel=1e-4)
    assert d.xz.K_p == pytest.approx(-6.0162, rel=1e-4)
    assert d.xz.K_i == pytest.approx(-37.601, rel=1e-4)
    with pytest.raises(ValueError):
        derived_pi_gains(0.0, 2.5, 0.2)


def test_augmented_model_structure(design):
    # eq. (45): rows 1-2 are kinematics, row 5 is x5' = v, B_aug = [0, 0, b3, b4, 1].
    for p in design.planes:
        np.testing.assert_array_equal(p.A_aug[0], [0, 0, 1, 0, 0])
        np.testing.assert_array_equal(p.A_aug[1], [0, 0, 0, 1, 0])
        np.testing.assert_array_equal(p.A_aug[4], np.zeros(5))
        assert p.B_aug[0] == 0 and p.B_aug[1] == 0 and p.B_aug[4] == 1
        # a31 = -a35 = -g K_i, a33 = -g K_p, b3 = g K_p (the sidebar's a_r31, a_r35, a_r33, b_r3
        # at zero friction, with errata D10's factor 2 restored)
        assert p.A_aug[2, 0] == pytest.approx(-p.g0 * p.K_i, rel=1e-14)
        assert p.A_aug[2, 4] == pytest.approx(p.g0 * p.K_i, rel=1e-14)
        assert p.A_aug[2, 2] == pytest.approx(-p.g0 * p.K_p, rel=1e-14)
        assert p.B_aug[2] == pytest.approx(p.g0 * p.K_p, rel=1e-14)


def test_augmented_model_matches_finite_differences_of_the_plant(robot, design):
    # F_a(x_a, v) = [plant with u = T [K_p (v - vel) + K_i (x5 - pos)]; v] (eq. 44), central
    # differences (step 1e-6) on the nonlinear planar plant: equal to A_aug, B_aug to 1e-7 of
    # the largest entry (truncation O(h^2) ~1e-12, rounding ~1e-10 relative).
    plant = PlanarPlant(robot)
    T = pham_motor_torque_matrix(robot)
    for p in design.planes:
        col = 0 if p.plane == "yz" else 1
        idx = list(p.state_indices)

        def f_aug(xa, v, p=p, col=col, idx=idx):
            x = np.zeros(10)
            x[idx] = xa[:4]
            virtual = np.zeros(3)
            virtual[col] = p.K_p * (v - xa[2]) + p.K_i * (xa[4] - xa[0])
            return np.append(plant.dynamics(0.0, x, T @ virtual)[idx], v)

        h = 1e-6
        A_fd = np.column_stack([(f_aug(h * e, 0.0) - f_aug(-h * e, 0.0)) / (2 * h)
                                for e in np.eye(5)])
        B_fd = (f_aug(np.zeros(5), h) - f_aug(np.zeros(5), -h)) / (2 * h)
        scale = np.abs(p.A_aug).max()
        np.testing.assert_allclose(A_fd, p.A_aug, rtol=0, atol=1e-7 * scale)
        np.testing.assert_allclose(B_fd, p.B_aug, rtol=0, atol=1e-7 * scale)


def test_design_eigenvalues_are_those_of_lqr(design):
    # eig(A_a - B_a K) equals the E of lqr(A_a, B_a, Q, R) (same Riccati solution; 1e-8).
    for p in design.planes:
        K, _, E = lqr(p.A_aug, p.B_aug, p.Q, p.R)
        np.testing.assert_allclose(p.K, K.ravel(), rtol=1e-12)
        assert_same_spectrum(np.linalg.eigvals(p.A_aug - np.outer(p.B_aug, p.K)), E, 1e-8)
        assert_same_spectrum(p.eig_design, E, 1e-8)
        assert np.all(E.real < 0)


def test_full_plant_closed_loop_has_the_design_eigenvalues(robot, design, linear_model):
    # The 10-state plant closed by the controller (its linear map read off step(), plus the two
    # integrators x5' = v) has exactly the design eigenvalues: 5 (yz) + 5 (xz) + 2 (yaw); 1e-8.
    ctrl = PhamDoubleLoopController(design, robot)
    Tu, X5 = probe_controller(ctrl)
    V = (X5 - np.hstack([np.zeros((2, 10)), np.eye(2)])) / DT  # v = (x5_next - x5) / dt
    A, B = np.asarray(linear_model.A), np.asarray(linear_model.B)
    A_cl = np.vstack([np.hstack([A, np.zeros((10, 2))]) + B @ Tu, V])
    expected = np.concatenate([design.yz.eig_design, design.xz.eig_design,
                               design.yaw.eig_design])
    assert_same_spectrum(np.linalg.eigvals(A_cl), expected, 1e-8)
    # and the library's own closed_loop_matrix agrees (1e-10: the same map built two ways)
    np.testing.assert_allclose(closed_loop_matrix(design, A, B), A_cl, rtol=0, atol=1e-10)


def test_yaw_pd_design(robot, design, linear_model):
    # psi'' = b tau_z with tau_z = K_dz psi' + K_pz psi (eq. 27): closed loop
    # s^2 - b K_dz s - b K_pz = s^2 + 2 (0.9)(2) s + 2^2 (defaults); 1e-12.
    y = design.yaw
    assert y.b < 0  # errata D18: positive tau_z decelerates the yaw, so K_pz, K_dz > 0
    assert y.K_pz > 0 and y.K_dz > 0
    assert y.K_pz == pytest.approx(-4.0 / y.b, rel=1e-12)
    assert y.K_dz == pytest.approx(-2 * 0.9 * 2.0 / y.b, rel=1e-12)
    assert_same_spectrum(y.eig_design, np.roots([1, 3.6, 4.0]), 1e-12)
    given = design_pham_double_loop(robot, linear_model, yaw=(10.0, 5.0)).yaw
    assert (given.K_pz, given.K_dz, given.omega) == (10.0, 5.0, None)


def test_yaw_model_values(robot, linear_model, design):
    # b from the model's yaw row. Textbook (errata D18, free ball spin):
    # -I_k r_k r_w / (r_w^2 I_k I_z + 3 I_w r_k^2 sin^2 a (I_k + I_z)) = -0.16806;
    # planar plant (ball spin locked): -(r_k / r_w) / (I_z + 3 I_w (r_k sin a / r_w)^2) = -0.52307.
    # 1e-4 relative (printed digits).
    rk, rw = robot.ball.radius, robot.drive.wheel_radius
    a, Iw, Iz = robot.drive.zenith_angle, robot.drive.wheel_inertia, robot.body.inertia[2]
    locked = -(rk / rw) / (Iz + 3 * Iw * (rk * math.sin(a) / rw) ** 2)
    assert design.yaw.b in (pytest.approx(-0.16806, rel=1e-4), pytest.approx(locked, rel=1e-12))
    assert locked == pytest.approx(-0.52307, rel=1e-4)


def test_published_gain_comparison(robot, linear_model):
    # errata D17: the printed K_r, K_p are in the order [pos, vel, angle, rate, x5].
    d = design_pham_double_loop(robot, linear_model)
    rows = published_gain_comparison(d)
    assert len(rows) == 10
    assert {"plane", "state", "printed_index", "ours", "published",
            "relative_difference"} <= set(rows[0])
    yz = [r for r in rows if r["plane"] == "yz"]
    xz = [r for r in rows if r["plane"] == "xz"]
    # y-z: ours vs reordered K_r = [-6.98, 20.88, -4.45, 6.09, 5.11] within 1.5 % per entry
    # (found: -6.9935, 20.665, -4.4323, 6.0297, 5.1227; largest 1.03 % on phi). The rest is
    # within what two-digit printed gains and Table 1 rounding allow: "closely" (D17) holds.
    assert [r["published"] for r in yz] == [-6.98, 20.88, -4.45, 6.09, 5.11]
    assert max(abs(r["relative_difference"]) for r in yz) < 0.015
    # x-z with the sign-corrected (negative-feedback) inner loop K_pp = -6, K_ip = -36:
    # ours -8.05, -25.47, -5.70, -7.57, 5.31 vs 3.27... : angle, velocity and rate gains have
    # the opposite sign of the published ones, so no tolerance covers them.
    signs = {r["state"]: np.sign(r["ours"]) == np.sign(r["published"]) for r in xz}
    assert signs == {"x": True, "theta": False, "x_dot": False, "theta_dot": False,
                     "x5_xz": True}
    # The published K_p is reproduced by the paper's own sign convention, K_pp = +6, K_ip = +36
    # (a positive-feedback inner loop, g_p3 < 0): within 10 % per entry (found -3.031, 30.04,
    # 4.371, 8.842, 5.770; largest 9.0 % on x_dot). So Pham designed K_p on the inner loop
    # with the printed positive gains: "K_p less closely" (D17) is this plus a ~9 % residue.
    paper = design_pham_double_loop(robot, linear_model, pi_gains={"yz": (6, 36), "xz": (6, 36)})
    assert not paper.xz.inner_loop_negative_feedback and len(paper.notes) == 1
    rows_paper = [r for r in published_gain_comparison(paper) if r["plane"] == "xz"]
    assert max(abs(r["relative_difference"]) for r in rows_paper) < 0.10
    # Stability of the published gains on our augmented models (max real part of the poles):
    # as printed (declared order) both destabilise (D17); reordered K_r stabilises our yz loop;
    # reordered K_p stabilises only the paper-convention xz loop.
    stab = {(r["plane"], r["order"]): r["stable"] for r in published_gain_stability(d)}
    assert stab == {("yz", "declared"): False, ("yz", "D17"): True,
                    ("xz", "declared"): False, ("xz", "D17"): False}
    stab_paper = {(r["plane"], r["order"]): r["stable"]
                  for r in published_gain_stability(paper)}
    assert stab_paper[("xz", "D17")] and not stab_paper[("xz", "declared")]
    assert PUBLISHED_OUTER_GAINS["yz"] == (-6.98, -4.45, 20.88, 6.09, 5.11)


def test_to_dict_is_json(design):
    data = json.loads(json.dumps(design.to_dict()))
    assert data["planes"]["yz"]["state_order"] == ["y", "phi", "y_dot", "phi_dot", "x5_yz"]
    assert data["planes"]["xz"]["state_order"] == ["x", "theta", "x_dot", "theta_dot", "x5_xz"]
    assert data["planes"]["yz"]["state_units"] == ["m", "rad", "m/s", "rad/s", "m"]
    assert data["dt"] == {"value": 0.015, "unit": "s"}
    assert len(data["planes"]["xz"]["eig_design"]) == 5


def test_bad_design_inputs(robot, linear_model):
    with pytest.raises(ValueError, match="pi_gains"):
        design_pham_double_loop(robot, linear_model, pi_gains="tuned")
    with pytest.raises(ValueError, match="shape"):
        design_pham_double_loop(robot, SimpleNamespace(A=np.zeros((10, 10)), B=np.zeros((10, 2))))
    with pytest.raises(ValueError, match="Q must have shape"):
        design_pham_double_loop(robot, linear_model, Q_r=np.eye(4))
    with pytest.raises(ValueError, match="dt"):
        design_pham_double_loop(robot, linear_model, dt=0.0)
    with pytest.raises(ValueError, match="shape"):
        virtual_input_matrix(robot, np.zeros((10, 4)))
    # augmented_model is eq. (45) for any gains
    A_aug, B_aug = augmented_model(np.zeros((4, 4)), [0, 0, 2.0, 0], 3.0, 5.0)
    np.testing.assert_array_equal(A_aug[2], [-10.0, 0, -6.0, 0, 10.0])
    np.testing.assert_array_equal(B_aug, [0, 0, 6.0, 0, 1.0])


# ---------------------------------------------------------------------------------------------
# sampled controller


def test_sampled_loop_stable_and_step_has_zero_steady_state_error(robot, design, linear_model):
    # Exact ZOH plant at dt = 0.015 s (scipy expm) with the controller object in the loop.
    A, B = np.asarray(linear_model.A), np.asarray(linear_model.B)
    Ad, Bd = zoh(A, B, DT)
    ctrl = PhamDoubleLoopController(design, robot)
    Tu, X5 = probe_controller(ctrl)
    M = np.vstack([np.hstack([Ad, np.zeros((10, 2))]) + Bd @ Tu, X5])
    eig = np.linalg.eigvals(M)
    # Spectral radius 0.98496 for both models (slowest mode ~ -1.0 1/s: exp(-0.015) = 0.9851).
    assert np.abs(eig).max() < 0.99
    expected = np.concatenate([design.yz.eig_sampled, design.xz.eig_sampled,
                               design.yaw.eig_sampled])
    assert_same_spectrum(eig, expected, 1e-8)
    np.testing.assert_allclose(closed_loop_matrix(design, A, B, sampled=True), M, rtol=0,
                               atol=1e-10)
    # Step in position (0.3, -0.2) m and yaw 0.2 rad from rest at the origin: after 30 s the
    # error is below 1e-6 m and 1e-6 rad (slowest mode decays as 0.985^2000 ~ 1e-13; zero
    # steady-state error: x5 and the ball both settle at the reference).
    ref = ReferenceSample(position=np.array([0.3, -0.2]), yaw=0.2)
    ctrl.reset()
    x = np.zeros(10)
    for k in range(2000):
        x = Ad @ x + Bd @ ctrl.step(k * DT, x, ref)
    assert np.abs(x[:2] - [0.3, -0.2]).max() < 1e-6
    assert abs(x[IX["psi"]] - 0.2) < 1e-6
    assert np.abs(x[[2, 3, 5, 6, 7, 8, 9]]).max() < 1e-6
    np.testing.assert_allclose(ctrl.x5, [-0.2, 0.3], atol=1e-6)  # [x5_yz, x5_xz]


def test_controller_protocol_and_signals(robot, design):
    ctrl = PhamDoubleLoopController(design, robot)
    assert ctrl.dt == DT and ctrl.n_outputs == 3 and ctrl.torque_limit == math.inf
    x = np.zeros(10)
    x[IX["phi"]] = 0.01
    tau = ctrl.step(0.0, x, ReferenceSample())
    assert tau.shape == (3,)
    sig, units = ctrl.signals(), ctrl.signal_units()
    assert set(sig) == set(units)
    for key in ("u_x", "u_y", "tau_z", "v_x", "v_y", "x5_yz", "x5_xz", "saturated"):
        assert key in sig
    # tau = T [u_x, u_y, tau_z] (eq. 20), and a roll-only state only moves the yz plane
    np.testing.assert_allclose(tau, design.motor_torque_matrix
                               @ [sig["u_x"], sig["u_y"], sig["tau_z"]], rtol=1e-14)
    assert sig["u_y"] == 0.0 and sig["tau_z"] == 0.0 and sig["saturated"] == 0.0
    # the law by hand: v = -K e_a, u = K_p (v - vel) + K_i (x5 - pos), x5 advanced by dt v
    v = -design.yz.K[1] * 0.01
    assert sig["v_y"] == pytest.approx(v, rel=1e-14)
    assert sig["u_x"] == pytest.approx(design.yz.K_p * v, rel=1e-14)
    assert sig["x5_yz"] == pytest.approx(DT * v, rel=1e-14)
    # yaw error is wrapped: psi = 2 pi - 0.1 with reference 0 acts as -0.1 rad
    ctrl.reset()
    x = np.zeros(10)
    x[IX["psi"]] = 2 * math.pi - 0.1
    ctrl.step(0.0, x, ReferenceSample())
    assert ctrl.signals()["tau_z"] == pytest.approx(-0.1 * design.yaw.K_pz, rel=1e-9)
    # reset: integrators restart at the measured position (bumpless)
    ctrl.reset()
    x = np.zeros(10)
    x[IX["x"]], x[IX["y"]] = 1.5, -0.5
    ctrl.step(0.0, x, ReferenceSample(position=np.array([1.5, -0.5])))
    # zero to rounding: the LTI law sums the position, reference and x5 terms one by one
    # (each ~K 1.5 ~ 1e2 N m, so 1e-12 N m is a few units in the last place)
    assert abs(ctrl.signals()["u_x"]) < 1e-12 and abs(ctrl.signals()["u_y"]) < 1e-12
    with pytest.raises(ValueError):
        ctrl.step(0.0, np.zeros(9), ReferenceSample())


def test_feedforward_term(robot, linear_model):
    # u_f = -f(0)/g(0) (eq. 40/43) is added to the inner loop output; here f(0) given.
    d = design_pham_double_loop(robot, linear_model, f0=(0.05, -0.02))
    assert d.yz.u_f == pytest.approx(-0.05 / d.yz.g0, rel=1e-15)
    assert d.xz.u_f == pytest.approx(0.02 / d.xz.g0, rel=1e-15)
    ctrl = PhamDoubleLoopController(d, robot)
    ctrl.step(0.0, np.zeros(10), ReferenceSample())
    assert ctrl.signals()["u_x"] == pytest.approx(d.yz.u_f, rel=1e-15)
    assert ctrl.signals()["u_y"] == pytest.approx(d.xz.u_f, rel=1e-15)


def test_anti_windup_holds_x5_while_saturated(robot, design):
    # A 1 m / 1 m reference step with a 0.5 N m torque limit saturates every motor command.
    # The x5 increment K_i dt v would push the clipped torques further: with anti-windup x5
    # stays put on every sample; without, it integrates dt v per sample.
    ref = ReferenceSample(position=np.array([1.0, 1.0]))
    held = PhamDoubleLoopController(design, robot, torque_limit=0.5)
    free = PhamDoubleLoopController(design, robot, torque_limit=0.5, anti_windup=False)
    for ctrl in (held, free):
        ctrl.reset(x5=[0.0, 0.0])
    for k in range(20):
        tau = held.step(k * DT, np.zeros(10), ref)
        s = held.signals()
        assert np.abs(tau).max() == pytest.approx(0.5) and s["saturated"] == 1.0
        assert s["x5_held_yz"] == 1.0 and s["x5_held_xz"] == 1.0
        np.testing.assert_array_equal(held.x5, [0.0, 0.0])
        free.step(k * DT, np.zeros(10), ref)
    # v = -K e_a stays the same for the frozen-state controller; the free one has moved
    assert np.all(np.abs(free.x5) > 0.05)


def test_anti_windup_lets_x5_unwind(robot, design):
    # Saturated, but the x5 increment reduces the saturated torque: integration continues
    # (conditional integration, not a plain freeze). x5_yz = 1 m at the origin, reference 0:
    # u_x = K_p v + K_i x5 > 0 with v = -K_5 x5 < 0, so dx5 = dt v < 0 unwinds it.
    ctrl = PhamDoubleLoopController(design, robot, torque_limit=0.5)
    ctrl.reset(x5=[1.0, 0.0])
    ctrl.step(0.0, np.zeros(10), ReferenceSample())
    s = ctrl.signals()
    assert s["saturated"] == 1.0 and s["x5_held_yz"] == 0.0
    assert s["x5_yz"] == pytest.approx(1.0 + DT * s["v_y"], rel=1e-14)


def test_torque_limit_from_motor(robot, design):
    from ballbot.params import Motor

    with_motor = robot.with_changes(
        motor=Motor(torque_constant=0.1, back_emf_constant=0.1, resistance=1.0, torque_limit=7.0))
    assert PhamDoubleLoopController(design, with_motor).torque_limit == 7.0
    assert PhamDoubleLoopController(design, with_motor, torque_limit=3.0).torque_limit == 3.0
    with pytest.raises(ValueError):
        PhamDoubleLoopController(design, robot, torque_limit=0.0)


# ---------------------------------------------------------------------------------------------
# simulation on the nonlinear planar plant (Pham's numerical-simulation section)


@pytest.fixture(scope="module")
def planar_setup(robot):
    plant = PlanarPlant(robot)
    return plant, design_pham_double_loop(robot), simulation


def test_balances_from_two_degree_tilt(robot, planar_setup):
    # Pham Fig. 8: 2 deg roll + 2 deg pitch, at rest; the double loop balances. 20 s: status ok,
    # final tilt < 0.05 deg (found ~1e-8 deg: the slowest pole, -1 1/s, has decayed by e^-20).
    plant, design, sim = planar_setup
    x0 = np.zeros(10)
    x0[IX["phi"]] = x0[IX["theta"]] = math.radians(2.0)
    res = sim.simulate(plant, PhamDoubleLoopController(design, robot), x0=x0, t_final=20.0)
    assert res.status == "ok"
    assert math.degrees(res.tilt()[-1]) < 0.05
    assert np.abs(res.final_state[:2]).max() < 1e-3  # back at the origin [m]


def test_step_vs_ramp_transfer(robot, planar_setup):
    # Pham Fig. 10: transfer from (0, 0) to (-0.13, 0.37) m; a step reference tilts the body
    # "considerably" more than a 0.01 m/s ramp. Found: peak tilt 2.94 deg (step) vs 0.20 deg
    # (ramp); both end within 1 mm of the goal after 45 s (the ramp takes 39.2 s; found
    # 1e-15 m and 8e-5 m).
    plant, design, sim = planar_setup
    goal = (-0.13, 0.37)
    peaks = {}
    for ref in (sim.Step(target=goal), sim.Ramp(target=goal, speed=0.01)):
        res = sim.simulate(plant, PhamDoubleLoopController(design, robot), x0=np.zeros(10),
                           t_final=45.0, reference=ref)
        assert res.status == "ok"
        assert np.abs(res.final_state[:2] - goal).max() < 1e-3
        peaks[ref.name] = math.degrees(res.tilt().max())
    assert peaks["ramp"] < peaks["step"]
    assert peaks["ramp"] < 0.5 < 1.0 < peaks["step"]


def test_yaw_invariance_on_3d_plant():
    # The plane loops act in the body's heading frame: the same 2 deg roll start, turned by
    # 90 deg in yaw (reference yaw 90 deg), gives the same tilt history (1e-6 deg) on the 3D
    # plant. Before the heading-frame fix the controller fell beyond about 30 deg of yaw.
    from ballbot.controllers.pham import PhamDoubleLoopController, design_pham_double_loop
    from ballbot.models.threed import Ballbot3D
    from ballbot.robotfile import load_robot
    from ballbot.simulation import simulate
    from ballbot.simulation.references import Hold

    robot = load_robot("pham-ball-segway")
    plant = Ballbot3D(robot)
    design = design_pham_double_loop(robot)
    tilts = []
    for psi in (0.0, np.pi / 2):
        x0 = np.zeros(10)
        x0[2] = np.radians(2.0)
        x0[4] = psi
        res = simulate(plant, PhamDoubleLoopController(design, robot), x0=x0, t_final=6.0,
                       reference=Hold(yaw=psi))
        assert res.status == "ok"
        tilts.append(np.degrees(res.tilt()))
    np.testing.assert_allclose(tilts[0], tilts[1], atol=1e-6)
