"""Lotfiani et al.'s CTM and SMC body-angle controllers behind the fuzzy planner.

Sources: A. Lotfiani, M. Keshmiri, M. Danesh, "Dynamic Analysis and Control Synthesis of a
Spherical Wheeled Robot (Ballbot)", eq. (11)-(13), (16)-(19) (errata C5-C7), (20)-(31); the
derivation is in docs/controller-lotfiani.md.
"""

from __future__ import annotations

import json
import math
import pickle
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ballbot.cli import main
from ballbot.controllers import registry
from ballbot.controllers.base import ReferenceSample
from ballbot.controllers.lotfiani import (
    CIRCLE_GAINS,
    PUBLISHED_CTM_GAINS,
    PUBLISHED_SMC_GAINS,
    LotfianiController,
    design_lotfiani_ctm,
    design_lotfiani_smc,
    nominal_robot,
    partial_feedback_linearization,
    partition_matrix,
)
from ballbot.controllers.registry import CONTROLLERS
from ballbot.errors import BallbotInputError
from ballbot.models.states import IX
from ballbot.models.threed import Ballbot3D
from ballbot.robotfile import load_robot
from ballbot.scenarios import builtin_scenario_names, load_scenario, run_scenario
from ballbot.simulation import simulate

LOTFIANI_SCENARIOS = tuple(n for n in builtin_scenario_names() if n.startswith("lotfiani-"))


@pytest.fixture(scope="module")
def robot():
    return load_robot("lotfiani-cmu-ballbot")


@pytest.fixture(scope="module")
def plant(robot):
    return Ballbot3D(robot)


def _random_states(n: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = np.zeros((n, 10))
    x[:, :2] = rng.uniform(-2, 2, (n, 2))
    x[:, 2:4] = rng.uniform(-0.3, 0.3, (n, 2))
    x[:, 4] = rng.uniform(-np.pi, np.pi, n)
    x[:, 5:] = rng.uniform(-1, 1, (n, 5))
    return x


def _zero_body_reference(t):
    return np.zeros(2), np.zeros(2), np.zeros(2)


# --- partition and partial feedback linearisation -------------------------------------------

def test_partition_matrix_inverts_the_relative_coordinates():
    # q' = [phi, theta, psi, phi + y/r, theta - x/r] (eq. 11, as ballbot.analysis.normal_form).
    r = 0.1
    q = np.array([0.3, -0.7, 0.1, 0.2, 0.4])  # x, y, phi, theta, psi
    qp = np.array([q[2], q[3], q[4], q[2] + q[1] / r, q[3] - q[0] / r])
    np.testing.assert_allclose(partition_matrix(r) @ qp, q, rtol=1e-15, atol=1e-15)


def test_unactuated_rows_are_input_free_at_upright(plant):
    # In Lotfiani's coordinates the body rows carry no input (eq. 12). In the package's they
    # carry none at upright; tilted, the body rows' coupling is second order in the tilt and the
    # yaw row's first order (a tilted drive's torque has a vertical component; Lotfiani's eq. 1-2
    # remove the yaw). Doubling a small tilt multiplies them by 4 and 2 (1 % tolerance).
    P = partition_matrix(plant.robot.ball.radius)

    def coupling(tilt):
        x = np.zeros(10)
        x[IX["phi"]], x[IX["theta"]] = tilt, tilt
        b = P.T @ plant.input_matrix(x)
        return np.max(np.abs(b[:2])), np.max(np.abs(b[2])), np.max(np.abs(b[3:]))

    body0, yaw0, act0 = coupling(0.0)
    assert body0 < 1e-12 * act0 and yaw0 < 1e-12 * act0
    (b1, y1, _), (b2, y2, _) = coupling(0.005), coupling(0.01)
    assert b2 / b1 == pytest.approx(4.0, rel=0.01)
    assert y2 / y1 == pytest.approx(2.0, rel=0.01)


def test_matches_eq17_at_upright(plant):
    # With B'_u = 0 and the yaw decoupled (upright, at rest) our M_bar, H_bar, B_bar are the
    # printed eq. (17): M_sc - M_ss M_cs^-1 M_cc (c = body, s = relative coordinates).
    P = partition_matrix(plant.robot.ball.radius)
    x = np.zeros(10)
    M = P.T @ plant.mass_matrix(x) @ P
    c, s = [0, 1], [3, 4]
    mcc, mcs, msc, mss = (M[np.ix_(a, b)] for a, b in ((c, c), (c, s), (s, c), (s, s)))
    pfl = partial_feedback_linearization(plant, x)
    np.testing.assert_allclose(pfl.M_bar, msc - mss @ np.linalg.solve(mcs, mcc), rtol=1e-12)
    np.testing.assert_allclose(pfl.B_bar, (P.T @ plant.input_matrix(x))[s], rtol=1e-15)
    np.testing.assert_allclose(pfl.H_bar, 0.0, atol=1e-12)


def test_pfl_gives_the_chosen_body_acceleration(plant):
    # Exact partial feedback linearisation: the torques make the plant's phi_ddot, theta_ddot
    # equal v at any state (construction, eq. 16-17), to rounding (1e-9 rad/s^2).
    rng = np.random.default_rng(2)
    for x in _random_states(20):
        v = rng.uniform(-5, 5, 2)
        tau = partial_feedback_linearization(plant, x).torque(v)
        acc = plant.dynamics(0.0, x, tau)[[IX["phi_dot"], IX["theta_dot"]]]
        np.testing.assert_allclose(acc, v, atol=1e-9)


def test_predicted_passive_accelerations(plant):
    # The unactuated rows' solution is the plant's yaw and relative accelerations (eq. 12).
    r = plant.robot.ball.radius
    for x in _random_states(5, seed=3):
        pfl = partial_feedback_linearization(plant, x)
        v = np.array([0.7, -1.3])
        xd = plant.dynamics(0.0, x, pfl.torque(v))
        qdd = xd[5:]
        s_dd = [qdd[2] + qdd[1] / r, qdd[3] - qdd[0] / r]
        np.testing.assert_allclose(pfl.passive_accelerations(v), [qdd[4], *s_dd], atol=1e-8)


def test_nominal_robot_scales_masses_and_friction(robot):
    # Eq. (20): 0.7 m_c, 0.7 m_s, 0.7 c; inertias and geometry unchanged.
    n = nominal_robot(robot, 0.7, 0.7)
    assert n.body.mass == pytest.approx(0.7 * 51.663, rel=1e-15)
    assert n.ball.mass == pytest.approx(0.7 * 2.473, rel=1e-15)
    assert n.friction.ball_body_viscous == pytest.approx(0.07, rel=1e-15)
    assert n.body.inertia == robot.body.inertia and n.ball.inertia == robot.ball.inertia
    assert n.body.com_height == robot.body.com_height
    assert nominal_robot(robot) is robot


# --- CTM: e_ddot + k_v e_dot + k_p e = 0 ------------------------------------------------------

A_REF, B_REF, W_REF = 0.03, 0.02, 3.0


def _body_ref(t):
    s, c = math.sin(W_REF * t), math.cos(W_REF * t)
    return (np.array([A_REF * s, B_REF * c]), np.array([A_REF * W_REF * c, -B_REF * W_REF * s]),
            np.array([-A_REF * W_REF**2 * s, -B_REF * W_REF**2 * c]))


def _ctm_error_gap(t, q, x0):
    """Largest |e(t) - e_analytic(t)| for k_p = 64, k_v = 16 (double pole at -8)."""
    qd = np.array([_body_ref(ti)[0] for ti in t])
    e = qd - q
    e0 = _body_ref(0.0)[0] - x0[[IX["phi"], IX["theta"]]]
    ed0 = _body_ref(0.0)[1]
    analytic = (e0 + np.outer(t, ed0 + 8.0 * e0)) * np.exp(-8.0 * t)[:, None]
    return float(np.max(np.abs(e - analytic)))


def _x0():
    x0 = np.zeros(10)
    x0[IX["phi"]], x0[IX["theta"]], x0[IX["psi"]] = 0.05, -0.03, 0.3
    return x0


def test_ctm_continuous_law_follows_the_error_ode(robot, plant):
    # Nominal == plant, law evaluated continuously (inside the ODE): the body-angle error is
    # e(t) = (e0 + (e0_dot + 8 e0) t) exp(-8 t) per axis (k_p = 64, k_v = 16, eq. 24), for a
    # prescribed body trajectory; tolerance 1e-9 rad (integration at rtol 1e-11).
    ctrl = LotfianiController(design_lotfiani_ctm(robot, dt=0.01), body_reference=_body_ref)
    ref = ReferenceSample()
    x0 = _x0()
    sol = solve_ivp(lambda t, x: plant.dynamics(t, x, ctrl.step(t, x, ref)), (0.0, 1.5), x0,
                    rtol=1e-11, atol=1e-12, dense_output=True)
    t = np.linspace(0.0, 1.5, 151)
    q = sol.sol(t)[[IX["phi"], IX["theta"]]].T
    assert _ctm_error_gap(t, q, x0) < 1e-9


def test_ctm_sampled_law_is_first_order_in_dt(robot, plant):
    # Sampled with zero-order hold, the error ODE holds up to O(dt): at 1 ms the gap to the
    # analytic solution is below 2e-4 rad (0.4 % of the 0.05 rad initial error), and ten times
    # the sample period gives 5-20 times the gap (first order).
    x0 = _x0()
    gaps = []
    for dt in (1e-3, 1e-2):
        ctrl = LotfianiController(design_lotfiani_ctm(robot, dt=dt), body_reference=_body_ref)
        res = simulate(plant, ctrl, x0=x0, t_final=1.0, integrator="rk4", rk4_substeps=2)
        assert res.status == "ok"
        q = res.states[:, [IX["phi"], IX["theta"]]]
        gaps.append(_ctm_error_gap(res.time, q, x0))
    assert gaps[0] < 2e-4
    assert 5.0 < gaps[1] / gaps[0] < 20.0


# --- SMC: reaching the boundary layer ---------------------------------------------------------

def _smc_run(robot, plant, mass_scale):
    d = design_lotfiani_smc(robot, dt=1e-3, nominal_mass_scale=mass_scale,
                            nominal_friction_scale=mass_scale)
    ctrl = LotfianiController(d, body_reference=_zero_body_reference)
    x0 = np.zeros(10)
    x0[IX["phi"]], x0[IX["theta"]], x0[IX["theta_dot"]] = 0.05, -0.03, 0.2
    res = simulate(plant, ctrl, x0=x0, t_final=0.4, integrator="rk4", rk4_substeps=2)
    assert res.status == "ok"
    s = np.column_stack([res.signals["s_phi"], res.signals["s_theta"]])[:-1]
    return d, res.time[:-1], s


def test_smc_reaches_the_boundary_layer_in_the_bounded_time(robot, plant):
    # Nominal == plant: s_dot = -eta sat(s / phi) (eq. 18-19), so |s| falls at eta until
    # |s| <= phi, at t = (|s(0)| - phi) / eta (<= |s(0)| / eta), and stays inside. Sampled at
    # 1 ms (eta dt / phi = 0.57 < 1): first sample inside within [bound - 2 dt, bound + 2 dt],
    # and |s| <= phi at every later sample.
    d, t, s = _smc_run(robot, plant, 1.0)
    phi = d.boundary_layer
    for k in range(2):
        s0 = abs(s[0, k])
        assert s0 > 10 * phi  # starts well outside: phi 0.05 rad -> s0 = lambda phi = 1.12
        inside = np.abs(s[:, k]) <= phi
        first = int(np.argmax(inside))
        assert inside[first] and np.all(inside[first:])
        bound = d.reaching_time_bound(s0)
        assert bound <= s0 / d.eta
        assert abs(t[first] - bound) <= 2 * d.dt


def test_smc_reaches_the_layer_with_the_uncertain_model(robot, plant):
    # Internal model with 0.7 x masses and friction (eq. 20): the switching term still drives s
    # into the layer; observed 0.245 s against the nominal bound 0.230 s, asserted within 1.5 x
    # the bound, and it stays inside afterwards.
    d, t, s = _smc_run(robot, plant, 0.7)
    for k in range(2):
        inside = np.abs(s[:, k]) <= d.boundary_layer
        first = int(np.argmax(inside))
        assert inside[first] and np.all(inside[first:])
        assert t[first] <= 1.5 * d.reaching_time_bound(abs(s[0, k]))


def test_smc_boundary_layer_factor_at_the_default_periods(robot):
    # Inside the layer s_{k+1} = (1 - eta dt / phi) s_k: at 10 ms with the published eta, phi
    # (eq. 28) the factor is -4.67 (the layer cannot be held); at the 1 ms default 0.433.
    assert design_lotfiani_smc(robot, dt=0.01).sampled_boundary_layer_factor == pytest.approx(
        1 - 5.67 * 0.01 / 0.01, rel=1e-12)
    assert CONTROLLERS["lotfiani-smc"].default_dt == 1e-3
    d = design_lotfiani_smc(robot, dt=1e-3)
    assert d.sampled_boundary_layer_factor == pytest.approx(0.433, rel=1e-12)


# --- designs ----------------------------------------------------------------------------------

@pytest.mark.parametrize("law, gains, scale", [
    ("ctm", {"k_p": 64.0, "k_v": 16.0}, 1.0),
    ("ctm", {"k_p": 72.25, "k_v": 17.0}, 0.7),
    ("smc", {"lambda_": 22.33, "eta": 5.67, "boundary_layer": 0.01}, 1.0),
    ("smc", {"lambda_": 25.5, "eta": 4.0, "boundary_layer": 0.005}, 0.7),
])
def test_published_gains_give_a_stable_linearised_loop(robot, law, gains, scale):
    # Eq. (28) and (31) gains with the default planner, plant linearised at upright: every tilt
    # and ball eigenvalue in the left half plane, and the 1 ms sampled loop inside the unit
    # circle (yaw is uncontrolled: eigenvalues 0 and -c / I_z).
    f = design_lotfiani_ctm if law == "ctm" else design_lotfiani_smc
    d = f(robot, dt=1e-3, nominal_mass_scale=scale, nominal_friction_scale=scale, **gains)
    assert np.max(d.eig_continuous.real) < -0.05
    assert np.max(np.abs(d.eig_sampled)) < 1.0
    np.testing.assert_allclose(sorted(d.eig_yaw.real), [-0.1 / 1.0, 0.0], atol=1e-9)


def test_published_constants():
    # Eq. (24)/(28) and (31).
    assert PUBLISHED_CTM_GAINS == {"k_p": 64.0, "k_v": 16.0}
    assert PUBLISHED_SMC_GAINS == {"lambda": 22.33, "eta": 5.67, "boundary_layer": 0.01}
    assert CIRCLE_GAINS == {"k_p": 72.25, "k_v": 17.0, "lambda": 25.5, "eta": 4.0,
                            "boundary_layer": 0.005}


def test_ctm_body_loop_poles(robot):
    # s^2 + 16 s + 64: a double pole at -8 (eq. 24).
    np.testing.assert_allclose(design_lotfiani_ctm(robot).body_loop_poles, [-8, -8], atol=1e-6)


def test_registry_design_and_parameter_errors(robot):
    d = registry.design(robot, "lotfiani-ctm", params={"k_p": 72.25, "k_v": 17,
                                                         "planner": {"output_limit": 0.05}})
    assert d.k_p == 72.25 and d.planner.output_limit == 0.05 and d.dt == 0.01
    with pytest.raises(BallbotInputError, match="controller.params.k_q"):
        registry.design(robot, "lotfiani-ctm", params={"k_q": 1.0})
    with pytest.raises(BallbotInputError, match="lambda"):
        registry.design(robot, "lotfiani-smc", params={"lambda": -1.0})
    with pytest.raises(BallbotInputError, match="two actuators"):
        registry.design(load_robot("zhou-hong-ballbot"), "lotfiani-smc")
    with pytest.raises(BallbotInputError, match="model 'planar'"):
        registry.design(robot, "lotfiani-ctm", model="planar")


def test_cli_design_smc_json(capsys):
    code = main(["design", "lotfiani-cmu-ballbot", "--controller", "lotfiani-smc",
                 "--format", "json"])
    out, _ = capsys.readouterr()
    assert code in (0, None)
    data = json.loads(out)
    assert data["controller"] == "lotfiani-smc" and data["law"] == "smc"
    assert data["lambda_per_s"] == 22.33 and data["boundary_layer_rad_per_s"] == 0.01
    assert data["sample_time_s"] == 1e-3
    assert data["planner"]["rule_table_rows_error_cols_rate"][4][4] == "PVB"


def test_controller_pickles_and_is_stateless(robot):
    # Sweeps send controllers to worker processes; the law has no memory (same input, same
    # torques).
    ctrl = LotfianiController(design_lotfiani_smc(robot))
    x = _random_states(1)[0]
    ref = ReferenceSample(position=np.array([1.0, -0.5]), velocity=np.array([0.1, 0.0]))
    u = ctrl.step(0.0, x, ref)
    ctrl2 = pickle.loads(pickle.dumps(ctrl))
    np.testing.assert_array_equal(ctrl2.step(0.0, x, ref), u)
    np.testing.assert_array_equal(ctrl.step(0.0, x, ref), u)


def test_planner_tilts_towards_the_target(robot):
    # The ball must go +x: the body is commanded to pitch towards +x (theta > 0); +y: roll with
    # the top towards +y (phi < 0, params.py sign convention).
    ctrl = LotfianiController(design_lotfiani_ctm(robot))
    q_d, _, _ = ctrl.planned_body_angles(np.zeros(10), ReferenceSample(position=np.array([1, 0])))
    assert q_d[1] > 0 and q_d[0] == 0
    q_d, _, _ = ctrl.planned_body_angles(np.zeros(10), ReferenceSample(position=np.array([0, 1])))
    assert q_d[0] < 0 and q_d[1] == 0


# --- scenarios --------------------------------------------------------------------------------

def test_lotfiani_scenarios_are_built_in():
    expected = {"lotfiani-stabilize-ctm", "lotfiani-stabilize-ctm-disturbed",
                "lotfiani-line-ctm", "lotfiani-line-smc", "lotfiani-line-ctm-disturbed",
                "lotfiani-line-smc-disturbed", "lotfiani-circle-ctm", "lotfiani-circle-smc",
                "lotfiani-circle-ctm-uncertain", "lotfiani-circle-smc-uncertain"}
    assert expected == set(LOTFIANI_SCENARIOS)


def test_scenario_values_are_the_papers():
    # Eq. (21), (23), (25)-(26) with r = 0.1 m (Table 2), (29)-(31), (20).
    st = load_scenario("lotfiani-stabilize-ctm-disturbed")
    assert st.x0[IX["phi"]] == 0.2 and st.x0[IX["theta"]] == 0.2
    (pulse,) = st.disturbances
    assert pulse.torque == (4.5, 5.5, 0.0) and pulse.duration == 0.01 and pulse.start == 10.0
    line = load_scenario("lotfiani-line-smc")
    assert line.reference.velocity == (0.1, 0.1) == (line.robot.ball.radius,) * 2
    assert line.controller_params == {"lambda": 22.33, "eta": 5.67, "boundary_layer": 0.01}
    circle = load_scenario("lotfiani-circle-smc-uncertain")
    assert circle.reference.radius == 2.0 and circle.reference.omega == 0.05
    assert circle.x0[IX["y"]] == 2.22 and circle.disturbances[0].start == 20.0
    assert circle.controller_params == {"lambda": 25.5, "eta": 4.0, "boundary_layer": 0.005,
                                        "nominal_mass_scale": 0.7, "nominal_friction_scale": 0.7}
    assert load_scenario("lotfiani-circle-ctm").controller_params == {"k_p": 72.25, "k_v": 17.0}
    for name in LOTFIANI_SCENARIOS:
        sc = load_scenario(name)
        assert sc.model == "3d" and sc.robot.name == "lotfiani-cmu-ballbot"
        assert sc.sample_time == 1e-3


@pytest.mark.parametrize("name", LOTFIANI_SCENARIOS)
def test_scenario_start_runs_ok(name):
    # The first second of every scenario (the body's righting from 0.2 rad takes 0.6 s) on the
    # 3D plant, fixed-step RK4 at the sample period: status ok and finite torques.
    sc = replace(load_scenario(name), duration=1.0)
    res = run_scenario(sc, integrator="rk4", rk4_substeps=1)
    assert res.status == "ok", res.reason
    assert np.all(np.isfinite(res.inputs))


@pytest.mark.slow
@pytest.mark.parametrize("name", LOTFIANI_SCENARIOS)
def test_scenario_full_run_ok_and_yaw_bounded(name):
    # Every built-in Lotfiani scenario, full length, ends 'ok' on the 3D plant, and the
    # uncontrolled yaw stays bounded (section VI.D: psi "should only remain bounded"):
    # |psi| < 0.2 rad over the run (observed at most 0.099 rad). Fixed-step RK4 at the 1 ms
    # sample period halves the run time; the error-controlled runs of the files as written are
    # in docs/controller-lotfiani.md (same status, metrics equal to 1e-9 on the stabilisation).
    res = run_scenario(load_scenario(name), integrator="rk4", rk4_substeps=1)
    assert res.status == "ok", res.reason
    assert np.max(np.abs(res.state("psi"))) < 0.2
