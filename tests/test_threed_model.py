"""Tests of the 3D nonlinear ballbot model (ballbot.models.threed) and its code cache.

Every number asserted is either an analytic property of the equations (energy conservation,
symmetry, equilibrium, agreement of two computations of the same quantity) or a closed form from a
paper, cited where it is used, each with its tolerance.
"""

from __future__ import annotations

import dataclasses
import math
import pickle
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from ballbot.drives import pham_motor_torque_matrix
from ballbot.models import codegen
from ballbot.models.planar import PlanarPlant
from ballbot.models.threed import Ballbot3D, ModelOptions, numeric_module
from ballbot.params import DirectDrive, Friction, OmniwheelDrive, RobotParams
from ballbot.robotfile import builtin_robot_names, load_robot

BUILTIN = builtin_robot_names()

# ---------------------------------------------------------------------------------------------
# Fixtures


@pytest.fixture(scope="session")
def cold_cache(tmp_path_factory: pytest.TempPathFactory):
    """A fresh cache directory; every model structure used below is derived cold into it."""
    path = tmp_path_factory.mktemp("ballbot-cache")
    mp = pytest.MonkeyPatch()
    mp.setenv(codegen.ENV_CACHE_DIR, str(path))
    codegen.clear_memory_cache()
    generated: dict[ModelOptions, int] = {}
    for opts in (ModelOptions("neglected", False), ModelOptions("neglected", True),
                 ModelOptions("free", False), ModelOptions("free", True)):
        before = codegen.STATS.generated
        numeric_module(opts)
        generated[opts] = codegen.STATS.generated - before
    yield {"path": path, "generated": generated}
    mp.undo()
    codegen.clear_memory_cache()


_PLANTS: dict[tuple[str, str, float], Ballbot3D] = {}


def make_plant(robot: RobotParams | str, ball_spin: str = "neglected",
               pivot_friction: float = 0.0) -> Ballbot3D:
    """A plant (cached per robot and options for the session)."""
    r = load_robot(robot)
    key = (repr(r), ball_spin, pivot_friction)
    if key not in _PLANTS:
        _PLANTS[key] = Ballbot3D(r, ball_spin=ball_spin, pivot_friction=pivot_friction)
    return _PLANTS[key]


@pytest.fixture
def plant(cold_cache):
    """Factory of plants built from the cold cache."""
    return make_plant


def pham() -> RobotParams:
    return load_robot("pham-ball-segway")


def four_wheel_robot(products: tuple[float, float, float] = (0.3, -0.2, 0.1)) -> RobotParams:
    """A user robot: Pham's body and ball on four omniwheels at 45 deg spacing offsets."""
    base = pham()
    return dataclasses.replace(
        base, name="four-wheel-user",
        drive=OmniwheelDrive(
            zenith_angle=math.radians(50.0),
            azimuths=tuple(math.radians(a) for a in (45.0, 135.0, 225.0, 315.0)),
            wheel_radius=0.08, wheel_inertia=0.05,
        ),
        body=dataclasses.replace(base.body, products_of_inertia=products),
    )


def with_friction(robot: RobotParams, smoothing: float = 0.05) -> RobotParams:
    return dataclasses.replace(robot, friction=Friction(
        ball_ground_viscous=3.0, ball_ground_coulomb=4.0, ball_body_viscous=0.7,
        ball_body_coulomb=1.5, smoothing_velocity=smoothing,
    ))


def random_state(rng: np.random.Generator, n_x: int = 10) -> np.ndarray:
    x = rng.normal(scale=0.6, size=n_x)
    x[3] = rng.uniform(-1.0, 1.0)  # away from the Tait-Bryan singularity at +-pi/2
    return x


def mirror_state(x: np.ndarray) -> np.ndarray:
    """Reflection in the world x-z plane (y -> -y).

    The body attitude R = Rz(psi) Ry(theta) Rx(phi) maps to S R S, S = diag(1, -1, 1), and
    S Rz(psi) S = Rz(-psi), S Ry(theta) S = Ry(theta), S Rx(phi) S = Rx(-phi): so
    (x, y, phi, theta, psi) -> (x, -y, -phi, theta, -psi), rates alike.
    """
    s = np.array([1, -1, -1, 1, -1] * 2, dtype=float)
    return s * x


def mirrored_input(p: Ballbot3D, u: np.ndarray) -> np.ndarray:
    """Actuator torques producing the mirror image of the drive torque.

    Torque is an axial vector: its reflection is -S T = [-T_x, T_y, -T_z] (body axes).
    """
    t = p.ball_torque(u)
    target = np.array([-t[0], t[1], -t[2]])
    u_m = np.linalg.lstsq(p.wheel_speed_matrix.T, target, rcond=None)[0]
    np.testing.assert_allclose(p.ball_torque(u_m), target, atol=1e-12)  # the drive is symmetric
    return u_m


def central_jacobians(p: Ballbot3D, x0: np.ndarray, u0: np.ndarray, h: float,
                      order: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of the dynamics (2nd order, or the 4th-order five-point stencil)."""
    def f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return p.dynamics(0.0, x, u)

    def col(g, z0: np.ndarray, i: int) -> np.ndarray:
        e = np.zeros_like(z0)
        e[i] = h
        if order == 2:
            return (g(z0 + e) - g(z0 - e)) / (2 * h)
        return (-g(z0 + 2 * e) + 8 * g(z0 + e) - 8 * g(z0 - e) + g(z0 - 2 * e)) / (12 * h)

    a = np.column_stack([col(lambda x: f(x, u0), x0, i) for i in range(x0.size)])
    b = np.column_stack([col(lambda u: f(x0, u), u0, i) for i in range(u0.size)])
    return a, b


# ---------------------------------------------------------------------------------------------
# Code generation and cache


def test_import_derives_nothing():
    """Importing the package's models must not derive or even import SymPy."""
    code = ("import sys, ballbot.models.threed, ballbot.models.codegen; "
            "assert 'sympy' not in sys.modules, 'sympy imported'")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_cold_load_derives_each_structure_once_into_its_own_file(cold_cache):
    """Into an empty cache each structure is derived and generated exactly once, one file each
    (how long that takes is benchmarks/run.py's job, not a test's)."""
    assert cold_cache["generated"] == {opts: 1 for opts in cold_cache["generated"]}
    files = sorted(cold_cache["path"].glob("threed_*.py"))
    assert len(files) == 4


def test_second_load_reads_the_cache_without_deriving(cold_cache):
    opts = ModelOptions("neglected", False)
    codegen.clear_memory_cache()
    before = dataclasses.replace(codegen.STATS)
    mod = numeric_module(opts)
    assert codegen.STATS.generated == before.generated
    assert codegen.STATS.loaded_from_disk == before.loaded_from_disk + 1
    assert mod.KEY == opts.key()
    numeric_module(opts)  # now from memory
    assert codegen.STATS.memory_hits == before.memory_hits + 1
    assert codegen.STATS.generated == before.generated


def test_cache_key_depends_on_options():
    keys = {ModelOptions(s, f).key() for s in ("neglected", "free") for f in (False, True)}
    assert len(keys) == 4
    assert ModelOptions().key() == ModelOptions("neglected", True).key()  # deterministic


def test_corrupt_cache_file_is_regenerated(cold_cache):
    opts = ModelOptions("neglected", False)
    path = codegen.cache_path(f"threed_{opts.ball_spin}_nofric", opts.key())
    assert path.is_file()
    text = path.read_text()
    path.write_text(text[: len(text) // 2])  # a truncated file, e.g. from a killed process
    codegen.clear_memory_cache()
    generated = codegen.STATS.generated
    mod = numeric_module(opts)
    assert codegen.STATS.generated == generated + 1
    assert path.read_text() == text
    assert mod.KEY == opts.key()


def test_generated_code_is_plain_scalar_python(cold_cache):
    """Only ``math`` is imported: the functions can be compiled later (e.g. by numba)."""
    for path in cold_cache["path"].glob("threed_*.py"):
        imports = [ln for ln in path.read_text().splitlines()
                   if ln.startswith(("import ", "from "))]
        assert imports == [codegen.MATH_IMPORT], path


def test_invalid_options():
    with pytest.raises(ValueError, match="ball_spin"):
        ModelOptions("locked")
    with pytest.raises(ValueError, match="pivot_friction"):
        Ballbot3D(pham(), pivot_friction=0.1)


def test_pickle_round_trip(plant):
    p = plant(pham())
    q = pickle.loads(pickle.dumps(p))
    x = random_state(np.random.default_rng(1))
    u = np.array([1.0, -2.0, 0.5])
    np.testing.assert_array_equal(q.dynamics(0.0, x, u), p.dynamics(0.0, x, u))


# ---------------------------------------------------------------------------------------------
# Structure of the equations


def test_plant_interface(plant):
    p = plant(pham())
    assert p.name == "3d"
    assert [s.name for s in p.state][:5] == ["x", "y", "phi", "theta", "psi"]
    assert len(p.state) == 10 and [s.name for s in p.inputs] == ["tau_1", "tau_2", "tau_3"]
    pd = plant(dataclasses.replace(pham(), drive=DirectDrive()))
    assert [s.name for s in pd.inputs] == ["T_x", "T_y", "T_z"]
    pf = plant(pham(), "free")
    assert pf.name == "3d-free-spin" and [s.name for s in pf.state][10:] == ["sigma", "sigma_dot"]


@pytest.mark.parametrize("robot", ["pham-ball-segway", "lotfiani-cmu-ballbot", "four"])
def test_manipulator_form_is_consistent(plant, robot):
    """M q_ddot + h = B tau + q_ext holds for the generated rhs (its L D L^T solve)."""
    r = four_wheel_robot() if robot == "four" else with_friction(load_robot(robot))
    p = plant(r)
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = random_state(rng)
        u = rng.normal(size=len(p.inputs))
        q_ext = rng.normal(size=5)
        qdd = p.dynamics(0.0, x, u, q_ext)[5:]
        lhs = p.mass_matrix(x) @ qdd + p.bias(x)
        rhs = p.input_matrix(x) @ u + q_ext
        np.testing.assert_allclose(lhs, rhs, rtol=1e-11, atol=1e-11 * np.abs(rhs).max())
        np.testing.assert_array_equal(p.dynamics(0.0, x, u, q_ext)[:5], x[5:])


def test_direct_drive_input_matrix_is_the_relative_rotation_jacobian(plant):
    p = plant(dataclasses.replace(pham(), drive=DirectDrive()))
    x = random_state(np.random.default_rng(4))
    np.testing.assert_allclose(p.input_matrix(x), p.drive_jacobian(x).T, rtol=0, atol=0)


@settings(max_examples=60, deadline=None)
@given(
    phi=st.floats(-math.pi, math.pi), theta=st.floats(-1.45, 1.45),
    psi=st.floats(-math.pi, math.pi), which=st.sampled_from(["pham", "four", "lotfiani"]),
)
def test_mass_matrix_symmetric_positive_definite(cold_cache, phi, theta, psi, which):
    """M(q) is symmetric positive definite for every attitude off theta = +-pi/2."""
    robot = {"pham": pham(), "four": four_wheel_robot(),
             "lotfiani": load_robot("lotfiani-cmu-ballbot")}[which]
    p = make_plant(robot)
    x = np.zeros(10)
    x[2:5] = phi, theta, psi
    m = p.mass_matrix(x)
    np.testing.assert_allclose(m, m.T, rtol=0, atol=1e-12 * np.abs(m).max())
    assert np.linalg.eigvalsh(m).min() > 0.0
    np.linalg.cholesky(m)


# ---------------------------------------------------------------------------------------------
# Physics: energy, equilibria, symmetry


@pytest.mark.parametrize("robot", ["pham", "four"])
def test_energy_conserved_without_friction_and_input(plant, robot):
    """From a 20 deg tilt with yaw motion, E drifts < 1e-8 (relative) in 10 s (measured ~1e-11)."""
    r = pham() if robot == "pham" else four_wheel_robot()
    p = plant(r)
    x0 = np.zeros(10)
    x0[2] = math.radians(20.0)
    x0[9] = 0.5  # psi_dot [rad/s]
    x0[5] = 0.3  # x_dot [m/s]
    u = np.zeros(len(p.inputs))
    sol = solve_ivp(lambda t, x: p.dynamics(t, x, u), (0.0, 10.0), x0, method="DOP853",
                    rtol=1e-11, atol=1e-12)
    assert sol.success
    e = np.array([p.energy(x) for x in sol.y.T])
    assert np.abs(e - e[0]).max() / abs(e[0]) < 1e-8


def test_energy_dissipated_with_friction(plant):
    """With friction and no input, dE/dt = -(dissipation) <= 0 along the motion."""
    p = plant(with_friction(four_wheel_robot()))
    x0 = np.zeros(10)
    x0[2], x0[9], x0[5] = math.radians(10.0), 0.5, 0.3
    u = np.zeros(4)
    sol = solve_ivp(lambda t, x: p.dynamics(t, x, u), (0.0, 2.0), x0, method="DOP853",
                    rtol=1e-10, atol=1e-12, t_eval=np.linspace(0.0, 2.0, 201))
    e = np.array([p.energy(x) for x in sol.y.T])
    assert np.all(np.diff(e) <= 1e-9 * abs(e[0]))
    assert e[-1] < e[0] - 1.0


@pytest.mark.parametrize("robot", BUILTIN + ["four"])
def test_upright_rest_is_an_equilibrium_at_any_yaw(plant, robot):
    r = four_wheel_robot() if robot == "four" else with_friction(load_robot(robot))
    p = plant(r)
    for psi in (0.0, 0.7, -2.5, math.pi):
        x = np.zeros(10)
        x[[0, 1, 4]] = 1.3, -0.4, psi
        np.testing.assert_allclose(p.dynamics(0.0, x, np.zeros(len(p.inputs))), 0.0, atol=1e-13)


@pytest.mark.parametrize("robot", ["pham", "four"])
def test_mirror_symmetry(plant, robot):
    """f(S x, S_u u) = S f(x, u) for the reflection y -> -y of a mirror-symmetric robot.

    Symmetric: body products I_xy = I_yz = 0 (I_xz may be nonzero), azimuth set closed under
    b -> -b; friction included (every law is odd per component).
    """
    base = pham() if robot == "pham" else four_wheel_robot(products=(0.0, 0.0, 0.0))
    r = with_friction(dataclasses.replace(
        base, body=dataclasses.replace(base.body, products_of_inertia=(0.0, 0.4, 0.0))))
    p = plant(r)
    rng = np.random.default_rng(5)
    for _ in range(5):
        x = random_state(rng)
        u = rng.normal(size=len(p.inputs))
        lhs = p.dynamics(0.0, mirror_state(x), mirrored_input(p, u))
        np.testing.assert_allclose(lhs, mirror_state(p.dynamics(0.0, x, u)), rtol=1e-12,
                                   atol=1e-12 * np.abs(lhs).max())


def test_motion_in_a_vertical_plane_stays_in_it(plant):
    """phi = psi = y = 0 (and rates) stay zero to 1e-12 for a drive symmetric about x-z.

    Pham's azimuths {0, 120, 240} deg are symmetric about body x; the body has I_xz != 0 and
    friction. The input is an in-plane torque (T_x = T_z = 0) from an LQR state feedback on the
    x-z states, which keeps the body away from the Tait-Bryan singularity at theta = 90 deg
    (left alone it would fall through it) while it moves 3 s.
    """
    import control

    base = pham()
    r = with_friction(dataclasses.replace(
        base, body=dataclasses.replace(base.body, products_of_inertia=(0.0, 0.4, 0.0))))
    p = plant(r)
    to_u = np.linalg.pinv(p.wheel_speed_matrix.T)  # ball torque -> actuator torques
    plane = [0, 3, 5, 8]
    lin = p.linearize()
    k, _, _ = control.lqr(lin.A[np.ix_(plane, plane)], (lin.B @ to_u)[plane, 1:2],
                          np.diag([1.0, 10.0, 1.0, 1.0]), np.eye(1))

    def u_of(x: np.ndarray) -> np.ndarray:
        return to_u @ np.array([0.0, -(k @ x[plane])[0], 0.0])

    x0 = np.zeros(10)
    x0[3], x0[5], x0[8] = math.radians(10.0), 0.4, -0.3
    sol = solve_ivp(lambda t, x: p.dynamics(t, x, u_of(x)), (0.0, 3.0), x0, method="DOP853",
                    rtol=1e-10, atol=1e-12)
    assert sol.success and np.abs(sol.y[3]).max() < 1.0 and np.abs(sol.y[0]).max() > 0.05
    off_plane = sol.y[[1, 2, 4, 6, 7, 9]]
    assert np.abs(off_plane).max() < 1e-12


def test_yaw_equivariance(plant):
    """Turning the world about z by a: (x, y) and their rates rotate, psi -> psi + a.

    Holds for isotropic laws; the smoothed Coulomb ground friction is applied per world axis
    (as the planar model does) and is excluded here.
    """
    r = dataclasses.replace(four_wheel_robot(), friction=Friction(
        ball_ground_viscous=2.0, ball_body_viscous=0.5, ball_body_coulomb=1.0))
    p = plant(r)
    rng = np.random.default_rng(6)
    a = 0.9
    c, s = math.cos(a), math.sin(a)
    rot = np.array([[c, -s], [s, c]])
    for _ in range(3):
        x = random_state(rng)
        u = rng.normal(size=4)
        xr = x.copy()
        xr[0:2], xr[5:7], xr[4] = rot @ x[0:2], rot @ x[5:7], x[4] + a
        f, fr = p.dynamics(0.0, x, u), p.dynamics(0.0, xr, u)
        expect = f.copy()
        expect[0:2], expect[5:7] = rot @ f[0:2], rot @ f[5:7]
        np.testing.assert_allclose(fr, expect, rtol=1e-12, atol=1e-12 * np.abs(f).max())


# ---------------------------------------------------------------------------------------------
# External loads


def _rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    cf, sf, ct, st_, cp, sp_ = (math.cos(phi), math.sin(phi), math.cos(theta),
                                math.sin(theta), math.cos(psi), math.sin(psi))
    rz = np.array([[cp, -sp_, 0], [sp_, cp, 0], [0, 0, 1]])
    ry = np.array([[ct, 0, st_], [0, 1, 0], [-st_, 0, ct]])
    rx = np.array([[1, 0, 0], [0, cf, -sf], [0, sf, cf]])
    return rz @ ry @ rx


def test_external_generalized_force_by_virtual_work(plant):
    """Q_j = F . dP/dq_j + tau . omega(e_j), from R = Rz Ry Rx built here independently."""
    p = plant(four_wheel_robot())
    rng = np.random.default_rng(7)
    x = random_state(rng)
    force, torque, h = rng.normal(size=3), rng.normal(size=3), 0.7
    q = x[:5]

    def point(qq: np.ndarray) -> np.ndarray:
        return np.array([qq[0], qq[1], 0.0]) + h * _rotation(*qq[2:5])[:, 2]

    eps = 1e-6
    expect = np.zeros(5)
    for j in range(5):
        e = np.zeros(5)
        e[j] = eps
        dp = (point(q + e) - point(q - e)) / (2 * eps)
        rdot = (_rotation(*(q + e)[2:5]) - _rotation(*(q - e)[2:5])) / (2 * eps)
        w = rdot @ _rotation(*q[2:5]).T  # skew(omega) per unit rate of q_j
        omega = np.array([w[2, 1], w[0, 2], w[1, 0]])
        expect[j] = force @ dp + torque @ omega
    got = p.external_generalized_force(x, force, h, torque)
    np.testing.assert_allclose(got, expect, rtol=1e-8, atol=1e-8)


def test_weight_as_external_force_equals_gravity_terms(plant):
    """The body's weight applied at its centre of mass gives -dV/dq = -h(q, 0)."""
    r = pham()
    p = plant(r)
    x = np.zeros(10)
    x[2:5] = 0.3, -0.5, 1.1
    q = p.external_generalized_force(x, [0.0, 0.0, -r.body.mass * r.gravity],
                                     r.body.com_height, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(q, -p.bias(x), rtol=1e-13, atol=1e-12)
    # phi > 0 tilts the top towards -y, theta > 0 towards +x (ballbot.params conventions)
    assert q[2] > 0 and q[3] < 0


# ---------------------------------------------------------------------------------------------
# Linearisation


@pytest.mark.parametrize("robot", ["pham", "four", "lotfiani"])
def test_linearization_equals_central_differences(plant, robot):
    """Analytic Jacobians vs 2nd-order central differences (step 1e-6): 1e-6 relative."""
    r = {"pham": with_friction(pham()), "four": four_wheel_robot(),
         "lotfiani": load_robot("lotfiani-cmu-ballbot")}[robot]
    p = plant(r)
    rng = np.random.default_rng(8)
    for _ in range(3):
        x0 = random_state(rng)
        u0 = rng.normal(size=len(p.inputs))
        lin = p.linearize(x0, u0)
        a, b = central_jacobians(p, x0, u0, 1e-6)
        np.testing.assert_allclose(lin.A, a, rtol=1e-6, atol=1e-6 * np.abs(a).max())
        np.testing.assert_allclose(lin.B, b, rtol=1e-6, atol=1e-6 * np.abs(b).max())


def test_linearization_is_accurate_to_1e_9(plant):
    """Against the 4th-order five-point stencil (step 1e-3, error ~1e-11): 1e-9 relative."""
    p = plant(four_wheel_robot())
    rng = np.random.default_rng(9)
    x0 = random_state(rng)
    u0 = rng.normal(size=4)
    lin = p.linearize(x0, u0)
    a, b = central_jacobians(p, x0, u0, 1e-3, order=4)
    assert np.abs(lin.A - a).max() < 1e-9 * np.abs(a).max()
    assert np.abs(lin.B - b).max() < 1e-9 * np.abs(b).max()


def test_linearization_at_equilibria(plant):
    """Upright at any yaw, and rolling upright at constant velocity (with the input that cancels
    ball-body friction): f(x0, u0) = [q_dot0, 0] and A, B match central differences."""
    r = dataclasses.replace(four_wheel_robot(), friction=Friction(ball_body_viscous=0.6))
    p = plant(r)
    for psi, v in ((0.0, (0.0, 0.0)), (1.2, (0.0, 0.0)), (-0.4, (0.8, -0.5))):
        x0 = np.zeros(10)
        x0[4], x0[5], x0[6] = psi, *v
        u0 = np.linalg.lstsq(p.wheel_speed_matrix.T,
                             0.6 * p.relative_angular_velocity(x0), rcond=None)[0]
        f0 = p.dynamics(0.0, x0, u0)
        np.testing.assert_allclose(f0[5:], 0.0, atol=1e-13)
        np.testing.assert_array_equal(f0[:5], x0[5:])
        lin = p.linearize(x0, u0)
        a, b = central_jacobians(p, x0, u0, 1e-6)
        np.testing.assert_allclose(lin.A, a, rtol=1e-6, atol=1e-6 * np.abs(a).max())
        np.testing.assert_allclose(lin.B, b, rtol=1e-6, atol=1e-6 * np.abs(b).max())
    # yaw only rotates the upright linearisation (equivariance)
    a0 = p.linearize().A
    c, s = math.cos(1.2), math.sin(1.2)
    t = np.eye(10)
    t[0:2, 0:2] = t[5:7, 5:7] = [[c, -s], [s, c]]
    x1 = np.zeros(10)
    x1[4] = 1.2
    np.testing.assert_allclose(p.linearize(x1).A, t @ a0 @ t.T, atol=1e-12 * np.abs(a0).max())


# ---------------------------------------------------------------------------------------------
# Reduction to the planar model and paper benchmarks


@pytest.mark.parametrize("name", BUILTIN)
def test_upright_linearization_equals_planar_model(plant, name):
    """For every built-in robot the 3D linearisation at upright equals PlanarPlant's, block by
    block (x-z plane, y-z plane, yaw) and with zero coupling between the blocks."""
    robot = load_robot(name)
    l3 = plant(robot).linearize()
    lp = PlanarPlant(robot).linearize()
    scale_a, scale_b = np.abs(lp.A).max(), np.abs(lp.B).max()
    np.testing.assert_allclose(l3.A, lp.A, rtol=1e-12, atol=1e-13 * scale_a)
    np.testing.assert_allclose(l3.B, lp.B, rtol=1e-12, atol=1e-13 * scale_b)
    blocks = {"xz": [0, 3, 5, 8], "yz": [1, 2, 6, 7], "yaw": [4, 9]}
    for k, rows in blocks.items():
        others = [i for i in range(10) if i not in rows]
        assert np.abs(l3.A[np.ix_(rows, others)]).max() < 1e-13 * scale_a, k


@pytest.mark.parametrize("name", BUILTIN)
def test_single_plane_motion_equals_planar_model(plant, name):
    """Nonlinear: motion in one vertical plane at psi = 0, driven in that plane, has exactly the
    planar model's accelerations (the decoupled model is exact there)."""
    robot = load_robot(name)
    p3, pp = plant(robot), PlanarPlant(robot)
    rng = np.random.default_rng(10)
    for coords, axis in (((0, 3), 1), ((1, 2), 0)):
        x = np.zeros(10)
        x[list(coords)] = rng.normal(size=2)
        x[[c + 5 for c in coords]] = rng.normal(size=2)
        t = np.zeros(3)
        t[axis] = rng.normal()
        u = np.linalg.lstsq(p3.wheel_speed_matrix.T, t, rcond=None)[0]
        f3, fp = p3.dynamics(0.0, x, u), pp.dynamics(0.0, x, u)
        np.testing.assert_allclose(f3, fp, rtol=1e-12, atol=1e-12 * np.abs(fp).max())


def test_planar_limit_matches_pham_equation_7(plant):
    """Pham et al. 2018, eq. (7) (y-z plane) and (8) (x-z plane), Table 1 values, errata D1-D3:
    M(q_x), C(q_x, q_x') q_x' and G(q_x), the same for q_y (with its signs)."""
    r = pham()
    p = plant(r)
    mk, rk, ik = r.ball.mass, r.ball.radius, r.ball.inertia
    ma, ell = r.body.mass, r.body.com_height
    ix, iy, _ = r.body.inertia
    iw, rw, al = r.drive.wheel_inertia, r.drive.wheel_radius, r.drive.zenith_angle
    c = 3 * iw * math.cos(al) ** 2 / (2 * rw**2)
    th, thd = 0.35, -0.8
    x = np.zeros(10)
    x[2], x[7] = th, thd
    m_x = np.array([[mk + ik / rk**2 + ma + c, c * rk - ma * ell * math.cos(th)],
                    [c * rk - ma * ell * math.cos(th), ma * ell**2 + c * rk**2 + ix]])
    h_x = np.array([ma * ell * thd**2 * math.sin(th), -ma * r.gravity * ell * math.sin(th)])
    np.testing.assert_allclose(p.mass_matrix(x)[np.ix_([1, 2], [1, 2])], m_x, rtol=1e-14)
    np.testing.assert_allclose(p.bias(x)[[1, 2]], h_x, rtol=1e-13)
    x = np.zeros(10)
    x[3], x[8] = th, thd
    m_y = np.array([[mk + ik / rk**2 + c + ma, ma * ell * math.cos(th) - c * rk],
                    [ma * ell * math.cos(th) - c * rk, c * rk**2 + ma * ell**2 + iy]])
    h_y = np.array([-ma * ell * thd**2 * math.sin(th), -ma * r.gravity * ell * math.sin(th)])
    np.testing.assert_allclose(p.mass_matrix(x)[np.ix_([0, 3], [0, 3])], m_y, rtol=1e-14)
    np.testing.assert_allclose(p.bias(x)[[0, 3]], h_y, rtol=1e-13)
    # Q_x = [1, r_k]^T tau_x / r_w and Q_y = [-1, r_k]^T tau_y / r_w with Pham's virtual torques
    b = p.input_matrix(np.zeros(10)) @ pham_motor_torque_matrix(r)
    np.testing.assert_allclose(b[[1, 2], 0], [1 / rw, rk / rw], rtol=1e-13)
    np.testing.assert_allclose(b[[0, 3], 1], [-1 / rw, rk / rw], rtol=1e-13)


def test_bonci_linear_coefficients(plant):
    """Bonci (MESA 2016), eq. (32)-(34) closed forms as corrected in errata A7, A8, A10-A12, with
    Table I values. Bonci has no wheel inertia, so it is set to zero here; rtol 1e-12."""
    base = load_robot("bonci-ballbot")
    r = dataclasses.replace(base, drive=dataclasses.replace(base.drive, wheel_inertia=0.0))
    lin = plant(r).linearize()
    g, mb, rb, ib = r.gravity, r.ball.mass, r.ball.radius, r.ball.inertia
    mp, ell, ip, ipz = r.body.mass, r.body.com_height, r.body.inertia[0], r.body.inertia[2]
    rw, al = r.drive.wheel_radius, r.drive.zenith_angle
    d = ip * (ib + rb**2 * (mb + mp)) + ell**2 * mp * (ib + rb**2 * mb)
    a = g * ell * mp * (ib + rb**2 * (mb + mp)) / d
    a_t = -g * ell * mp * (rb * mp * ell) / d
    b = rb * math.cos(al) * (ib + rb**2 * (mb + mp) + rb * ell * mp) / (rw * d)
    b_t = -rb * math.cos(al) * (ip + mp * ell * (ell + rb)) / (rw * d)
    b_bar = -rb * math.sin(al) / (rw * ipz)
    s3 = math.sqrt(3) / 2
    aa, bb = lin.A, lin.B
    # p_dot = a phi + b (u1 - u2/2 - u3/2); q_dot = a theta + sqrt(3)/2 b (u2 - u3)
    np.testing.assert_allclose([aa[7, 2], aa[8, 3]], [a, a], rtol=1e-12)
    np.testing.assert_allclose(bb[7], [b, -b / 2, -b / 2], rtol=1e-12)
    np.testing.assert_allclose(bb[8], [0.0, s3 * b, -s3 * b], rtol=1e-12, atol=1e-15)
    # r_dot = b_bar (u1 + u2 + u3)
    np.testing.assert_allclose(bb[9], [b_bar] * 3, rtol=1e-12)
    # ball rates: p_B = -y_dot / R_b, q_B = x_dot / R_b (errata A4)
    np.testing.assert_allclose([-aa[6, 2] / rb, aa[5, 3] / rb], [a_t, a_t], rtol=1e-12)
    np.testing.assert_allclose(-bb[6] / rb, [b_t, -b_t / 2, -b_t / 2], rtol=1e-12)
    np.testing.assert_allclose(bb[5] / rb, [0.0, s3 * b_t, -s3 * b_t], rtol=1e-12, atol=1e-14)


def test_zhou_hong_tilt_coefficients(plant):
    """Zhou & Hong (2012) corrected closed forms (errata B8) with the wheel mass m_R = 0 (this
    model lumps the wheels' mass into the body): a_61 = m_B g l M_tt / D and
    a_91 = -m_B g l M_pt / D, in the ball-angle coordinate theta_ball = x / r; rtol 1e-12."""
    r = load_robot("zhou-hong-ballbot")
    lin = plant(r).linearize()
    mb, rr, ib = r.ball.mass, r.ball.radius, r.ball.inertia
    mbody, ell, ixx = r.body.mass, r.body.com_height, r.body.inertia[0]
    ir, r_r, g = r.drive.wheel_inertia, r.drive.wheel_radius, r.gravity
    assert math.isclose(ib, 0.4 * mb * rr**2, rel_tol=1e-5)  # Zhou's 7/5 m_b assumes this
    wheel = 0.75 * ir * rr**2 / r_r**2
    m_tt = rr**2 * (mb + mbody) + ib + wheel
    m_pp = ixx + mbody * ell**2 + wheel
    m_pt = mbody * rr * ell - wheel
    d = m_tt * m_pp - m_pt**2
    np.testing.assert_allclose(lin.A[8, 3], mbody * g * ell * m_tt / d, rtol=1e-12)
    np.testing.assert_allclose(lin.A[5, 3] / rr, -mbody * g * ell * m_pt / d, rtol=1e-12)


# ---------------------------------------------------------------------------------------------
# Free ball spin (6 DOF)


def test_free_spin_reduces_to_locked_spin(plant):
    """With sigma_dot = 0 the first five rows of the 6-DOF M and F are the 5-DOF model's."""
    r = with_friction(four_wheel_robot())
    p5, p6 = plant(r), plant(r, "free")
    rng = np.random.default_rng(11)
    x = random_state(rng)
    x6 = np.concatenate([x, [0.7, 0.0]])
    u = rng.normal(size=4)
    np.testing.assert_allclose(p6.mass_matrix(x6)[:5, :5], p5.mass_matrix(x), rtol=1e-13,
                               atol=1e-13)
    np.testing.assert_allclose(p6.forcing(x6, u)[:5], p5.forcing(x, u), rtol=1e-12,
                               atol=1e-12)


def test_free_spin_yaw_matches_pham_equation_13(plant):
    """Pham et al. 2018, eq. (13) as corrected in errata D18 (free ball spin, no pivot friction):
    theta_z'' = -I_k r_k r_w tau_z / (r_w^2 I_k I_z + 3 I_w r_k^2 sin^2(alpha) (I_k + I_z));
    rtol 1e-12."""
    r = pham()
    lin = plant(r, "free").linearize()
    tau = pham_motor_torque_matrix(r) @ np.array([0.0, 0.0, 1.0])
    ik, rk, iz = r.ball.inertia, r.ball.radius, r.body.inertia[2]
    iw, rw, al = r.drive.wheel_inertia, r.drive.wheel_radius, r.drive.zenith_angle
    expect = -ik * rk * rw / (rw**2 * ik * iz + 3 * iw * rk**2 * math.sin(al) ** 2 * (ik + iz))
    np.testing.assert_allclose((lin.B @ tau)[9], expect, rtol=1e-12)


def test_free_spin_energy(plant):
    """Energy is conserved without pivot friction and decreases with it."""
    p = plant(four_wheel_robot(), "free")
    q = plant(four_wheel_robot(), "free", pivot_friction=0.5)
    x0 = np.zeros(12)
    x0[2], x0[9], x0[11] = math.radians(20.0), 0.5, 2.0
    u = np.zeros(4)
    for plant_, conserved in ((p, True), (q, False)):
        sol = solve_ivp(lambda t, x, pl=plant_: pl.dynamics(t, x, u), (0.0, 3.0), x0,
                        method="DOP853", rtol=1e-11, atol=1e-12)
        e = np.array([plant_.energy(x) for x in sol.y.T])
        if conserved:
            assert np.abs(e - e[0]).max() / abs(e[0]) < 1e-8
        else:
            assert np.all(np.diff(e) <= 1e-9 * abs(e[0])) and e[-1] < e[0] - 1e-3
