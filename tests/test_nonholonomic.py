"""Lotfiani's redundant-coordinate formulation against the package's 3D model and mechanics."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ballbot.models.nonholonomic import NonholonomicBallbot
from ballbot.models.threed import Ballbot3D
from ballbot.params import Friction
from ballbot.robotfile import builtin_robot_names, load_robot

ROBOTS = builtin_robot_names()


@functools.cache
def plant(name: str, constraints: str = "package", frictionless: bool = False,
          gravity: float | None = None) -> NonholonomicBallbot:
    robot = load_robot(name)
    if frictionless:
        robot = robot.with_changes(friction=Friction())
    if gravity is not None:
        robot = robot.with_changes(gravity=gravity)
    return NonholonomicBallbot(robot, constraints=constraints)


@functools.cache
def reference(name: str, friction: Friction | None = None):
    robot = load_robot(name)
    if friction is not None:
        robot = robot.with_changes(friction=friction)
    return Ballbot3D(robot)


def random_state(rng: np.random.Generator) -> np.ndarray:
    """Positions, tilts up to 1 rad (any yaw) and rates of order 1."""
    return np.concatenate([rng.normal(size=2), rng.uniform(-1.0, 1.0, 2),
                           rng.uniform(-np.pi, np.pi, 1), rng.normal(size=5)])


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.mark.parametrize("name", ROBOTS)
def test_accelerations_equal_ballbot3d(name):
    # Package 3D convention (Ballbot3D, Kane's method, 5 coordinates) vs Lotfiani's eq. (6)-(10)
    # in 8 + n redundant coordinates: the same equations, so equal to rounding (1e-9 relative).
    nh, b3 = plant(name), reference(name)
    rng = np.random.default_rng(11)
    for _ in range(25):
        x = random_state(rng)
        u = rng.normal(size=len(nh.inputs)) * 5.0
        q_ext = rng.normal(size=5)
        assert rel_err(nh.dynamics(0.0, x, u), b3.dynamics(0.0, x, u)) < 1e-9
        assert rel_err(nh.dynamics(0.0, x, u, q_ext), b3.dynamics(0.0, x, u, q_ext)) < 1e-9


def test_accelerations_equal_ballbot3d_with_friction():
    # All four friction laws on (viscous + smoothed Coulomb at both contacts): same convention
    # as Ballbot3D (the idler friction as a Rayleigh function, errata C3); 1e-9 relative.
    fric = Friction(ball_ground_viscous=3.0, ball_ground_coulomb=2.0, ball_body_viscous=0.4,
                    ball_body_coulomb=0.7, smoothing_velocity=0.05)
    nh = NonholonomicBallbot(load_robot("pham-ball-segway").with_changes(friction=fric))
    b3 = reference("pham-ball-segway", fric)
    rng = np.random.default_rng(12)
    for _ in range(25):
        x = random_state(rng)
        u = rng.normal(size=3) * 5.0
        assert rel_err(nh.dynamics(0.0, x, u), b3.dynamics(0.0, x, u)) < 1e-9


@pytest.mark.parametrize("name", ROBOTS)
def test_reduced_matrices_equal_ballbot3d(name):
    # M_r = S^T M S, H_r = S^T (M S_dot u + H), B_r = S^T B (eq. 10) are, with u = q_dot, the
    # mass matrix, bias and input matrix of the 5-coordinate model: 1e-10 relative.
    nh, b3 = plant(name), reference(name)
    rng = np.random.default_rng(13)
    for _ in range(5):
        x = random_state(rng)
        m = nh.matrices(x, ball_angles=rng.uniform(-1.0, 1.0, 3))
        assert rel_err(m.M_r, b3.mass_matrix(x)) < 1e-10
        assert rel_err(m.H_r, b3.bias(x)) < 1e-10
        assert rel_err(m.B_r, b3.input_matrix(x)) < 1e-10
        np.testing.assert_allclose(m.M_r, m.M_r.T, rtol=0, atol=1e-12 * np.abs(m.M_r).max())
        assert np.linalg.eigvalsh(m.M_r).min() > 0


@pytest.mark.parametrize(
    ("name", "constraints"),
    [(n, "package") for n in ROBOTS]
    + [("lotfiani-cmu-ballbot", c) for c in ("lotfiani", "lotfiani-sphere")],
)
def test_null_space(name, constraints):
    # Eq. (8): S(q) spans the null space of A(q): A S = 0 (to rounding, 1e-12 of |A| |S|),
    # rank S = number of DOF, A of full row rank, so rank A + rank S = n_q.
    nh = plant(name, constraints)
    rng = np.random.default_rng(14)
    for _ in range(5):
        m = nh.matrices(random_state(rng), ball_angles=rng.uniform(-1.2, 1.2, 3))
        scale = np.abs(m.A).max() * np.abs(m.S).max()
        assert np.abs(m.A @ m.S).max() < 1e-12 * scale
        assert np.linalg.matrix_rank(m.S) == nh.options.n_u
        assert np.linalg.matrix_rank(m.A) == nh.options.n_constraints
        assert m.A.shape == (nh.options.n_constraints, nh.options.n_q)
        assert np.abs(m.A @ m.qd).max() < 1e-12 * scale * max(1.0, np.abs(m.qd).max())


@pytest.mark.parametrize("name", ROBOTS)
def test_independent_of_ball_orientation(name):
    # The ball is a homogeneous sphere: the reduced equations cannot depend on its orientation
    # (the redundant angles), although M, H, A, S do. Rounding only: 1e-10 relative.
    nh = plant(name)
    rng = np.random.default_rng(15)
    for _ in range(5):
        x = random_state(rng)
        u = rng.normal(size=len(nh.inputs))
        a0 = nh.accelerations(x, u)
        for _ in range(3):
            assert rel_err(nh.accelerations(x, u, ball_angles=rng.uniform(-1.3, 1.3, 3)),
                           a0) < 1e-10


@pytest.mark.parametrize("name", ROBOTS)
def test_energy_conservation(name):
    # Ideal constraints, no friction, no input: E = T + V is constant. Gravity is reversed so
    # that upright is stable and 5 s stay far from the Tait-Bryan singularity (the identity holds
    # for any g). DOP853, rtol 1e-11: drift < 1e-8 of the energy scale.
    nh = plant(name, frictionless=True, gravity=-9.81)
    x0 = np.array([0.0, 0.0, 0.15, -0.1, 0.3, 0.4, -0.3, 0.5, 0.4, 1.5])
    u = np.zeros(len(nh.inputs))
    sol = solve_ivp(lambda t, x: nh.dynamics(t, x, u), (0.0, 5.0), x0, method="DOP853",
                    rtol=1e-11, atol=1e-12)
    assert sol.success
    e = np.array([nh.energy(sol.y[:, k]) for k in range(sol.y.shape[1])])
    kinetic0 = e[0] - plant(name, frictionless=True, gravity=-9.81).energy(
        np.r_[x0[:5], np.zeros(5)])
    scale = max(abs(e[0]), kinetic0)
    assert np.max(np.abs(e - e[0])) < 1e-8 * scale


@pytest.mark.parametrize("constraints", ["lotfiani", "lotfiani-sphere"])
def test_energy_conservation_lotfiani_constraints(constraints):
    # Lotfiani's constraints (eq. 1-2, exact rigid-body form) are ideal too: same bound.
    nh = plant("lotfiani-cmu-ballbot", constraints, frictionless=True, gravity=-9.81)
    x0 = np.array([0.0, 0.0, 0.15, -0.1, 0.3, 0.4, -0.3, 0.5, 0.4, 0.0])
    u = np.zeros(2)
    sol = solve_ivp(lambda t, x: nh.dynamics(t, x, u), (0.0, 5.0), x0, method="DOP853",
                    rtol=1e-11, atol=1e-12)
    e = np.array([nh.energy(sol.y[:, k]) for k in range(sol.y.shape[1])])
    assert np.max(np.abs(e - e[0])) < 1e-8 * abs(e[0])


def test_lotfiani_body_constraint_holds():
    # Lotfiani eq. (1): the body's angular velocity along its axis, -theta_dot sin(phi) +
    # psi_dot cos(phi) cos(theta), is zero for the rates returned by dynamics (to rounding).
    nh = plant("lotfiani-cmu-ballbot", "lotfiani")
    rng = np.random.default_rng(16)
    for _ in range(10):
        x = random_state(rng)
        xd = nh.dynamics(0.0, x, rng.normal(size=2))
        phi, theta = x[2], x[3]
        omega_z = -xd[3] * np.sin(phi) + xd[4] * np.cos(phi) * np.cos(theta)
        assert abs(omega_z) < 1e-12 * max(1.0, np.abs(xd[:5]).max())


@pytest.mark.parametrize("name", ROBOTS)
def test_energy_rate_is_input_power(name):
    # Without friction dE/dt = sum_i tau_i chi_i_dot (power of the motors on the actuator
    # coordinates, B = [0; I]); central difference along the flow, 1e-6 relative.
    nh = plant(name, frictionless=True)
    rng = np.random.default_rng(17)
    for _ in range(5):
        x = random_state(rng)
        u = rng.normal(size=len(nh.inputs)) * 3.0
        f = nh.dynamics(0.0, x, u)
        h = 1e-6
        de = (nh.energy(x + h * f) - nh.energy(x - h * f)) / (2 * h)
        power = u @ nh.matrices(x).qd[8:]
        assert de == pytest.approx(power, rel=1e-6, abs=1e-6 * np.abs(u).sum())


@pytest.mark.parametrize("name", ROBOTS)
def test_upright_rest_is_equilibrium(name):
    # Upright at rest, any position and yaw, zero torque: zero acceleration (1e-12 m/s^2).
    nh = plant(name)
    for psi in (0.0, 0.7, -2.0):
        x = np.array([0.3, -0.2, 0.0, 0.0, psi, 0, 0, 0, 0, 0])
        assert np.abs(nh.dynamics(0.0, x, np.zeros(len(nh.inputs)))).max() < 1e-12


def test_external_generalized_force_equals_ballbot3d():
    # A force at a height on the body and a pure torque: same generalised forces as Ballbot3D
    # (virtual power of the body's point and angular velocities), 1e-12 relative.
    nh, b3 = plant("pham-ball-segway"), reference("pham-ball-segway")
    rng = np.random.default_rng(18)
    for _ in range(5):
        x = random_state(rng)
        f, tq, h = rng.normal(size=3) * 50, rng.normal(size=3) * 5, rng.uniform(0, 1.5)
        assert rel_err(nh.external_generalized_force(x, f, h, tq),
                       b3.external_generalized_force(x, f, h, tq)) < 1e-12


def test_lotfiani_sphere_differs_from_package_only_when_tilted():
    # Lotfiani's eq. (2) (no sphere spin about the body axis) equals the package's constraint
    # (no spin about the vertical) when the body is upright, and differs when it is tilted
    # (by 12 % at 0.3 rad; asserted > 5 %).
    pk, lo = plant("lotfiani-cmu-ballbot"), plant("lotfiani-cmu-ballbot", "lotfiani-sphere")
    u = np.array([1.0, -2.0])
    upright = np.array([0, 0, 0, 0, 0.5, 0.3, -0.2, 0.4, 0.1, 0.7])
    assert rel_err(lo.dynamics(0, upright, u), pk.dynamics(0, upright, u)) < 1e-12
    tilted = upright + np.r_[0, 0, 0.3, -0.2, 0, 0, 0, 0, 0, 0]
    assert rel_err(lo.dynamics(0, tilted, u), pk.dynamics(0, tilted, u)) > 0.05
