"""Newton-Euler 3D model: agreement with the Kane model, energy, reactions, Bonci's kinematics."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ballbot.models.newton_euler import NewtonEulerBallbot, euler_rate_matrix, rotation
from ballbot.models.planar import PlanarPlant
from ballbot.models.threed import Ballbot3D
from ballbot.params import Friction, OmniwheelDrive, RobotParams
from ballbot.robotfile import builtin_robot_names, load_robot


def four_wheel_robot() -> RobotParams:
    """A 4-omniwheel robot with every term switched on: uneven azimuths, products of inertia,
    wheel inertia and all four friction laws."""
    base = load_robot("pham-ball-segway")
    return replace(
        base,
        name="four-wheel-test",
        body=replace(base.body, inertia=(9.0, 11.0, 3.0), products_of_inertia=(0.3, -0.2, 0.1)),
        drive=OmniwheelDrive(zenith_angle=math.radians(50.0),
                             azimuths=tuple(math.radians(a) for a in (10, 95, 190, 280)),
                             wheel_radius=0.08, wheel_inertia=0.05),
        friction=Friction(ball_ground_viscous=1.3, ball_ground_coulomb=2.0,
                          ball_body_viscous=0.7, ball_body_coulomb=0.4, smoothing_velocity=0.05),
    )


ROBOTS = [*builtin_robot_names(), "four-wheel-test"]


def robot_by_name(name: str) -> RobotParams:
    return four_wheel_robot() if name == "four-wheel-test" else load_robot(name)


def random_cases(n_u: int, count: int, seed: int):
    """Random states (angles up to about 1 rad, |theta| < 1.2), torques and q_ext."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        x = rng.normal(size=10) * np.array([1, 1, 0.6, 0.4, 2, 1, 1, 1, 1, 1])
        yield x, rng.normal(size=n_u) * 3.0, rng.normal(size=5) * 2.0


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


# --------------------------------------------------------------------------------------------
# Against the Lagrangian (Kane) 3D model


@pytest.mark.parametrize("wheel_inertia", ["as-given", "zero"])
@pytest.mark.parametrize("name", ROBOTS)
def test_accelerations_match_ballbot3d(name, wheel_inertia):
    # Independent derivations of the same model: Newton-Euler with reactions vs Kane's method
    # (ballbot.models.threed); they agree to rounding. Required: 1e-9 relative.
    robot = robot_by_name(name)
    if wheel_inertia == "zero":
        from ballbot.models.bonci_reference import without_wheel_inertia

        robot = without_wheel_inertia(robot)
    ne = NewtonEulerBallbot(robot)
    kane = Ballbot3D(robot)
    for x, u, q_ext in random_cases(len(ne.inputs), 8, seed=11):
        assert rel_err(ne.accelerations(x, u), kane.dynamics(0.0, x, u)[5:]) < 1e-9
        assert rel_err(ne.dynamics(0.0, x, u, q_ext), kane.dynamics(0.0, x, u, q_ext)) < 1e-9
        assert ne.energy(x) == pytest.approx(kane.energy(x), rel=1e-12, abs=1e-9)


@pytest.mark.parametrize("name", ROBOTS)
def test_external_generalized_force_matches_ballbot3d(name):
    # Q = J_h^T F + J_w^T M from two derivations; exact to rounding (1e-12 relative).
    robot = robot_by_name(name)
    ne, kane = NewtonEulerBallbot(robot), Ballbot3D(robot)
    rng = np.random.default_rng(4)
    for x, _, _ in random_cases(len(ne.inputs), 5, seed=5):
        f, m, h = rng.normal(size=3) * 10, rng.normal(size=3), float(rng.uniform(0, 1.5))
        np.testing.assert_allclose(ne.external_generalized_force(x, f, h, m),
                                   kane.external_generalized_force(x, f, h, m),
                                   rtol=1e-12, atol=1e-12 * np.abs(f).max() * (1 + h))


def test_jacobians_match_ballbot3d():
    # Complex-step Jacobians of the NE model vs Ballbot3D's analytic ones, at a general point
    # (1e-9 relative to the largest entry).
    robot = four_wheel_robot()
    ne, kane = NewtonEulerBallbot(robot), Ballbot3D(robot)
    x0, u0, _ = next(random_cases(4, 1, seed=2))
    a_ne, b_ne = ne.jacobians(x0, u0)
    a_k, b_k = kane.jacobians(x0, u0)
    assert rel_err(a_ne, a_k) < 1e-9
    assert rel_err(b_ne, b_k) < 1e-9


def test_matches_planar_model_in_a_vertical_plane():
    # Motion in the x-z plane at psi = 0 is exactly Pham's planar model (symmetric drive, no
    # products of inertia): an independent check that needs no 3D Lagrangian. 1e-9 relative.
    robot = load_robot("pham-ball-segway")
    ne, pl = NewtonEulerBallbot(robot), PlanarPlant(robot)
    rng = np.random.default_rng(8)
    for _ in range(5):
        x = np.zeros(10)
        x[[0, 3, 5, 8]] = rng.normal(size=4)
        # motor torques whose drive torque lies in the plane: T_x = T_z = 0
        null = np.linalg.svd(ne.wheel_speed_matrix.T[[0, 2]])[2][-1]
        u = null * rng.normal() * 5
        got = ne.accelerations(x, u)
        want = pl.dynamics(0.0, x, u)[5:]
        assert rel_err(got, want) < 1e-9
        assert abs(got[1]) < 1e-12 and abs(got[2]) < 1e-12 and abs(got[4]) < 1e-12


# --------------------------------------------------------------------------------------------
# Energy


@pytest.mark.parametrize("name", ["bonci-ballbot", "pham-ball-segway"])
def test_energy_conserved_without_friction_and_input(name):
    # Frictionless, unforced: E is a constant of motion. DOP853 at rtol = atol = 1e-11 over
    # 5 s from a 20 deg roll tilt with 1 rad/s yaw rate (and a ball velocity): drift < 1e-8 J.
    # (Pham's robot has large wheel inertia, 0.26 kg m^2, so the rotor terms are tested too.)
    robot = replace(load_robot(name), friction=Friction())
    ne = NewtonEulerBallbot(robot)
    x0 = np.zeros(10)
    x0[2], x0[9], x0[5] = math.radians(20.0), 1.0, 0.2
    u = np.zeros(len(ne.inputs))
    sol = solve_ivp(lambda t, x: ne.dynamics(t, x, u), (0.0, 5.0), x0, method="DOP853",
                    rtol=1e-11, atol=1e-11)
    assert sol.success
    energy = np.array([ne.energy(x) for x in sol.y.T])
    assert np.max(np.abs(energy - energy[0])) < 1e-8
    assert np.max(np.abs(sol.y[2])) > 1.0  # it really fell: the test is not trivial


# --------------------------------------------------------------------------------------------
# Reactions


@pytest.mark.parametrize("name", builtin_robot_names())
def test_reactions_at_rest_upright(name):
    # Statics: the ground carries the whole weight (m_b + m_p) g, with no horizontal force and
    # no pivot torque; the ball carries the body's weight m_p g (1e-12 relative). This is
    # errata A6: with Bonci's printed weight G_P in the ball's force balance the normal force
    # would be 2 m_p g.
    robot = load_robot(name)
    ne = NewtonEulerBallbot(robot)
    rx = ne.reactions(np.zeros(10), np.zeros(len(ne.inputs)))
    w = robot.total_mass * robot.gravity
    assert rx["ground_normal_force"] == pytest.approx(w, rel=1e-12)
    assert np.all(np.abs(rx["ground_tangential_force"]) < 1e-12 * w)
    assert rx["ground_friction_ratio"] < 1e-12
    assert abs(rx["ground_pivot_torque"]) < 1e-12 * w
    np.testing.assert_allclose(rx["ball_body_force"],
                               [0.0, 0.0, robot.body.mass * robot.gravity],
                               rtol=1e-12, atol=1e-12 * w)
    assert rx["ground_normal_force"] != pytest.approx(2 * robot.body.mass * robot.gravity)
    if isinstance(robot.drive, OmniwheelDrive):
        # Symmetric wheels share the body weight: N_i = m_p g / (n cos(alpha)); no drive force.
        n, a = robot.drive.n_actuators, robot.drive.zenith_angle
        np.testing.assert_allclose(rx["wheel_normal_forces"],
                                   robot.body.mass * robot.gravity / (n * math.cos(a)),
                                   rtol=1e-12)
        assert np.all(np.abs(rx["wheel_tangential_forces"]) < 1e-12 * w)


@pytest.mark.parametrize("name", ROBOTS)
def test_reactions_satisfy_momentum_balance_of_the_whole_robot(name):
    # Newton's law for ball + body: ground force + external force + weight = m_b a_c + m_p a_p,
    # the internal R_v cancelling; and Euler's law for the ball alone about the contact point's
    # vertical (pivot torque + drive torque z = 0 since the ball does not spin). 1e-9 relative.
    robot = robot_by_name(name)
    ne = NewtonEulerBallbot(robot)
    rng = np.random.default_rng(3)
    for x, u, _ in random_cases(len(ne.inputs), 5, seed=7):
        f, h = rng.normal(size=3) * 20, float(rng.uniform(0, 1))
        rx = ne.reactions(x, u, force=f, height=h)
        qdd = rx["q_ddot"]
        # body centre-of-mass acceleration a_p = a_c + alpha x rho + omega x (omega x rho),
        # alpha = E q_ddot + E_dot q_dot with E_dot by a complex step in time (exact)
        rmat = rotation(*x[2:5])
        e = euler_rate_matrix(x[3], x[4])
        omega = e @ x[7:10]
        step = 1e-30
        e_dot = euler_rate_matrix(x[3] + 1j * step * x[8], x[4] + 1j * step * x[9]).imag / step
        alpha = e @ qdd[2:] + e_dot @ x[7:10]
        rho = rmat @ np.array([0.0, 0.0, robot.body.com_height])
        a_c = np.array([qdd[0], qdd[1], 0.0])
        a_p = a_c + np.cross(alpha, rho) + np.cross(omega, np.cross(omega, rho))
        weight = np.array([0.0, 0.0, -robot.total_mass * robot.gravity])
        lhs = rx["ground_force"] + f + weight
        rhs = robot.ball.mass * a_c + robot.body.mass * a_p
        scale = robot.total_mass * (robot.gravity + np.abs(a_p).max())
        assert np.max(np.abs(lhs - rhs)) < 1e-9 * scale
        assert abs(rx["ground_pivot_torque"] + rx["drive_torque"][2]
                   + (rmat @ _ball_body_friction(ne, x))[2]) < 1e-9 * scale


def _ball_body_friction(ne: NewtonEulerBallbot, x: np.ndarray) -> np.ndarray:
    kin = ne._kinematics(np.asarray(x, dtype=float))
    return ne._friction(np.asarray(x, dtype=float), kin["omega_rel"])[1]


def test_physical_push_equals_its_generalised_force():
    # A force on the body gives the same accelerations as its generalised force
    # (external_generalized_force), and a vertical push at the ball centre changes the ground
    # normal force by exactly the push but no acceleration (1e-12 relative).
    robot = four_wheel_robot()
    ne = NewtonEulerBallbot(robot)
    rng = np.random.default_rng(9)
    for x, u, _ in random_cases(4, 4, seed=3):
        f, m, h = rng.normal(size=3) * 30, rng.normal(size=3) * 3, 0.9
        a_phys = ne.reactions(x, u, force=f, height=h, torque=m)["q_ddot"]
        a_gen = ne.accelerations(x, u, ne.external_generalized_force(x, f, h, m))
        assert rel_err(a_phys, a_gen) < 1e-12
    x = np.zeros(10)
    down = ne.reactions(x, np.zeros(4), force=np.array([0.0, 0.0, -100.0]))
    rest = ne.reactions(x, np.zeros(4))
    assert down["ground_normal_force"] - rest["ground_normal_force"] == pytest.approx(100.0,
                                                                                      rel=1e-12)
    assert np.all(np.abs(down["q_ddot"]) < 1e-12)


def test_friction_cone_ratio_grows_with_a_horizontal_push():
    # A horizontal push at the body's centre of mass, upright at rest: the ground's tangential
    # force grows with the push while the normal force stays near (m_b + m_p) g, so the cone
    # ratio |F_t| / F_n grows monotonically and the margin mu N - |F_t| shrinks.
    robot = load_robot("bonci-ballbot")
    ne = NewtonEulerBallbot(robot)
    x, u = np.zeros(10), np.zeros(3)
    h = robot.body.com_height
    pushes = [0.0, 1.0, 5.0, 10.0, 20.0]
    ratios = [ne.reactions(x, u, force=np.array([p, 0.0, 0.0]), height=h)
              ["ground_friction_ratio"] for p in pushes]
    assert ratios[0] < 1e-12
    assert all(b > a for a, b in zip(ratios, ratios[1:], strict=False))
    margins = [ne.friction_cone_margin(x, u, mu=0.5, q_ext=ne.external_generalized_force(
        x, np.array([p, 0.0, 0.0]), h, np.zeros(3)))["ground"] for p in pushes]
    assert all(b < a for a, b in zip(margins, margins[1:], strict=False))
    assert margins[0] == pytest.approx(0.5 * robot.total_mass * robot.gravity, rel=1e-12)


def test_wheel_contact_forces_rebuild_the_ball_body_force():
    # The wheel forces (normal N_i towards the centre, driving F_i along u_i) add up to the
    # body's force on the ball, -R^T R_v, and their moments to the drive torque W^T s; with no
    # wheel inertia F_i = tau_i / r_w (1e-12 relative).
    from ballbot.drives import contact_geometry

    for robot in (load_robot("bonci-ballbot"), four_wheel_robot()):
        ne = NewtonEulerBallbot(robot)
        pts, dirs = contact_geometry(robot.drive, robot.ball.radius)
        for x, u, _ in random_cases(len(ne.inputs), 4, seed=1):
            rx = ne.reactions(x, u)
            rmat = rotation(*x[2:5])
            n_i, f_i = rx["wheel_normal_forces"], rx["wheel_tangential_forces"]
            on_ball = -(pts / robot.ball.radius).T @ n_i + dirs.T @ f_i
            np.testing.assert_allclose(on_ball, -rmat.T @ rx["ball_body_force"], rtol=1e-12,
                                       atol=1e-12 * np.abs(rx["ball_body_force"]).max())
            moment = np.cross(pts, dirs * f_i[:, None]).sum(axis=0)
            np.testing.assert_allclose(rmat @ moment, rx["drive_torque"], rtol=1e-10,
                                       atol=1e-12 * (1 + np.abs(u).max()))
        bare = NewtonEulerBallbot(replace(robot, drive=replace(robot.drive, wheel_inertia=0.0)))
        x, u, _ = next(random_cases(len(ne.inputs), 1, seed=6))
        np.testing.assert_allclose(bare.reactions(x, u)["wheel_tangential_forces"],
                                   u / robot.drive.wheel_radius, rtol=1e-12)


def test_friction_cone_margin_at_the_wheels():
    # Upright at rest, a motor torque on wheel 1 only: that wheel's driving force is
    # tau / r_w - I_a psi_ddot / r_w, its margin mu N - |F| falls below the idle wheels'.
    robot = load_robot("bonci-ballbot")
    ne = NewtonEulerBallbot(robot)
    x = np.zeros(10)
    idle = ne.friction_cone_margin(x, np.zeros(3), mu=0.8)
    pushed = ne.friction_cone_margin(x, np.array([0.5, 0.0, 0.0]), mu=0.8)
    assert np.all(idle["wheels"] > 0)
    assert pushed["wheels"][0] < idle["wheels"][0]
    assert ne.friction_cone_margin(x, np.zeros(3), mu=0.8, wheel_mu=0.0)["wheels"] \
        == pytest.approx(np.zeros(3), abs=1e-12)
    mouse = NewtonEulerBallbot(load_robot("lotfiani-cmu-ballbot"))
    assert mouse.friction_cone_margin(x, np.zeros(2), mu=0.8)["wheels"] is None


# --------------------------------------------------------------------------------------------
# Bonci's kinematics (errata A3, A4)


def test_euler_rate_matrix_is_bonci_eq7_corrected():
    # errata A3: T_Theta^-1 maps body rates [p, q, r] to Euler rates; its third row is
    # [0, S_phi / C_theta, C_phi / C_theta] (printed: .../C_phi). 1e-12.
    rng = np.random.default_rng(0)
    for phi, theta, psi in rng.uniform(-1.2, 1.2, size=(5, 3)):
        body_rates = rotation(phi, theta, psi).T @ euler_rate_matrix(theta, psi)
        t_inv = np.linalg.inv(body_rates)
        sf, cf, tt, ct = math.sin(phi), math.cos(phi), math.tan(theta), math.cos(theta)
        bonci = np.array([[1, sf * tt, cf * tt], [0, cf, -sf], [0, sf / ct, cf / ct]])
        np.testing.assert_allclose(t_inv, bonci, rtol=1e-12, atol=1e-12)
        printed_row = np.array([0, sf / cf, cf / cf])
        assert not np.allclose(t_inv[2], printed_row)


def test_rolling_constraint_sign_is_errata_a4():
    # errata A4: the contact point's velocity V_B + omega_B x R_B (R_B = [0, 0, -R_b]) is zero
    # for the model's omega_B = [-y_dot / r, x_dot / r, 0]; Bonci's printed V_B = omega_B x R_B
    # has the sign flipped. Exact.
    r = 0.12
    v = np.array([0.3, -0.7, 0.0])
    omega = np.array([-v[1] / r, v[0] / r, 0.0])
    r_b = np.array([0.0, 0.0, -r])
    np.testing.assert_allclose(v + np.cross(omega, r_b), 0.0, atol=1e-15)
    np.testing.assert_allclose(np.cross(omega, r_b), -v, atol=1e-15)
