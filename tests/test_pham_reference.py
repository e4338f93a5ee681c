"""Pham et al. 2018's printed closed forms (ballbot.models.pham_reference) against the package's
own derivation (ballbot.models.planar), item by item of docs/errata.md section D."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from ballbot.drives import pham_motor_torque_matrix
from ballbot.errors import BallbotInputError
from ballbot.models import pham_reference as pr
from ballbot.models import planar
from ballbot.models.states import IX
from ballbot.params import Friction

SYM = planar.parameter_symbols()
COORD = planar.coordinate_symbols()


@pytest.fixture
def p(pham):
    return pr.PhamParameters.from_robot(pham)


def virtual_input_model(robot, plane):
    """Our plant's linearisation at upright rest, restricted to one plane, with Pham's virtual
    torque (tau_x for y-z, tau_y for x-z) as the input (eq. 20, drives.pham_motor_torque_matrix)."""
    plant = planar.PlanarPlant(robot)
    lm = plant.linearize()
    names = {"yz": ["y", "phi", "y_dot", "phi_dot"], "xz": ["x", "theta", "x_dot", "theta_dot"]}
    idx = [IX[n] for n in names[plane]]
    a4 = lm.A[np.ix_(idx, idx)]
    b4 = (lm.B @ pham_motor_torque_matrix(robot))[idx, {"yz": 0, "xz": 1}[plane]]
    return a4, b4


def pi_closed_augmented(a4, b4, k_p, k_i):
    """Eq. (44)-(45): u = K_p (v - s_dot) + K_i (x_5 - s), x_5_dot = v, state [s, angle, s_dot,
    angle_dot, x_5], input v. A_aug = [[A4 - B4 K, B4 K_i], [0, 0]], B_aug = [B4 K_p; 1]."""
    k = np.array([k_i, 0.0, k_p, 0.0])
    a = np.zeros((5, 5))
    a[:4, :4] = a4 - np.outer(b4, k)
    a[:4, 4] = b4 * k_i
    b = np.append(b4 * k_p, 1.0)
    return a, b


# ---------------------------------------------------------------------------------------------
# D5, D6, D8, D9: the numbers of eq. (11)-(12) and the PI gains
# ---------------------------------------------------------------------------------------------


def test_g_r3_g_p3_at_zero_from_table1_erratum_d8(pham, p):
    # errata D8: g_r3(0) from Table 1 differs from the printed 0.17 in the second digit, and
    # g_p3(0) is negative. Computed: g_r3(0) = 0.16443, g_p3(0) = -0.16622 (eq. 7/8 closed
    # forms); our plant's linearisation gives the same to rounding (1e-12).
    a4, b4 = virtual_input_model(pham, "yz")
    assert b4[2] == pytest.approx(pr.g_r3(p), rel=1e-12)
    assert b4[3] == pytest.approx(pr.g_r4(p), rel=1e-12)
    a4, b4 = virtual_input_model(pham, "xz")
    assert b4[2] == pytest.approx(pr.g_p3(p), rel=1e-12)
    assert b4[3] == pytest.approx(pr.g_p4(p), rel=1e-12)
    assert pr.g_r3(p) == pytest.approx(0.16443, abs=1e-5)
    assert pr.g_p3(p) == pytest.approx(-0.16622, abs=1e-5)
    assert round(pr.g_r3(p), 2) == 0.16 != pr.PRINTED_VALUES["g_r3(0)"]
    assert pr.g_p3(p) < 0 < pr.PRINTED_VALUES["g_p3(0)"]
    # The printed closed form itself gives 0.27 / 1.625 = 0.1662 (and -0.1662 for g_p3).
    assert pr.g_r3(p, printed=True) == pytest.approx(0.27 / 1.625, rel=1e-12)
    assert pr.g_p3(p, printed=True) == pytest.approx(-0.27 / 1.625, rel=1e-12)


def test_pi_gains_erratum_d9(p):
    # errata D9 with eq. (38)-(39), (41)-(42), xi = 0.2, omega_n = 2.5 (paper's values):
    # exact g_r3(0) gives K_pr = 6.08, K_ir = 38.0; g = 0.17 gives 5.88, 36.76; 6 and 36 fit no
    # single g (K_p / K_i = 2 xi / omega_n = 0.16 != 1/6); g_p3(0) < 0 makes K_pp, K_ip < 0.
    kpr, kir = pr.pi_gains(pr.g_r3(p))
    assert (kpr, kir) == (pytest.approx(6.0816, abs=1e-4), pytest.approx(38.010, abs=1e-3))
    k17 = pr.pi_gains(0.17)
    assert k17 == (pytest.approx(5.8824, abs=1e-4), pytest.approx(36.765, abs=1e-3))
    assert kpr / kir == pytest.approx(0.16) != 6.0 / 36.0
    kpp, kip = pr.pi_gains(pr.g_p3(p))
    assert kpp < 0 and kip < 0


def test_printed_coefficients_normalisation_erratum_d5(p):
    # errata D5: with den = det / 1027.24 the exact f_r3 numerator is
    # -0.05 {7.28 sin - 63.77 sin 2theta + 11.19 theta_dot^2 sin} (tolerance: 2 decimals).
    # The printed 65.5 and 11.5 are these terms normalised by 1/1000 instead (to 0.01), so
    # printed f_r3 is 1027.24/1000 - 1 = 2.7 % too large in those terms.
    c = pr.computed_coefficients(p)
    assert p.m_a**2 * p.l**2 / 0.65 == pytest.approx(1027.24, abs=0.01)
    assert c["f_r3_sin"] == pytest.approx(7.28, abs=0.005)
    assert c["f_r3_sin2"] == pytest.approx(63.77, abs=0.005)
    assert c["f_r3_thd2_sin"] == pytest.approx(11.19, abs=0.005)
    per_1000 = pr.computed_coefficients(p, normalization=1000.0)
    printed = pr.printed_coefficients()
    assert per_1000["f_r3_sin2"] == pytest.approx(printed["f_r3_sin2"], abs=0.01)
    assert per_1000["f_r3_thd2_sin"] == pytest.approx(printed["f_r3_thd2_sin"], abs=0.01)
    # The printed 7.59 fits neither normalisation (7.28 and 7.48): left open in the docs.
    assert abs(per_1000["f_r3_sin"] - 7.59) > 0.1
    # Denominator and g, f_r4 coefficients agree with the printed ones to their 2 digits.
    for key in ("den_cos", "den_cos2", "den_1", "g_r3_cos", "g_r3_1", "g_r4_cos", "g_r4_1",
                "f_r4_sin", "f_r4_thd2_sin", "f_r4_sin2"):
        assert c[key] == pytest.approx(printed[key], rel=0.08, abs=0.006), key


def test_f_r4_spurious_term_erratum_d6(p):
    # errata D6: printed f_r4 contains (0.25 cos + 0.21)/den = g_r4: it is non-zero at the
    # upright rest state, where the exact f_r4 (from eq. 7) is 0. With that term removed (and
    # theta_dot^2 for theta^2, which only matters off theta_dot = theta) it matches the exact
    # f_r4 to the printed digits (1 %).
    assert pr.f_r4(p, 0.0, 0.0) == 0.0
    assert pr.f_r4(p, 0.0, 0.0, printed=True) == pytest.approx(pr.g_r4(p, 0.0, printed=True))
    th = 0.2
    fixed = pr.f_r4(p, th, th, printed=True) - pr.g_r4(p, th, printed=True)
    assert fixed == pytest.approx(pr.f_r4(p, th, th), rel=0.01)


def test_f_r3_f_p3_are_plant_drift(pham, p):
    # f_r3, f_r4 (f_p3, f_p4) are the accelerations at zero input: equal to our plant's for the
    # frictionless robot at any state (rounding, 1e-12); the printed ones within 3 % (D5).
    plant = planar.PlanarPlant(pham)
    x = np.zeros(10)
    x[IX["phi"]], x[IX["phi_dot"]], x[IX["theta"]], x[IX["theta_dot"]] = 0.3, -0.4, -0.2, 0.5
    f = plant.dynamics(0.0, x, np.zeros(3))
    assert f[IX["y_dot"]] == pytest.approx(pr.f_r3(p, 0.3, -0.4), rel=1e-12)
    assert f[IX["phi_dot"]] == pytest.approx(pr.f_r4(p, 0.3, -0.4), rel=1e-12)
    assert f[IX["x_dot"]] == pytest.approx(pr.f_p3(p, -0.2, 0.5), rel=1e-12)
    assert f[IX["theta_dot"]] == pytest.approx(pr.f_p4(p, -0.2, 0.5), rel=1e-12)
    assert pr.f_r3(p, 0.3, -0.4, printed=True) == pytest.approx(pr.f_r3(p, 0.3, -0.4), rel=0.04)


# ---------------------------------------------------------------------------------------------
# D10-D14: the linear model of the sidebar
# ---------------------------------------------------------------------------------------------

K_PR, K_IR, B_Y = 6.0, 36.0, 3.0   # published PI gains; an arbitrary ball-ground damping


def test_corrected_A_r_B_r_equal_linearised_plant(pham, p):
    # Corrected sidebar (D10-D13) == eq. (44)-(45) built from our plant's linearisation with
    # ball-ground viscous friction b_y = b_g (same in both models) and no ball-body friction.
    # Rounding only (1e-10).
    robot = pham.with_changes(friction=Friction(ball_ground_viscous=B_Y))
    a_aug, b_aug = pi_closed_augmented(*virtual_input_model(robot, "yz"), K_PR, K_IR)
    a_r, b_r = pr.linear_model_r(p, K_PR, K_IR, b_y=B_Y)
    np.testing.assert_allclose(a_r, a_aug, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(b_r, b_aug, rtol=1e-10, atol=1e-12)


def test_printed_A_r_differs_where_errata_say(p):
    # Printed vs corrected: a_r31 (D10), a_r35 (D10, D11), a_r42 (D12), a_r33 (D13, only with
    # b_y != 0) differ; every other entry, B_r included, is printed correctly (1e-12).
    a_c, b_c = pr.linear_model_r(p, K_PR, K_IR, b_y=B_Y, b_rx=0.7)
    a_p, b_p = pr.linear_model_r(p, K_PR, K_IR, b_y=B_Y, b_rx=0.7, printed=True)
    wrong = {(2, 0), (2, 4), (3, 1), (2, 2)}
    for i in range(5):
        for j in range(5):
            if (i, j) in wrong:
                assert not np.isclose(a_p[i, j], a_c[i, j], rtol=1e-3), (i, j)
            else:
                assert a_p[i, j] == pytest.approx(a_c[i, j], rel=1e-12, abs=1e-14), (i, j)
    np.testing.assert_allclose(b_p, b_c, rtol=1e-12)
    assert a_p[2, 0] == pytest.approx(a_c[2, 0] / 2, rel=1e-12)    # D10: factor 2
    assert a_p[3, 1] == pytest.approx(a_c[3, 1] / 0.38, rel=1e-12)  # D12: l missing
    a0, _ = pr.linear_model_r(p, K_PR, K_IR, printed=True)
    a0c, _ = pr.linear_model_r(p, K_PR, K_IR)
    assert a0[2, 2] == pytest.approx(a0c[2, 2], rel=1e-12)          # D13 needs b_y != 0


def test_corrected_A_p_B_p_equal_linearised_plant(pham, p):
    # Corrected x-z sidebar (D10, D14) == eq. (44)-(45) from our plant; with the negative gains
    # that eq. (41)-(42) give (D9); rounding only (1e-10).
    robot = pham.with_changes(friction=Friction(ball_ground_viscous=B_Y))
    kpp, kip = pr.pi_gains(pr.g_p3(p))
    a_aug, b_aug = pi_closed_augmented(*virtual_input_model(robot, "xz"), kpp, kip)
    a_p, b_p = pr.linear_model_p(p, kpp, kip, b_x=B_Y)
    np.testing.assert_allclose(a_p, a_aug, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(b_p, b_aug, rtol=1e-10, atol=1e-12)


def test_printed_A_p_differs_where_errata_say(p):
    # D14: the printed mau_p (I_w^2 for r_w^2) scales every entry of rows 3-4 by
    # mau_p / mau_p_printed (computed: 1.5825 / 7.2825 = 0.2173 for Table 1); D10: a_p31,
    # a_p35 and b_p3 miss a further factor 2. Rounding (1e-12).
    a_c, b_c = pr.linear_model_p(p, K_PR, K_IR, b_x=B_Y, b_ry=0.7)
    a_p, b_p = pr.linear_model_p(p, K_PR, K_IR, b_x=B_Y, b_ry=0.7, printed=True)
    ratio = pr.mau_p(p) / pr.mau_p(p, printed=True)
    assert ratio == pytest.approx(0.2173, abs=1e-4)
    for i in (2, 3):
        for j in range(5):
            factor = 0.5 if (i, j) in {(2, 0), (2, 4)} else 1.0
            assert a_p[i, j] == pytest.approx(factor * ratio * a_c[i, j], rel=1e-12), (i, j)
    assert b_p[2] == pytest.approx(0.5 * ratio * b_c[2], rel=1e-12)
    assert b_p[3] == pytest.approx(ratio * b_c[3], rel=1e-12)
    assert pr.mau_r(p) == pytest.approx(2 * 0.1**2 * 0.22**2 * np.linalg.det(
        pr.mass_matrix_yz(p, 0.0)), rel=1e-12)   # D10: mau_r = 2 r_w^2 r_k^2 det M(0)


def test_corrected_linear_model_symbolically():
    # The corrected closed forms equal the symbolic linearisation of our derived y-z plane
    # (K_xx of Pham's drive, T_x = -(r_k/r_w) u_x, no ball-body or Coulomb friction, b_y = b_g)
    # for all parameters: simplify(difference) == 0.
    p = pr.PhamParameters.symbolic()
    eqs = planar.derive_plane("yz")
    k_p, k_i, x5, v = sp.symbols("K_p K_i x_5 v", real=True)
    (y, phi), (yd, phid) = eqs.q, eqs.qd
    u_x = k_p * (v - yd) + k_i * (x5 - y)
    subs = {SYM["K_xx"]: sp.Rational(3, 2) * p.I_w * (p.r_k * sp.cos(p.alpha) / p.r_w) ** 2,
            SYM["b_b"]: 0, SYM["d_b"]: 0, SYM["d_g"]: 0,
            eqs.torque: -(p.r_k / p.r_w) * u_x}
    qdd = eqs.M.subs(subs).LUsolve(eqs.forcing().subs(subs))
    f = sp.Matrix([yd, phid, qdd[0], qdd[1], v])
    xs = sp.Matrix([y, phi, yd, phid, x5])
    at0 = {s: 0 for s in (*xs, v)}
    a_ours = f.jacobian(xs).subs(at0)
    b_ours = f.jacobian(sp.Matrix([v])).subs(at0)
    a_ref, b_ref = pr.linear_model_r(p, k_p, k_i, b_y=SYM["b_g"])
    assert (a_ours - a_ref).applyfunc(sp.cancel).applyfunc(sp.simplify) == sp.zeros(5, 5)
    assert (b_ours - b_ref).applyfunc(sp.cancel).applyfunc(sp.simplify) == sp.zeros(5, 1)


def test_ball_body_friction_differs_from_pham_by_design(pham, p):
    # Pham's b_rx acts on theta_x_dot alone; our b_b on omega_rel = -y_dot/r_k - phi_dot. With
    # ball-body damping the two linear models differ (in the y_dot and phi_dot columns): a
    # documented modelling difference (docs/model-planar.md), not a bug.
    robot = pham.with_changes(friction=Friction(ball_body_viscous=0.7))
    a_aug, _ = pi_closed_augmented(*virtual_input_model(robot, "yz"), K_PR, K_IR)
    a_r, _ = pr.linear_model_r(p, K_PR, K_IR, b_rx=0.7)
    assert not np.allclose(a_aug[2:4, 2:4], a_r[2:4, 2:4], rtol=1e-3)
    np.testing.assert_allclose(a_aug[2:4, [0, 1, 4]], a_r[2:4, [0, 1, 4]], rtol=1e-10)


# ---------------------------------------------------------------------------------------------
# D18: yaw, eq. (13)
# ---------------------------------------------------------------------------------------------


def test_free_spin_yaw_reproduces_corrected_eq13_erratum_d18():
    # errata D18: theta_z_ddot = -I_k r_k r_w tau_z / (r_w^2 I_k I_z
    # + 3 I_w r_k^2 sin^2(alpha) (I_k + I_z)), from our free-ball-spin derivation with
    # K_zz = 3 I_w (r_k sin a / r_w)^2 and T_z = +(r_k/r_w) tau_z (D20). Exact.
    p = pr.PhamParameters.symbolic()
    tau = sp.Symbol("tau_z", real=True)
    eqs = planar.derive_yaw(free_ball_spin=True)
    subs = {SYM["K_zz"]: 3 * p.I_w * (p.r_k * sp.sin(p.alpha) / p.r_w) ** 2,
            SYM["b_b"]: 0, SYM["d_b"]: 0, eqs.torque: (p.r_k / p.r_w) * tau}
    acc = eqs.M.subs(subs).LUsolve(eqs.forcing().subs(subs))
    psi_ddot = acc[1].subs({q: 0 for q in eqs.qd})
    assert sp.simplify(psi_ddot - pr.yaw_acceleration(p, tau)) == 0
    # Locking the ball spin (the plant's model) is the limit I_k -> oo: -T_z / (I_z + K_zz).
    locked = planar.derive_yaw(free_ball_spin=False)
    locked_acc = (locked.forcing()[0] / locked.M[0, 0]).subs({SYM["b_b"]: 0, SYM["d_b"]: 0})
    assert sp.simplify(sp.limit(acc[1].subs({q: 0 for q in eqs.qd}), SYM["I_k"], sp.oo)
                       - locked_acc.subs(subs)) == 0


def test_yaw_numbers(pham, p):
    # Table 1: corrected eq. (13) gives -0.16806 rad/s^2 per N m of tau_z (free spin); the
    # garbled print read literally gives +118.7, three orders of magnitude off. The plant (locked
    # spin) gives -(r_k/r_w) / (I_z + K_zz) = -0.5231. Rounding (1e-5, 1e-12 for the plant).
    assert pr.yaw_acceleration(p, 1.0) == pytest.approx(-0.16806, abs=1e-5)
    assert pr.yaw_acceleration(p, 1.0, printed=True) == pytest.approx(118.72, abs=0.01)
    plant = planar.PlanarPlant(pham)
    u = pham_motor_torque_matrix(pham) @ np.array([0.0, 0.0, 1.0])
    psi_ddot = plant.dynamics(0.0, np.zeros(10), u)[IX["psi_dot"]]
    kzz = 3 * 0.26 * (0.22 * math.sin(math.radians(65.5)) / 0.1) ** 2
    assert psi_ddot == pytest.approx(-(0.22 / 0.1) / (1.08 + kzz), rel=1e-12)
    assert psi_ddot == pytest.approx(-0.52307, abs=1e-5)


def test_reference_needs_three_omniwheels():
    with pytest.raises(BallbotInputError, match="three omniwheels"):
        pr.PhamParameters.from_robot("lotfiani-cmu-ballbot")
