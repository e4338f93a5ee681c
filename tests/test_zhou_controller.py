"""Zhou & Hong's multi-loop controller (LQR per decoupled subsystem + PI): design, sampled
controller, anti-windup, and the paper's three scenarios on the 3D plant.

Paper: Zhou Aiguo, Hong Jia, "Modeling and Control Design for a Ballbot", Mechatronics 2012,
sections 3-4; the loop structure and the numbers compared are in docs/controller-zhou.md.
The paper prints no LQR gains, so ours are checked against the Riccati equation and
python-control instead.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import linear_sum_assignment

from ballbot.controllers import registry
from ballbot.controllers.base import ReferenceSample
from ballbot.controllers.registry import parse_params
from ballbot.controllers.zhou import (
    COMBINATIONS,
    LOOPS,
    PUBLISHED_PI_GAINS,
    PUBLISHED_WEIGHTS,
    ZhouMultiLoopController,
    closed_loop_matrix,
    design_zhou_multiloop,
    input_matrix,
    state_map,
    subsystems_from_closed_forms,
    subsystems_from_linear_model,
)
from ballbot.errors import BallbotInputError
from ballbot.models import zhou_reference as zr
from ballbot.models.states import IX, N_X
from ballbot.robotfile import load_robot
from ballbot.scenarios import load_scenario, run_scenario
from ballbot.simulation.references import Line

ROBOT = "zhou-hong-ballbot"
DT = 0.01
# Fixed-step RK4 with 4 steps per 10 ms sample: 2.5 ms steps against a fastest closed-loop pole
# of 45.5 1/s (h |lambda| = 0.11); it differs from rk45 (rtol 1e-7) by < 1e-8 in the states.
FAST = {"integrator": "rk4", "rk4_substeps": 4}


@functools.cache
def robot():
    return load_robot(ROBOT)


@functools.cache
def linear_3d():
    from ballbot.models.threed import Ballbot3D

    return Ballbot3D(robot()).linearize()


@functools.cache
def design(design_model: str = "ours"):
    return design_zhou_multiloop(robot(), linear_3d(), design_model=design_model, dt=DT)


@functools.cache
def scenario_result(name: str):
    sc = load_scenario(name)
    return sc, run_scenario(sc, **FAST)


def match_error(a: np.ndarray, b: np.ndarray) -> float:
    """Largest relative distance between two eigenvalue sets after the best pairing."""
    a, b = np.asarray(a, complex), np.asarray(b, complex)
    assert a.shape == b.shape
    cost = np.abs(a[:, None] - b[None, :]) / np.maximum(1.0, np.abs(a[:, None]))
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].max())


# --- published constants and the input combinations ---------------------------------------

def test_published_weights_and_pi_gains():
    # Section 4: Q_x = Q_y = diag[100 40 4 4], R_x = R_y = 0.004, Q_z = diag[10 0.1],
    # R_z = 0.001; K_Px = 30, K_Ix = 10, K_Py = 45, K_Iy = 10, K_Pz = 3, K_Iz = 1 (OCR: "K_Lx",
    # third pair printed with subscript x; read as z by position). Exact.
    assert PUBLISHED_WEIGHTS == {"x": ((100.0, 40.0, 4.0, 4.0), 0.004),
                                 "y": ((100.0, 40.0, 4.0, 4.0), 0.004),
                                 "z": ((10.0, 0.1), 0.001)}
    assert PUBLISHED_PI_GAINS == {"x": (30.0, 10.0), "y": (45.0, 10.0), "z": (3.0, 1.0)}
    d = design()
    for lp in d.loops:
        q, r = PUBLISHED_WEIGHTS[lp.loop]
        assert np.diag(lp.Q).tolist() == list(q) and lp.R == r
        assert (lp.K_P, lp.K_I) == PUBLISHED_PI_GAINS[lp.loop]


def test_input_combinations_are_zhous():
    # Section 3: B_x (u3 + u2 - 2 u1), B_y (u3 - u2), B_z (u1 + u2 + u3). T is their inverse.
    u = np.array([0.3, -1.1, 2.0])
    ux, uy, uz = COMBINATIONS @ u
    assert (ux, uy, uz) == pytest.approx((u[2] + u[1] - 2 * u[0], u[2] - u[1], u.sum()),
                                         abs=1e-15)
    assert input_matrix() @ COMBINATIONS == pytest.approx(np.eye(3), abs=1e-15)


def test_our_linearisation_splits_into_zhous_subsystems():
    # Our 3D linearisation in Zhou's states and inputs is block diagonal (couplings dropped
    # < 1e-12 of the largest entry) and equals errata B8's closed forms with m_R = 0 (the
    # package lumps the wheel mass into the body; docs/validation.md section 7), 1e-9 relative.
    subs, residual = subsystems_from_linear_model(robot(), linear_3d())
    assert residual < 1e-12
    lumped = zr.corrected_coefficients(replace(zr.zhou_parameters(robot()), m_R=0.0))
    T = input_matrix()
    for j, (k, (a, b)) in enumerate(zr.subsystems(lumped).items()):
        ours_a, ours_b = subs[k]
        assert ours_a == pytest.approx(a, rel=1e-9, abs=1e-9), k
        assert ours_b == pytest.approx((b @ T)[:, j], rel=1e-9, abs=1e-12), k
    # Zhou's printed structure: B_x = [0, 0, b_6,3, b_9,3], B_y = [0, 0, b_7,3, b_10,3],
    # B_z = [0, b_8,1] (errata B10).
    assert subs["x"][1] == pytest.approx([0, 0, lumped["b_6_3"], lumped["b_9_3"]], rel=1e-9)
    assert subs["y"][1] == pytest.approx([0, 0, lumped["b_7_3"], lumped["b_10_3"]], rel=1e-9)
    assert subs["z"][1] == pytest.approx([0, lumped["b_8_1"]], rel=1e-9)


def test_state_map_is_zhous_coordinates():
    # zhou_reference docstring: theta_x = -y / r, theta_y = x / r, phi_x, phi_y, phi_z = phi,
    # theta, psi. Exact.
    r = robot().ball.radius
    x = np.arange(1.0, 11.0)
    assert state_map(robot(), "x") @ x == pytest.approx(
        [x[IX["phi"]], -x[IX["y"]] / r, x[IX["phi_dot"]], -x[IX["y_dot"]] / r])
    assert state_map(robot(), "y") @ x == pytest.approx(
        [x[IX["theta"]], x[IX["x"]] / r, x[IX["theta_dot"]], x[IX["x_dot"]] / r])
    assert state_map(robot(), "z") @ x == pytest.approx([x[IX["psi"]], x[IX["psi_dot"]]])


# --- the LQR gains (the paper prints none: report ours) -------------------------------------

def test_lqr_gains_solve_the_riccati_equation_and_match_python_control():
    # Our LQR per loop against python-control's lqr on the same subsystem, 1e-8 relative, and
    # the continuous Riccati residual < 1e-8 of |Q|. The paper computes K_x, K_y, K_z but does not
    # print them; ours are in docs/controller-zhou.md.
    control = pytest.importorskip("control")
    for lp in design().loops:
        A, b = np.array(lp.A), np.array(lp.b).reshape(-1, 1)
        K_ref, _, _ = control.lqr(A, b, np.array(lp.Q), np.array([[lp.R]]))
        assert np.array(lp.K) == pytest.approx(np.ravel(K_ref), rel=1e-8), lp.loop
        S = np.array(lp.S)
        res = A.T @ S + S @ A - S @ b @ b.T @ S / lp.R + np.array(lp.Q)
        assert np.max(np.abs(res)) < 1e-8 * np.max(np.abs(lp.Q)), lp.loop


def test_reported_gains():
    # The numbers quoted in docs/controller-zhou.md (4 significant digits).
    d = design()
    assert d.loop("x").K == pytest.approx([-2660.6, -100.0, -888.35, -103.67], rel=1e-4)
    assert d.loop("y").K == pytest.approx([-2529.4, -100.0, -849.55, -102.07], rel=1e-4)
    assert d.loop("z").K == pytest.approx([-100.0, -21.310], rel=1e-4)
    assert [lp.pi_sign for lp in d.loops] == [-1.0, -1.0, -1.0]


# --- eigenvalues: the design's against the closed loop of the 3D linearisation ----------------

def probed_controller_matrices(d):
    """The controller's linear map, probed through ``step`` with unit states and integrators.

    Returns F_u (3, 13): torques per unit of z = [x, w]; E (3, 13): integrator increment per
    sample divided by dt (the integrators' rate).
    """
    ctrl = ZhouMultiLoopController(d)
    F_u = np.zeros((3, N_X + 3))
    E = np.zeros((3, N_X + 3))
    for j in range(N_X + 3):
        z = np.zeros(N_X + 3)
        z[j] = 1.0
        ctrl.reset(integrators=z[N_X:])
        F_u[:, j] = ctrl.step(0.0, z[:N_X], ReferenceSample())
        E[:, j] = (ctrl.integrators - z[N_X:]) / d.dt
    return F_u, E


def test_plant_closed_loop_has_the_design_eigenvalues():
    # The 13-state closed loop built from Ballbot3D's linearisation and the controller's own
    # step (probed), continuous and sampled (ZOH at dt), has the eigenvalues the design reports
    # for its three loops: 1e-8 relative after the best pairing.
    d = design()
    lin = linear_3d()
    F_u, E = probed_controller_matrices(d)
    A, B = np.array(lin.A), np.array(lin.B)
    cont = np.block([[A + B @ F_u[:, :N_X], B @ F_u[:, N_X:]], [E]])
    assert match_error(np.linalg.eigvals(cont), d.eigenvalues_continuous) < 1e-8
    block = np.zeros((N_X + 3, N_X + 3))
    block[:N_X, :N_X], block[:N_X, N_X:] = A, B
    e = scipy.linalg.expm(block * d.dt)
    Ad, Bd = e[:N_X, :N_X], e[:N_X, N_X:]
    samp = np.block([[Ad + Bd @ F_u[:, :N_X], Bd @ F_u[:, N_X:]],
                     [d.dt * E[:, :N_X], np.eye(3) + d.dt * E[:, N_X:]]])
    assert match_error(np.linalg.eigvals(samp), d.eigenvalues_sampled) < 1e-8
    # ... and the library's closed_loop_matrix is the same matrix.
    assert closed_loop_matrix(d, A, B) == pytest.approx(cont, rel=1e-12, abs=1e-9)
    assert closed_loop_matrix(d, A, B, sampled=True) == pytest.approx(samp, rel=1e-12, abs=1e-12)
    assert match_error(d.plant_eigenvalues_continuous, d.eigenvalues_continuous) < 1e-8


def test_loop_eigenvalues_and_stability():
    # LQR eigenvalues = eig(A - b K) (1e-10); the loops with PI are stable, continuous and
    # sampled; the slowest mode is the integrator's (docs: -0.082, -0.073, -0.0097 1/s, 2e-3).
    d = design()
    slowest = {"x": -0.0821, "y": -0.0725, "z": -0.00973}
    for lp in d.loops:
        e = np.linalg.eigvals(np.array(lp.A) - np.outer(lp.b, lp.K))
        assert match_error(e, lp.lqr_eigenvalues) < 1e-10
        assert np.max(lp.eigenvalues_continuous.real) < 0.0
        assert np.max(np.abs(lp.eigenvalues_sampled)) < 1.0
        s = lp.eigenvalues_continuous[np.argmax(lp.eigenvalues_continuous.real)]
        assert s.real == pytest.approx(slowest[lp.loop], rel=2e-3) and s.imag == 0.0
        # The slow modes (|lambda dt| < 0.1) sample to exp(lambda dt), 5e-3; the fast tilt mode
        # (-26.6, -45.5 1/s, |lambda dt| ~ 0.3-0.5) is moved by the sampling (docs).
        for lam in lp.eigenvalues_continuous:
            if abs(lam * d.dt) < 0.1:
                assert np.min(np.abs(lp.eigenvalues_sampled - np.exp(lam * d.dt))) < 5e-3


def pi_loop_eigenvalues(lp, F: np.ndarray, g: float) -> np.ndarray:
    """Eigenvalues of [[A + b F, b g], [-c, 0]] (a PI loop of one subsystem, zero reference)."""
    A, b = np.array(lp.A), np.array(lp.b)
    n = len(b)
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A + np.outer(b, F)
    M[:n, n] = b * g
    M[n, :n] = -np.eye(n)[lp.position_index]
    return np.linalg.eigvals(M)


def test_pi_sign_opposite_to_lqr_is_unstable_and_cascades_are_unstable():
    # docs/controller-zhou.md, "Loop structure": with the published magnitudes only the
    # parallel PI with the LQR's sign is stable; the opposite sign, and the PI as the position
    # reference of the LQR, give eigenvalues with a positive real part.
    for lp in design().loops:
        K, s = np.array(lp.K), lp.pi_sign
        c = np.eye(len(K))[lp.position_index]
        assert np.max(pi_loop_eigenvalues(lp, -K - s * lp.K_P * c, s * lp.K_I).real) < 0.0
        assert np.max(pi_loop_eigenvalues(lp, -K + s * lp.K_P * c, -s * lp.K_I).real) > 0.0
        # cascade: theta_c = theta_ref + K_P eps + K_I w fed to the LQR as its position
        # reference: unstable in x and y (+31.7, +53.7 1/s), stable in z
        k_pos = K[lp.position_index]
        cascade = pi_loop_eigenvalues(lp, -K - k_pos * lp.K_P * c, k_pos * lp.K_I)
        assert (np.max(cascade.real) > 0.0) == (lp.loop in ("x", "y"))


def test_closed_form_design_models():
    # design_model "zhou-printed" / "zhou-corrected": the loops are designed on Zhou's closed
    # forms (1e-10: the reported eigenvalues are those of those subsystems), and the design also
    # reports what it does on our plant. The printed model's design is stable on the plant but
    # its slowest oscillatory pair has damping 0.30 (docs; ours 0.62), 1e-2.
    for dm in ("zhou-corrected", "zhou-printed"):
        d = design(dm)
        models = subsystems_from_closed_forms(robot(), dm)
        for lp in d.loops:
            a, b = models[lp.loop]
            assert np.array(lp.A) == pytest.approx(a) and np.array(lp.b) == pytest.approx(b)
        pe = d.plant_eigenvalues_continuous
        assert np.max(pe.real) < 0.0 and np.max(np.abs(d.plant_eigenvalues_sampled)) < 1.0
        assert match_error(pe, np.linalg.eigvals(
            closed_loop_matrix(d, linear_3d().A, linear_3d().B))) < 1e-10

    def least_damping(e):
        osc = e[np.abs(e.imag) > 1e-9]
        return float(np.min(-osc.real / np.abs(osc)))

    assert least_damping(design("zhou-printed").plant_eigenvalues_continuous) == pytest.approx(
        0.298, abs=1e-2)
    assert least_damping(design().plant_eigenvalues_continuous) == pytest.approx(0.622, abs=1e-2)


def test_to_dict_is_json_with_state_orders():
    data = json.loads(json.dumps(design().to_dict()))
    assert data["controller"] == "zhou-multiloop" and data["dt"]["value"] == DT
    assert data["loops"]["x"]["state_order"] == ["phi_x", "theta_x", "phi_x_dot", "theta_x_dot"]
    assert data["loops"]["z"]["K"]["order"] == ["phi_z", "phi_z_dot"]
    assert len(data["plant_closed_loop"]["eigenvalues_continuous_per_s"]) == 13
    assert data["plant_closed_loop"]["stable_sampled"] is True


def test_cli_design_json(capsys):
    # `ballbot design zhou-hong-ballbot --controller zhou-multiloop --format json`, in-process.
    from ballbot.cli import main

    assert main(["design", ROBOT, "--controller", "zhou-multiloop", "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["controller"] == "zhou-multiloop" and data["robot"] == ROBOT
    assert data["loops"]["y"]["K"]["value"] == pytest.approx(design().loop("y").K.tolist(),
                                                             rel=1e-12)


def test_parameters_validated():
    r = robot()
    kw = parse_params("zhou-multiloop", r, {"Q_x": [1, 2, 3, 4], "R_z": 0.01, "K_P": [1, 2, 3],
                                            "design_model": "zhou-printed"})
    assert kw["Q_x"] == (1.0, 2.0, 3.0, 4.0) and kw["design_model"] == "zhou-printed"
    for bad in ({"Q_x": [1, 2, 3]}, {"R_y": 0.0}, {"K_I": [1, -1, 1]},
                {"design_model": "planar"}, {"gain": 1}):
        with pytest.raises(BallbotInputError) as exc:
            parse_params("zhou-multiloop", r, bad)
        assert "\n" not in str(exc.value)
    d = registry.design(r, "zhou-multiloop", params={"K_P": [0, 0, 0], "K_I": [0, 0, 0]})
    # without PI the loops are the LQR's, plus the integrator's free eigenvalue 0 (1e-9)
    assert all(match_error(lp.eigenvalues_continuous, np.append(lp.lqr_eigenvalues, 0.0)) < 1e-9
               for lp in d.loops)
    with pytest.raises(BallbotInputError, match="three omniwheels"):
        registry.design(load_robot("lotfiani-cmu-ballbot"), "zhou-multiloop")


# --- the sampled controller ----------------------------------------------------------------

def test_controller_tracks_a_moving_reference_state_with_zero_output():
    # On the reference state (position and velocity of a Line, any yaw) with empty integrators
    # the torques and PI errors are zero (1e-9).
    d = design()
    ctrl = ZhouMultiLoopController(d)
    ref = Line(velocity=(0.1, -0.05), start=(0.3, 0.2), yaw=0.4).sample(2.0)
    x = np.zeros(N_X)
    x[IX["x"]], x[IX["y"]] = ref.position
    x[IX["x_dot"]], x[IX["y_dot"]] = ref.velocity
    x[IX["psi"]] = ref.yaw + 2 * math.pi  # wrapped
    assert np.abs(ctrl.step(0.0, x, ref)).max() < 1e-9
    assert max(abs(ctrl.signals()[f"eps_{k}"]) for k in LOOPS) < 1e-12
    assert ctrl.signal_units()["w_x"] == "rad s"


def test_anti_windup_holds_integrators_while_saturated():
    # A 1.4 m position error with a 5 N m limit: the motors are clipped, and the integrators
    # whose increment would push a clipped motor further are held; without anti-windup they run
    # at w += dt eps, eps from the error turned into the yaw frame (psi = 0.3 rad), 1e-12.
    d = design()
    x = np.zeros(N_X)
    x[IX["x"]], x[IX["y"]], x[IX["psi"]] = 1.0, -1.0, 0.3
    held = ZhouMultiLoopController(d, torque_limit=5.0)
    free = ZhouMultiLoopController(d, torque_limit=5.0, anti_windup=False)
    for _ in range(10):
        tau = held.step(0.0, x, ReferenceSample())
        free.step(0.0, x, ReferenceSample())
    assert np.abs(tau).max() == pytest.approx(5.0)
    assert held.signals()["saturated"] == 1.0
    assert np.abs(held.integrators).max() < np.abs(free.integrators).max()
    c, s_ = math.cos(0.3), math.sin(0.3)
    ex, ey = c * 1.0 + s_ * -1.0, -s_ * 1.0 + c * -1.0     # yaw-frame position error [m]
    r = robot().ball.radius
    # eps_x = theta_x,ref - theta_x = y / r; eps_y = -x / r; eps_z = -psi
    assert free.integrators == pytest.approx(10 * DT * np.array([ey / r, -ex / r, -0.3]),
                                             rel=1e-12)


def test_anti_windup_on_the_plant():
    # zhou-point-to-point with a 20 N m limit (ours; the paper gives no motor): still 'ok', the
    # integrators are held while saturated, and they stay smaller than without anti-windup.
    from ballbot.models.threed import Ballbot3D
    from ballbot.simulation import simulate

    sc = load_scenario("zhou-point-to-point")
    peaks = {}
    for aw in (True, False):
        ctrl = ZhouMultiLoopController(design(), torque_limit=20.0, anti_windup=aw)
        r = simulate(Ballbot3D(robot()), ctrl, x0=sc.x0, t_final=8.0, reference=sc.reference,
                     torque_limit=20.0, **FAST)
        assert r.status == "ok"
        peaks[aw] = np.abs(r.signal("w_x")).max()
        if aw:
            assert r.signal("w_held_x").sum() > 0 and r.signal("saturated").sum() > 0
    assert peaks[True] < peaks[False]


# --- the paper's scenarios on the 3D plant --------------------------------------------------

@pytest.mark.parametrize("name", ["zhou-stabilize", "zhou-point-to-point", "zhou-square"])
def test_scenarios_balance_on_the_3d_plant(name):
    # Every zhou-* scenario: 3D plant, Zhou's robot, ends 'ok', finite, upright at the end
    # (final tilt < 0.1 deg, final tilt rate < 0.1 deg/s).
    sc, r = scenario_result(name)
    assert sc.model == "3d" and sc.robot.name == ROBOT and sc.controller == "zhou-multiloop"
    assert r.status == "ok", r.reason
    assert np.all(np.isfinite(r.states))
    assert math.degrees(r.tilt()[-1]) < 0.1
    assert math.degrees(np.hypot(r.state("phi_dot")[-1], r.state("theta_dot")[-1])) < 0.1


def test_stabilize_settling_time_is_not_the_papers():
    # Section 4.1 claims the tilt is stable within 0.4 s; errata B13 found it unreproducible
    # with LQR alone. With the full multi-loop design the 2 % tilt settling time is 2.13 s
    # (docs, 0.05 s), 5x the claim; the tilt crosses zero at 0.15 s and undershoots by 56 %
    # of the initial roll (docs, 2 %). Yaw settles too (final |psi| < 0.01 deg).
    from ballbot.metrics import settling_time_tilt

    _, r = scenario_result("zhou-stabilize")
    ts = settling_time_tilt(r)
    assert ts == pytest.approx(2.13, abs=0.05) and ts > 0.4
    phi, t = r.state("phi"), r.time
    assert t[np.argmax(phi < 0.0)] == pytest.approx(0.15, abs=0.011)
    assert -phi.min() / phi[0] == pytest.approx(0.564, abs=0.02)
    assert abs(math.degrees(r.state("psi")[-1])) < 0.01


def test_point_to_point_reaches_the_target_within_the_papers_time():
    # Section 4.2: at (-0.12, 0.12) m within 4-5 s, back at the origin after 16 s. Band: 5 % of
    # the 0.17 m move. Ours (docs): inside the band from 2.55 s on until 16 s; back inside the
    # band around the origin 2.17 s after the second step; first moves 5.4 cm the opposite way.
    _, r = scenario_result("zhou-point-to-point")
    t, p = r.time, r.position()
    target = np.array([-0.12, 0.12])
    band = 0.05 * np.linalg.norm(target)
    first = (t < 16.0)
    out = np.flatnonzero(first & (np.linalg.norm(p - target, axis=1) > band))
    t_in = t[out[-1] + 1]
    assert t_in <= 4.5 and t_in == pytest.approx(2.55, abs=0.05)
    out2 = np.flatnonzero(np.linalg.norm(p, axis=1) > band)
    assert t[out2[-1] + 1] - 16.0 == pytest.approx(2.17, abs=0.05)
    along = p[t < 3.0] @ (target / np.linalg.norm(target))
    assert -along.min() == pytest.approx(0.054, abs=0.003)


def square_errors(r, side: float = 1.3):
    """Peak tracking error and peak distance to the square path, in % of the perimeter."""
    corners = side * np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], float)
    p = r.position()
    dist = np.full(len(p), np.inf)
    for a, b in zip(corners[:-1], corners[1:], strict=True):
        s = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        dist = np.minimum(dist, np.linalg.norm(p - (a + s[:, None] * (b - a)), axis=1))
    track = np.linalg.norm(p - r.reference_position(), axis=1)
    perimeter = 4 * side
    return 100 * track.max() / perimeter, 100 * dist.max() / perimeter


def test_square_tracking_error():
    # Section 4.3: position error within 5 % on the 5.2 m square in 40 s. Ours (docs): peak
    # tracking error 2.02 % of the perimeter (0.105 m, at the first corner), peak distance to
    # the path 1.56 % (0.081 m); 0.05 percentage points.
    _, r = scenario_result("zhou-square")
    track, path = square_errors(r)
    assert track < 5.0 and path < 5.0
    assert track == pytest.approx(2.02, abs=0.05)
    assert path == pytest.approx(1.56, abs=0.05)


def test_printed_design_on_the_plant_stabilises_more_slowly():
    # design_model zhou-printed on the 3D plant (docs): still 'ok' from the same initial
    # error, but the tilt has not settled to 2 % within 8 s (least damping 0.30).
    from ballbot.metrics import settling_time_tilt

    sc = load_scenario("zhou-stabilize")
    sc = replace(sc, controller_params={"design_model": "zhou-printed"})
    r = run_scenario(sc, **FAST)
    assert r.status == "ok"
    ts = settling_time_tilt(r)
    assert not ts <= 5.0  # nan (not settled) or later than 5 s


def test_pi_removes_the_offset_of_a_constant_push():
    # What the PI is for (section 4: it compensates torques the model leaves out): under a
    # constant 10 N push at the body's centre of mass in x and y, the LQR alone holds a
    # position offset of 8.9 / 9.3 cm (docs, 1 mm); with the PI the offset decays, slowly
    # (integrator time constant ~ 12 s): 5.1 mm at 40 s (docs, 0.5 mm).
    from ballbot.simulation.disturbances import ForceImpulse

    sc = load_scenario("zhou-stabilize")
    push = ForceImpulse(start=1.0, duration=100.0, force=np.array([10.0, 10.0, 0.0]), height=0.6)
    sc = replace(sc, x0=np.zeros(N_X), duration=40.0, disturbances=(push,))
    offsets = {}
    for label, params in (("multi-loop", {}), ("LQR", {"K_P": [0, 0, 0], "K_I": [0, 0, 0]})):
        r = run_scenario(replace(sc, controller_params=params), **FAST)
        assert r.status == "ok"
        offsets[label] = r.position()[-1]
    assert offsets["LQR"] == pytest.approx([0.0893, 0.0931], abs=1e-3)
    assert np.linalg.norm(offsets["multi-loop"]) == pytest.approx(5.1e-3, abs=5e-4)
