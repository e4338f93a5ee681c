"""The planar model (ballbot.models.planar): derivation against Pham et al. 2018 eq. (7)-(8),
an independent SymPy mechanics derivation, and the physics (energy, symmetry, friction)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from ballbot.drives import pham_motor_torque_matrix, wheel_speed_matrix
from ballbot.models import pham_reference as pr
from ballbot.models import planar
from ballbot.models.states import IX, N_X, STATE
from ballbot.params import DirectDrive, Friction
from ballbot.robotfile import load_robot

SYM = planar.parameter_symbols()
COORD = planar.coordinate_symbols()


def pham_substitutions() -> tuple[pr.PhamParameters, dict]:
    """Pham's symbols, and K_xx, K_yy, K_zz of Pham's three-wheel drive in terms of them."""
    p = pr.PhamParameters.symbolic()
    return p, {
        SYM["K_xx"]: sp.Rational(3, 2) * p.I_w * (p.r_k * sp.cos(p.alpha) / p.r_w) ** 2,
        SYM["K_yy"]: sp.Rational(3, 2) * p.I_w * (p.r_k * sp.cos(p.alpha) / p.r_w) ** 2,
        SYM["K_zz"]: 3 * p.I_w * (p.r_k * sp.sin(p.alpha) / p.r_w) ** 2,
    }


def is_zero(expr) -> bool:
    return sp.simplify(expr) == 0


def frictionless(robot):
    return robot.with_changes(friction=Friction())


def with_friction(robot, b_g=2.0, d_g=1.5, b_b=0.3, d_b=0.2, v_s=1e-3):
    return robot.with_changes(friction=Friction(b_g, d_g, b_b, d_b, v_s))


# ---------------------------------------------------------------------------------------------
# Symbolic: the derivation reproduces Pham's eq. (7) and (8), corrected per errata D1-D3, D20
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("plane", ["yz", "xz"])
def test_derived_M_C_G_Q_equal_pham_eq7_eq8_symbolically(plane):
    # Source: Pham et al. 2018 eq. (7) (y-z) and (8) (x-z); G per errata D2/D3; Q per D20 with
    # T_x = -(r_k/r_w) tau_x, T_y = -(r_k/r_w) tau_y. Exact: simplify(difference) == 0.
    p, subs = pham_substitutions()
    eqs = planar.derive_plane(plane)
    angle, angle_dot = eqs.q[1], eqs.qd[1]
    if plane == "yz":
        ref_m, ref_c = pr.mass_matrix_yz(p, angle), pr.coriolis_matrix_yz(p, angle, angle_dot)
        ref_g, ref_q = pr.gravity_vector_yz(p, angle), pr.input_vector_yz(p)
        printed_g = pr.gravity_vector_yz(p, angle, printed=True)
    else:
        ref_m, ref_c = pr.mass_matrix_xz(p, angle), pr.coriolis_matrix_xz(p, angle, angle_dot)
        ref_g, ref_q = pr.gravity_vector_xz(p, angle), pr.input_vector_xz(p)
        printed_g = pr.gravity_vector_xz(p, angle, printed=True)
    tau = sp.Symbol("tau_v", real=True)
    torque = -(p.r_k / p.r_w) * tau
    assert (eqs.M.subs(subs) - ref_m).applyfunc(sp.simplify) == sp.zeros(2, 2)
    assert (eqs.C - ref_c).applyfunc(sp.simplify) == sp.zeros(2, 2)
    assert (eqs.G - ref_g).applyfunc(sp.simplify) == sp.zeros(2, 1)
    assert (eqs.Q * torque - ref_q * tau).applyfunc(sp.simplify) == sp.zeros(2, 1)
    # The misprinted gravity vectors (D2: -m_a g / sin; D3: l missing) are not what we derive.
    assert not is_zero(eqs.G[1] - printed_g[1])


def test_derived_energies_equal_pham_sidebar():
    # Source: Pham et al. 2018 sidebar, T_x = T_kx + T_ax + T_wx (printed correctly) and
    # V_x = m_a g l cos(theta_x) per errata D1 (printed m_a g / cos theta_x). Exact.
    p, subs = pham_substitutions()
    eqs = planar.derive_plane("yz")
    (_, phi), (yd, phid) = eqs.q, eqs.qd
    assert is_zero(eqs.kinetic_energy.subs(subs) - pr.kinetic_energy_yz(p, yd, phi, phid))
    assert is_zero(eqs.potential_energy - pr.potential_energy_yz(p, phi))
    assert not is_zero(eqs.potential_energy - pr.potential_energy_yz(p, phi, printed=True))


@pytest.mark.parametrize("name", ["yz", "xz", "yaw", "yaw-free-spin"])
def test_manipulator_form_equals_euler_lagrange(name):
    # Self-consistency: M qdd + C qd + D + G - Q T equals d/dt dL/dqd - dL/dq + D - Q T
    # computed directly from L = T - V. Exact.
    eqs = planar.derive_yaw(name == "yaw-free-spin") if name.startswith("yaw") else \
        planar.derive_plane(name)
    assert (eqs.residual() - eqs.lagrange_residual()).applyfunc(sp.simplify) == \
        sp.zeros(len(eqs.q), 1)


@pytest.mark.parametrize("plane", ["yz", "xz"])
def test_derivation_equals_sympy_mechanics_lagranges_method(plane):
    # Independent engine: sympy.physics.mechanics frames, rigid bodies and LagrangesMethod for
    # the frictionless plane (ball, body, actuator spin 1/2 K omega_rel^2, torque T on the ball
    # and -T on the body). Mass matrix and forcing must agree exactly.
    import sympy.physics.mechanics as me

    s_, a_ = me.dynamicsymbols("s a")
    sd, ad = s_.diff(), a_.diff()
    r_k, l_ = SYM["r_k"], SYM["l"]
    n = me.ReferenceFrame("N")
    if plane == "yz":
        axis, along, sign, inertia, k_act = n.x, n.y, -1, SYM["I_x"], SYM["K_xx"]
        torque = COORD["T"][0]
    else:
        axis, along, sign, inertia, k_act = n.y, n.x, 1, SYM["I_y"], SYM["K_yy"]
        torque = COORD["T"][1]
    body_frame = n.orientnew("A", "Axis", (a_, axis))
    ball_frame = n.orientnew("K", "Axis", (sign * s_ / r_k, axis))
    centre = me.Point("O")
    centre.set_vel(n, sd * along)
    com = centre.locatenew("P", l_ * body_frame.z)
    com.v2pt_theory(centre, n, body_frame)
    ib = SYM["I_k"]
    ball = me.RigidBody("ball", centre, ball_frame, SYM["m_k"],
                        (me.inertia(ball_frame, ib, ib, ib), centre))
    body = me.RigidBody("body", com, body_frame, SYM["m_a"],
                        (me.inertia(body_frame, inertia, inertia, inertia), com))
    body.potential_energy = SYM["m_a"] * SYM["g"] * me.dot(com.pos_from(centre), n.z)
    omega_rel = me.dot(ball_frame.ang_vel_in(n) - body_frame.ang_vel_in(n), axis)
    lag = me.Lagrangian(n, ball, body) + k_act * omega_rel**2 / 2
    lm = me.LagrangesMethod(lag, [s_, a_], forcelist=[(ball_frame, torque * axis),
                                                      (body_frame, -torque * axis)], frame=n)
    lm.form_lagranges_equations()
    eqs = planar.derive_plane(plane)
    to_plain = {sd: eqs.qd[0], ad: eqs.qd[1], s_: eqs.q[0], a_: eqs.q[1]}
    mm = me.msubs(lm.mass_matrix, to_plain)
    forcing = me.msubs(lm.forcing, to_plain)
    zero_friction = {SYM[k]: 0 for k in ("b_g", "d_g", "b_b", "d_b")}
    assert (mm - eqs.M).applyfunc(sp.simplify) == sp.zeros(2, 2)
    assert (forcing - eqs.forcing().subs(zero_friction)).applyfunc(sp.simplify) == sp.zeros(2, 1)


def test_manipulator_form_assembly_and_input_matrix():
    # The 5-DOF Q is J_rel^T (omega_rel = J_rel q_dot, the brief's convention); the assembled M
    # is block diagonal over (x, theta), (y, phi), psi. Exact.
    form = planar.manipulator_form()
    r_k = SYM["r_k"]
    expected_q = sp.Matrix([[0, 1 / r_k, 0], [-1 / r_k, 0, 0], [-1, 0, 0], [0, -1, 0],
                            [0, 0, -1]])
    assert form.Q == expected_q
    np.testing.assert_array_equal(
        np.array(expected_q.subs(r_k, 0.25), dtype=float), planar.omega_rel_jacobian(0.25).T
    )
    coupled = {(0, 3), (3, 0), (1, 2), (2, 1)}
    for i in range(5):
        for j in range(5):
            if i != j and (i, j) not in coupled:
                assert form.M[i, j] == 0


def test_actuator_inertia_reproduces_pham_wheel_energy(pham):
    # Pham sidebar T_wx = 3 I_w cos^2(alpha) / (4 r_w^2) (y_dot + r_k theta_dot)^2, i.e.
    # K_xx = 3/2 I_w (r_k cos a / r_w)^2; errata D18: K_zz = 3 I_w (r_k sin a / r_w)^2. The
    # off-diagonal entries vanish for three wheels at 120 deg. Rounding only (1e-12).
    k = planar.actuator_inertia_matrix(pham)
    a, iw, rk, rw = pham.drive.zenith_angle, pham.drive.wheel_inertia, 0.22, 0.1
    np.testing.assert_allclose(np.diag(k), [1.5 * iw * (rk * math.cos(a) / rw) ** 2] * 2
                               + [3 * iw * (rk * math.sin(a) / rw) ** 2], rtol=1e-12)
    assert np.abs(k - np.diag(np.diag(k))).max() < 1e-12


# ---------------------------------------------------------------------------------------------
# Numeric plant
# ---------------------------------------------------------------------------------------------


def test_import_derives_nothing():
    # Importing the model (and the package) must not import SymPy, let alone derive.
    code = ("import sys, ballbot, ballbot.models.planar, ballbot.models.pham_reference; "
            "assert 'sympy' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_generated_code_equals_symbolic_model(pham):
    # The cached scalar code (codegen) against the symbolic manipulator form evaluated by SymPy
    # at random states, torques and external forces: M, forcing and energy to 1e-12 relative
    # (rounding of two evaluation orders).
    plant = planar.PlanarPlant(with_friction(pham))
    form = planar.manipulator_form()
    c = planar.coordinate_symbols()
    subs_p = {planar.parameter_symbols()[k]: v for k, v in plant.parameters.items()}
    forcing = form.forcing()
    rng = np.random.default_rng(7)
    for _ in range(3):
        x, torque, q_ext = rng.normal(scale=0.5, size=N_X), rng.normal(size=3), rng.normal(size=5)
        subs = dict(subs_p)
        subs.update(zip(c["q"] + c["qd"], x, strict=True))
        subs.update(zip(c["T"], torque, strict=True))
        subs.update(zip(c["Q_ext"], q_ext, strict=True))
        m_sym = np.array(form.M.subs(subs).evalf(), dtype=float)
        f_sym = np.array(forcing.subs(subs).evalf(), dtype=float).ravel()
        e_sym = float((form.kinetic_energy + form.potential_energy).subs(subs).evalf())
        np.testing.assert_allclose(plant.mass_matrix(x), m_sym, rtol=1e-12, atol=1e-14)
        b = plant._blocks(x, list(torque), q_ext)
        f_num = np.zeros(5)
        for k, name in enumerate(("xz", "yz")):
            f_num[list(planar.PLANE_COORDINATES[name])] = b[5 * k + 3: 5 * k + 5]
        f_num[4] = b[11]
        np.testing.assert_allclose(f_num, f_sym, rtol=1e-12, atol=1e-12)
        assert plant.energy(x) == pytest.approx(e_sym, rel=1e-12)


def test_generated_code_is_cached_on_disk(tmp_path, monkeypatch):
    # A fresh cache directory: the first use derives and writes the module, a new process (here:
    # cleared in-memory caches) imports it from disk without deriving, with identical results.
    from ballbot.models import codegen

    monkeypatch.setenv(codegen.ENV_CACHE_DIR, str(tmp_path))
    codegen.clear_memory_cache()
    planar._numeric.cache_clear()
    try:
        x, u = np.full(N_X, 0.1), np.ones(3)
        generated, loaded = codegen.STATS.generated, codegen.STATS.loaded_from_disk
        first = planar.PlanarPlant(load_robot("pham-ball-segway")).dynamics(0.0, x, u)
        assert codegen.STATS.generated == generated + 1
        assert [p.name.split("_")[0] for p in tmp_path.glob("*.py")] == ["planar"]
        codegen.clear_memory_cache()
        planar._numeric.cache_clear()
        again = planar.PlanarPlant(load_robot("pham-ball-segway")).dynamics(0.0, x, u)
        assert codegen.STATS.loaded_from_disk == loaded + 1
        assert codegen.STATS.generated == generated + 1
        np.testing.assert_array_equal(first, again)
    finally:
        codegen.clear_memory_cache()
        planar._numeric.cache_clear()


def test_plant_interface(builtin_robot):
    plant = planar.PlanarPlant(builtin_robot)
    assert plant.name == "planar"
    assert plant.state == STATE
    assert len(plant.inputs) == builtin_robot.drive.n_actuators
    assert plant.input_matrix().shape == (5, len(plant.inputs))
    x = np.zeros(N_X)
    assert plant.dynamics(0.0, x, np.zeros(len(plant.inputs))).shape == (N_X,)


def test_direct_drive_inputs_are_ball_torques(pham):
    plant = planar.PlanarPlant(pham.with_changes(drive=DirectDrive()))
    assert [s.name for s in plant.inputs] == ["T_x", "T_y", "T_z"]
    assert plant.parameters["K_xx"] == plant.parameters["K_zz"] == 0.0


def test_zero_acceleration_at_upright_equilibrium(builtin_robot):
    # Upright at rest with zero torque is an equilibrium, with and without friction. Exact.
    for robot in (frictionless(builtin_robot), with_friction(builtin_robot)):
        plant = planar.PlanarPlant(robot)
        xdot = plant.dynamics(0.0, np.zeros(N_X), np.zeros(len(plant.inputs)))
        assert np.all(xdot == 0.0)


def test_dynamics_equals_manipulator_form(pham):
    # M qdd + h = B u + q_ext, with M, h, B from the plant's own accessors; rounding (1e-10).
    plant = planar.PlanarPlant(with_friction(pham))
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rng.normal(scale=0.5, size=N_X)
        u, q_ext = rng.normal(size=3), rng.normal(size=5)
        qdd = plant.dynamics(0.0, x, u, q_ext)[5:]
        lhs = plant.mass_matrix(x) @ qdd + plant.bias(x)
        np.testing.assert_allclose(lhs, plant.input_matrix(x) @ u + q_ext, rtol=1e-10,
                                   atol=1e-10)
        np.testing.assert_array_equal(plant.dynamics(0.0, x, u)[:5], x[5:])


def test_input_matrix_power_balance(builtin_robot):
    # Virtual power: q_dot . (B tau) = sum_i psi_dot_i tau_i with psi_dot = W omega_rel and
    # omega_rel = J_rel q_dot (drives module). Rounding (1e-12).
    plant = planar.PlanarPlant(builtin_robot)
    w = wheel_speed_matrix(builtin_robot.drive, builtin_robot.ball.radius)
    rng = np.random.default_rng(2)
    qd, tau = rng.normal(size=5), rng.normal(size=len(plant.inputs))
    omega_rel = planar.omega_rel_jacobian(builtin_robot.ball.radius) @ qd
    assert qd @ plant.input_matrix() @ tau == pytest.approx((w @ omega_rel) @ tau, rel=1e-12)


def test_pham_virtual_torques_give_pham_generalised_forces(pham):
    # Pham eq. (7)/(8): Q_x = [1/r_w, r_k/r_w] tau_x on (y_k, theta_x), Q_y = [-1/r_w, r_k/r_w]
    # tau_y on (x_k, theta_y), through eq. (20) (drives.pham_motor_torque_matrix, errata D20).
    # Yaw: Q_psi = -T_z = -(r_k/r_w) tau_z. Rounding (1e-12).
    plant = planar.PlanarPlant(pham)
    bv = plant.input_matrix() @ pham_motor_torque_matrix(pham)
    rk, rw = 0.22, 0.1
    expected = np.zeros((5, 3))
    expected[IX["y"], 0], expected[IX["phi"], 0] = 1 / rw, rk / rw
    expected[IX["x"], 1], expected[IX["theta"], 1] = -1 / rw, rk / rw
    expected[IX["psi"], 2] = -rk / rw
    np.testing.assert_allclose(bv, expected, atol=1e-12)


def state_strategy(scale_angle=1.0, scale_rate=2.0):
    angle = st.floats(-scale_angle, scale_angle)
    rate = st.floats(-scale_rate, scale_rate)
    return st.tuples(st.floats(-3, 3), st.floats(-3, 3), angle, angle, st.floats(-3, 3),
                     rate, rate, rate, rate, rate).map(np.array)


@settings(max_examples=40, deadline=None)
@given(x=state_strategy())
def test_mirror_symmetry(x):
    # Reflection y -> -y (phi -> -phi) mirrors the y-z accelerations and leaves the others; the
    # same for x -> -x (theta -> -theta) and psi_dot -> -psi_dot. Friction included (odd).
    # Zero input for the motor inputs; with a direct drive T_x -> -T_x. Exact up to rounding.
    robot = with_friction(load_robot("pham-ball-segway"), v_s=0.05)
    for drive_robot, u in ((robot, np.zeros(3)),
                           (robot.with_changes(drive=DirectDrive()), np.array([3.0, -2.0, 1.0]))):
        plant = planar.PlanarPlant(drive_robot)
        f = plant.dynamics(0.0, x, u)
        for coords, torque in ((("y", "phi"), 0), (("x", "theta"), 1), (("psi",), 2)):
            flip = np.ones(N_X)
            for c in coords:
                flip[IX[c]] = flip[IX[c + "_dot"]] = -1.0
            u_m = u.copy()
            if drive_robot.drive.kind == "direct":
                u_m[torque] = -u_m[torque]
            else:
                u_m = u_m * 0.0
            np.testing.assert_allclose(plant.dynamics(0.0, flip * x, u_m), flip * f,
                                       rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["pham-ball-segway", "bonci-ballbot", "zhou-hong-ballbot",
                                  "lotfiani-cmu-ballbot"])
def test_energy_conserved_without_friction_and_input(name):
    # Frictionless, no input: E = T + V constant. DOP853 with rtol = 1e-10 over 5 s from a
    # 10 deg tilt with velocities (the body falls and swings through); brief's bound 1e-8.
    plant = planar.PlanarPlant(frictionless(load_robot(name)))
    u = np.zeros(len(plant.inputs))
    x0 = np.array([0.0, 0.0, math.radians(10), math.radians(-6), 0.0,
                   0.3, -0.2, 0.4, 0.1, 0.5])
    sol = solve_ivp(lambda t, x: plant.dynamics(t, x, u), (0.0, 5.0), x0, method="DOP853",
                    rtol=1e-10, atol=1e-10, dense_output=False, t_eval=np.linspace(0, 5, 201))
    assert sol.success
    energy = np.array([plant.energy(x) for x in sol.y.T])
    assert np.abs(energy - energy[0]).max() / abs(energy[0]) < 1e-8
    assert abs(sol.y[IX["phi"]]).max() > 1.0  # it did fall: the test covers large angles


def test_energy_at_rest_and_kinetic_part(pham):
    # Upright at rest: V = 2 m_a g l (one m_a g l cos per tilting plane), T = 0.
    plant = planar.PlanarPlant(pham)
    assert plant.energy(np.zeros(N_X)) == pytest.approx(2 * 68.0 * 9.81 * 0.38, rel=1e-14)
    x = np.zeros(N_X)
    x[IX["x_dot"]] = 1.0
    m11 = plant.mass_matrix(x)[0, 0]
    assert plant.energy(x) - plant.energy(np.zeros(N_X)) == pytest.approx(m11 / 2, rel=1e-14)


@settings(max_examples=30, deadline=None)
@given(x=state_strategy())
def test_friction_power_is_dissipative(x):
    # dE/dt along the flow (central difference of E) equals the friction power q_dot . Q_f,
    # which is <= 0 (viscous and smoothed Coulomb both oppose their velocity). Zero input.
    # Tolerance: central-difference error, 1e-6 relative.
    robot = load_robot("pham-ball-segway")
    plant, ideal = planar.PlanarPlant(with_friction(robot)), planar.PlanarPlant(robot)
    u = np.zeros(3)
    f = plant.dynamics(0.0, x, u)
    h = 1e-6
    de_dt = (plant.energy(x + h * f) - plant.energy(x - h * f)) / (2 * h)
    power = -x[5:] @ (plant.bias(x) - ideal.bias(x))  # bias difference = D(q_dot)
    assert power <= 0.0
    assert de_dt == pytest.approx(power, rel=1e-6, abs=1e-6)


def test_viscous_friction_dissipates_energy_along_trajectory(pham):
    # With viscous friction only, E(t) is non-increasing along a solution (rtol 1e-10 solver,
    # allowed rise 1e-9 J between samples) and loses a sizeable part of its kinetic energy.
    plant = planar.PlanarPlant(pham.with_changes(friction=Friction(ball_ground_viscous=20.0,
                                                                   ball_body_viscous=5.0)))
    x0 = np.zeros(N_X)
    x0[IX["phi"]], x0[IX["y_dot"]], x0[IX["theta_dot"]], x0[IX["psi_dot"]] = 0.1, 0.5, 0.3, 1.0
    sol = solve_ivp(lambda t, x: plant.dynamics(t, x, np.zeros(3)), (0, 2.0), x0,
                    method="DOP853", rtol=1e-10, atol=1e-10, t_eval=np.linspace(0, 2.0, 101))
    energy = np.array([plant.energy(x) for x in sol.y.T])
    assert np.all(np.diff(energy) <= 1e-9)
    assert energy[-1] < energy[0] - 1.0


def test_coulomb_smoothing_limits(pham):
    # coulomb(): d tanh(v / v_s) -> d sign(v) for |v| >> v_s (tanh(10) = 1 - 4e-9) and slope
    # d / v_s at rest; the plant's linearisation at rest therefore sees Coulomb friction as a
    # viscous coefficient d / v_s (1e-12 relative).
    assert planar.coulomb(10e-3, 2.0, 1e-3) == pytest.approx(2.0, rel=1e-8)
    assert planar.coulomb(-10e-3, 2.0, 1e-3) == pytest.approx(-2.0, rel=1e-8)
    slope = (planar.coulomb(1e-9, 2.0, 1e-3) - planar.coulomb(-1e-9, 2.0, 1e-3)) / 2e-9
    assert slope == pytest.approx(2.0 / 1e-3, rel=1e-6)
    coul = planar.PlanarPlant(pham.with_changes(friction=Friction(
        ball_ground_coulomb=0.4, ball_body_coulomb=0.05, smoothing_velocity=0.01)))
    visc = planar.PlanarPlant(pham.with_changes(friction=Friction(
        ball_ground_viscous=40.0, ball_body_viscous=5.0)))
    np.testing.assert_allclose(coul.linearize().A, visc.linearize().A, rtol=1e-12, atol=1e-12)


def test_external_vertical_force_at_com_acts_like_extra_gravity(pham):
    # A downward force m_a dg at the body's centre of mass (height l) is exactly gravity g + dg
    # on the body (the decoupled model counts vertical forces in both tilting planes, as it does
    # gravity). Checks the F_z terms of external_generalized_force; rounding (1e-12).
    plant = planar.PlanarPlant(pham)
    heavier = planar.PlanarPlant(pham.with_changes(gravity=9.81 + 2.0))
    x = np.array([0.1, -0.2, 0.3, -0.25, 0.5, 0.2, 0.1, -0.3, 0.4, 0.2])
    q_ext = plant.external_generalized_force(x, np.array([0.0, 0.0, -68.0 * 2.0]), 0.38,
                                             np.zeros(3))
    np.testing.assert_allclose(plant.dynamics(0, x, np.zeros(3), q_ext),
                               heavier.dynamics(0, x, np.zeros(3)), rtol=1e-12, atol=1e-12)


def test_external_horizontal_push_signs(pham):
    # A push along +y on the body above the ball tilts its top towards +y, i.e. phi_ddot < 0
    # (phi > 0 tilts the top towards -y); along +x, theta_ddot > 0. A torque M_z turns psi.
    plant = planar.PlanarPlant(pham)
    x = np.zeros(N_X)
    qy = plant.external_generalized_force(x, np.array([0.0, 50.0, 0.0]), 1.0, np.zeros(3))
    qx = plant.external_generalized_force(x, np.array([50.0, 0.0, 0.0]), 1.0, np.zeros(3))
    qz = plant.external_generalized_force(x, np.zeros(3), 0.0, np.array([0.0, 0.0, 2.0]))
    np.testing.assert_array_equal(qy, [0.0, 50.0, -50.0, 0.0, 0.0])
    assert plant.dynamics(0, x, np.zeros(3), qy)[IX["phi_dot"]] < 0
    assert plant.dynamics(0, x, np.zeros(3), qx)[IX["theta_dot"]] > 0
    assert plant.dynamics(0, x, np.zeros(3), qz)[IX["psi_dot"]] == pytest.approx(
        2.0 / (1.08 + plant.parameters["K_zz"]), rel=1e-12)
