"""Lotfiani's CTM/SMC law, written once (ballbot.controllers.laws.lotfiani), and its targets.

What is checked, and against what:

* the Python target (what ``LotfianiController.step`` runs) against the paper's closed forms:
  the sphere-angle errors, eq. (16) and (18)-(19) on the recorded set points, the torque clip,
  and eq. (17) twice: the plant (equal to the nominal model) given the unclipped torques
  accelerates the body at exactly v (its own generated right-hand side, an LDL solve: 1e-9
  rad/s^2), and an independent NumPy/LAPACK evaluation of eq. (17) (the formulation the
  controller had before the law: 1e-10 relative; the two differ in the order of their sums);
* the C build (double) against the Python target: 1e-12 relative over 300 random states and
  references (observed: bitwise), for CTM and SMC, with a nominal model unlike the plant, with
  and without a torque limit, commands and signals; and in the loop of the reference simulator
  (software in the loop) to 1e-12 relative at every sample;
* the float build: torques within 1e-4 of the largest |torque| of the sample (observed 3e-6:
  single precision through three small solves), the planner's set points within 1e-6 rad;
* one perturbed coefficient of the parameter record and one perturbed line of the law module
  change both targets (which still agree with each other);
* the law printed for the compiled loop (numba) gives the Python target's commands (bitwise).

The C tests skip, saying so, where the machine has no C compiler.
"""

from __future__ import annotations

import ast
import dataclasses
import math

import numpy as np
import pytest

from ballbot.controllers.base import ReferenceSample
from ballbot.controllers.fuzzy import RULE_TABLE, FuzzyPlanner
from ballbot.controllers.laws import common as common_law
from ballbot.controllers.laws import fuzzy as fuzzy_law
from ballbot.controllers.laws import lotfiani as lotfiani_law_module
from ballbot.controllers.lotfiani import (
    BODY_REFERENCE_PORTS,
    LotfianiController,
    design_lotfiani_ctm,
    design_lotfiani_smc,
    lotfiani_law,
    partition_matrix,
)
from ballbot.law.subset import LawSource, SourceModule
from ballbot.models.states import IX
from ballbot.models.threed import Ballbot3D
from ballbot.robotfile import load_robot
from ballbot.targets.c import c_library
from ballbot.targets.numba_source import law_numba_source
from ballbot.targets.sil import CLaw, CompilerNotFound, find_compiler

SCALES = np.array([2.0, 2.0, 0.2, 0.2, 3.0, 1.0, 1.0, 1.0, 1.0, 1.0])


@pytest.fixture(scope="module")
def robot():
    return load_robot("lotfiani-cmu-ballbot")


@pytest.fixture(scope="module")
def controllers(robot):
    """CTM on the robot itself, SMC on an uncertain nominal model (eq. 20); limit 2 N m."""
    ctm = LotfianiController(design_lotfiani_ctm(robot, dt=1e-3), robot, torque_limit=2.0)
    smc = LotfianiController(design_lotfiani_smc(robot, dt=1e-3, nominal_mass_scale=0.7,
                                                 nominal_friction_scale=0.7),
                             robot, torque_limit=2.0)
    return {"ctm": ctm, "smc": smc}


def _samples(n, seed=5):
    """Random states (tilts to 0.2 rad, any yaw) and references (6 entries)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        y = rng.normal(size=10) * SCALES
        r = np.concatenate([rng.normal(size=2) * 3.0, rng.normal(size=2) * 0.5, [0.0, 0.0]])
        out.append((y, r))
    return out


def _compiler_or_skip():
    try:
        find_compiler()
    except CompilerNotFound as exc:
        pytest.skip(f"no C compiler on this machine ({exc}): the C build is not tested")


def _numpy_eq17(plant, x, v):
    """Eq. (17) in NumPy/LAPACK: tau = B'_a^-1 (M_bar v + H_bar) (the test's reference)."""
    P = partition_matrix(plant.robot.ball.radius)
    M = P.T @ plant.mass_matrix(x) @ P
    h = P.T @ plant.bias(x)
    B = P.T @ plant.input_matrix(x)
    X = np.linalg.solve(B[3:].T, B[:3].T).T
    MU = M[:3] - X @ M[3:]
    hu = h[:3] - X @ h[3:]
    Gg = np.linalg.solve(MU[:, 2:], np.column_stack([MU[:, :2], hu]))
    M_bar = M[3:, :2] - M[3:, 2:] @ Gg[:, :2]
    H_bar = h[3:] - M[3:, 2:] @ Gg[:, 2]
    return np.linalg.solve(B[3:], M_bar @ v + H_bar)


# --------------------------------------------------------------------------- Python target
@pytest.mark.parametrize("law", ["ctm", "smc"])
def test_python_target_obeys_the_papers_equations(robot, law):
    # Nominal model == plant: the paper's closed forms hold sample by sample (module docstring).
    d = (design_lotfiani_ctm if law == "ctm" else design_lotfiani_smc)(robot, dt=1e-3)
    ctrl = LotfianiController(d, robot, torque_limit=2.0)
    plant = Ballbot3D(robot)
    r_ball = robot.ball.radius
    clipped = 0
    for y, r in _samples(40):
        ref = ReferenceSample(position=r[:2], velocity=r[2:4])
        tau = ctrl.step(0.0, y, ref)
        s = ctrl.signals()
        # sphere-angle errors, desired - actual: theta_s = -y / r, phi_s = x / r
        assert s["e_theta_s"] == pytest.approx(-(r[1] - y[IX["y"]]) / r_ball, rel=1e-15)
        assert s["e_phi_s"] == pytest.approx((r[0] - y[IX["x"]]) / r_ball, rel=1e-15)
        assert s["e_theta_s_dot"] == pytest.approx(-(r[3] - y[IX["y_dot"]]) / r_ball, rel=1e-15)
        assert s["e_phi_s_dot"] == pytest.approx((r[2] - y[IX["x_dot"]]) / r_ball, rel=1e-15)
        # the planner: the design's FuzzyPlanner on those errors (its data are the record's)
        q_d = np.array([s["phi_des"], s["theta_des"]])
        np.testing.assert_array_equal(
            q_d, d.planner(np.array([s["e_theta_s"], s["e_phi_s"]]),
                           np.array([s["e_theta_s_dot"], s["e_phi_s_dot"]])))
        q = y[[IX["phi"], IX["theta"]]]
        q_dot = y[[IX["phi_dot"], IX["theta_dot"]]]
        v = np.array([s["acc_phi_cmd"], s["acc_theta_cmd"]])
        if law == "ctm":  # eq. (16) with q_d_dot = q_d_ddot = 0
            np.testing.assert_allclose(v, d.k_p * (q_d - q) - d.k_v * q_dot, rtol=1e-12,
                                       atol=1e-12)
            assert math.isnan(s["s_phi"]) and math.isnan(s["s_theta"])
        else:  # eq. (18)-(19)
            sl = q_dot + d.lambda_ * (q - q_d)
            np.testing.assert_allclose([s["s_phi"], s["s_theta"]], sl, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(
                v, -d.lambda_ * q_dot - d.eta * np.clip(sl / d.boundary_layer, -1, 1),
                rtol=1e-12, atol=1e-12)
        demand = np.array([s["tau_demand_1"], s["tau_demand_2"]])
        # eq. (17): the plant's body accelerates at v under the unclipped torques
        acc = plant.dynamics(0.0, y, demand)[[IX["phi_dot"], IX["theta_dot"]]]
        np.testing.assert_allclose(acc, v, atol=1e-9)
        np.testing.assert_allclose(demand, _numpy_eq17(plant, y, v), rtol=1e-10,
                                   atol=1e-10 * np.max(np.abs(demand)))
        np.testing.assert_array_equal(tau, np.clip(demand, -2.0, 2.0))
        assert s["saturated"] == float(np.any(np.abs(demand) > 2.0))
        clipped += s["saturated"] == 1.0
    assert 0 < clipped < 40  # both sides of the limit were exercised


def test_input_coupling_vanishes_at_upright(controllers):
    ctrl = controllers["ctm"]
    ctrl.step(0.0, np.zeros(10), ReferenceSample())
    assert ctrl.signals()["input_coupling"] == 0.0
    y = np.zeros(10)
    y[IX["theta"]] = 0.1
    ctrl.step(0.0, y, ReferenceSample())
    assert 0.0 < ctrl.signals()["input_coupling"] < 0.2


def test_body_reference_rides_on_the_reference(robot):
    # A prescribed body trajectory is six more reference entries to the same law: the planner's
    # inputs are nan, v is eq. (16) with the prescribed derivatives.
    d = design_lotfiani_ctm(robot, dt=1e-3)
    traj = (np.array([0.01, -0.02]), np.array([0.1, 0.2]), np.array([-1.0, 0.5]))
    ctrl = LotfianiController(d, robot, body_reference=lambda t: traj)
    assert ctrl.definition.reference[6:] == BODY_REFERENCE_PORTS
    assert ctrl.definition.modules == LotfianiController(d, robot).definition.modules
    y = _samples(1)[0][0]
    ctrl.step(0.3, y, ReferenceSample())
    s = ctrl.signals()
    assert all(math.isnan(s[k]) for k in ("e_theta_s", "e_phi_s", "e_theta_s_dot",
                                          "e_phi_s_dot"))
    q = y[[IX["phi"], IX["theta"]]]
    q_dot = y[[IX["phi_dot"], IX["theta_dot"]]]
    np.testing.assert_allclose([s["acc_phi_cmd"], s["acc_theta_cmd"]],
                               traj[2] + d.k_v * (traj[1] - q_dot) + d.k_p * (traj[0] - q),
                               rtol=1e-12)
    assert [s["phi_des"], s["theta_des"]] == list(traj[0])


def test_params_record_holds_the_design(controllers):
    p = controllers["smc"].params
    d = controllers["smc"].design
    assert p.law == 1 and p.lam == d.lambda_ and p.eta == d.eta
    assert p.boundary_layer == d.boundary_layer and math.isnan(p.k_p)
    np.testing.assert_array_equal(p.output_peaks, d.planner.output_peaks)
    np.testing.assert_array_equal(p.rules, RULE_TABLE.ravel())
    assert p.torque_limit == 2.0 and p.ball_radius == d.nominal.ball.radius
    np.testing.assert_array_equal(p.model, Ballbot3D(d.nominal).parameters)
    np.testing.assert_array_equal(p.P, partition_matrix(d.nominal.ball.radius))
    units = {f.name: f.unit for f in controllers["smc"].definition.params.fields}
    assert units["lam"] == "1/s" and units["torque_limit"] == "N m"


def test_definition_function_gives_law_pieces(controllers):
    d = controllers["ctm"].definition
    assert d.function("plan") is fuzzy_law.plan
    with pytest.raises(KeyError, match="no law function"):
        d.function("not_a_law_function")


# --------------------------------------------------------------------------- C target
@pytest.fixture(scope="module")
def c_builds(controllers):
    _compiler_or_skip()
    return {law: CLaw.from_library(c_library(c.definition, c.params))
            for law, c in controllers.items()}


@pytest.mark.parametrize("law", ["ctm", "smc"])
def test_c_double_equals_python_target(controllers, c_builds, law):
    ctrl = controllers[law]
    py = ctrl.definition.instance(ctrl.params)
    lib = c_builds[law]
    lib.reset()
    for y, r in _samples(300, seed=11):
        a = py.step(y, r)
        b = lib.step(y, r)
        sa, sb = py.signal_values(), lib.signal_values()
        assert sa.keys() == sb.keys()
        for key, value in sa.items():
            if math.isnan(value):
                assert math.isnan(sb[key]), key
            else:
                assert sb[key] == pytest.approx(value, rel=1e-12, abs=1e-300), key
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=0.0)


def test_c_build_in_the_loop_gives_the_python_run(controllers):
    # Software in the loop: the C build in place of the Python target in the reference
    # simulator (a tilted start, a line to follow, a 1 N m limit clipping the first samples):
    # the commanded torques of every sample to 1e-12 relative (observed: equal).
    _compiler_or_skip()
    from ballbot.scenarios import load_scenario
    from ballbot.simulation import simulate

    sc = load_scenario("lotfiani-line-smc-disturbed")
    ctrl = LotfianiController(controllers["smc"].design, sc.robot, torque_limit=1.0)
    sil = ctrl.with_runner(CLaw.from_library(c_library(ctrl.definition, ctrl.params)))
    assert isinstance(sil, LotfianiController) and sil.runner is not ctrl.runner
    plant = Ballbot3D(sc.robot)
    kw = dict(x0=sc.x0, t_final=0.5, reference=sc.reference, integrator="rk4", rk4_substeps=1)
    a, b = simulate(plant, ctrl, **kw), simulate(plant, sil, **kw)
    assert a.status == b.status == "ok"
    assert np.any(np.abs(a.commanded_inputs) == 1.0)
    np.testing.assert_allclose(b.commanded_inputs, a.commanded_inputs, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(b.signals["s_phi"], a.signals["s_phi"], rtol=1e-12, atol=0.0)


def test_c_build_with_a_prescribed_body_trajectory(robot):
    _compiler_or_skip()
    d, p = lotfiani_law(design_lotfiani_smc(robot, dt=1e-3), math.inf, body_reference=True)
    py, lib = d.instance(p), CLaw.from_library(c_library(d, p))
    rng = np.random.default_rng(3)
    for y, r in _samples(50, seed=4):
        r = np.concatenate([r, rng.normal(size=6) * 0.1])
        np.testing.assert_allclose(lib.step(y, r), py.step(y, r), rtol=1e-12, atol=0.0)
        assert math.isnan(lib.signal_values()["e_phi_s"])


def test_c_float_build_within_its_bound(controllers):
    _compiler_or_skip()
    ctrl = controllers["smc"]
    d, p = ctrl.definition, ctrl.params
    py, lib = d.instance(p), CLaw.from_library(c_library(d, p, real="float"))
    assert lib.info["real"] == "float"
    worst = 0.0
    for y, r in _samples(300, seed=12):
        py.step(y, r)
        lib.step(y, r)
        sa, sb = py.signal_values(), lib.signal_values()
        demand = np.array([sa["tau_demand_1"], sa["tau_demand_2"]])
        demand_c = np.array([sb["tau_demand_1"], sb["tau_demand_2"]])
        err = float(np.max(np.abs(demand_c - demand)) / np.max(np.abs(demand)))
        worst = max(worst, err)
        for key in ("phi_des", "theta_des"):
            assert abs(sb[key] - sa[key]) <= 1e-6
    assert worst < 1e-4


# --------------------------------------------------------------------------- perturbations
def _demands(definition, params, samples):
    """Unclipped torques of the Python target and of the C build, shape (n, 2) each."""
    py = definition.instance(params)
    lib = CLaw.from_library(c_library(definition, params))
    a, b = [], []
    for y, r in samples:
        py.step(y, r)
        lib.step(y, r)
        a.append(py.signals.demand.copy())
        c = lib.signal_values()
        b.append([c["tau_demand_1"], c["tau_demand_2"]])
    return np.array(a), np.array(b)


def test_perturbing_a_coefficient_or_a_line_changes_every_target(controllers, changed_module):
    _compiler_or_skip()
    ctrl = controllers["ctm"]
    d, p = ctrl.definition, ctrl.params
    samples = _samples(20, seed=21)
    base_py, base_c = _demands(d, p, samples)
    np.testing.assert_allclose(base_c, base_py, rtol=1e-12, atol=0.0)
    # one coefficient: the body mass of the nominal model (m_a, entry 4 of the parameters)
    assert d.params.field("model").doc.endswith("PARAMETER_NAMES)")
    model = p.model.copy()
    model[4] *= 1.01
    coef_py, coef_c = _demands(d, p._replace(model=model), samples)
    # one line: eq. (16)'s proportional term with the wrong sign of the error
    mod = changed_module(lotfiani_law_module, "p.k_p * (q_d - q), math.nan",
                         "p.k_p * (q_d + q), math.nan", "perturbed_lotfiani_law")
    d_line = dataclasses.replace(d, modules=(mod, fuzzy_law, common_law))
    assert "(q_d + q)" in c_library(d_line, p).source
    assert "(q_d + q)" not in c_library(d, p).source
    line_py, line_c = _demands(d_line, p, samples)
    for py, c in ((coef_py, coef_c), (line_py, line_c)):
        np.testing.assert_allclose(c, py, rtol=1e-12, atol=0.0)  # the targets still agree
        # ... and both moved, at every sample
        assert np.all(np.abs(py - base_py) > 1e-6 * np.abs(base_py))
        assert np.all(np.abs(c - base_c) > 1e-6 * np.abs(base_c))


# --------------------------------------------------------------------------- numba target
def test_numba_printing_passes_the_row_and_real_tuples(controllers):
    # Fast check of the printed text: a helper taking a whole record gets the row, and the
    # model's tuples (which hold an integer -1) are returned as reals.
    text = law_numba_source(controllers["ctm"].definition, "lf", jit_line="@njit")
    tree = ast.parse(text)
    calls = {n.func.id: len(n.args) for n in ast.walk(tree)
             if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}
    assert calls["lf_nominal_model"] == 4 and calls["lf_solve_small"] == 4  # (p|w, ..., row__)
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef)
              and n.name == "lf_nom_drive_jacobian")
    ret = fn.body[-1]
    assert all(isinstance(e, ast.Call) and e.func.id == "float" for e in ret.value.elts)


@pytest.mark.slow
def test_numba_printed_law_equals_python_target(controllers, module_from_text):
    # The law printed for the compiled loop, both rows (CTM, SMC with another nominal model) of
    # one stacked record: the Python target's commands, bitwise. Slow: numba compiles the
    # nominal model's functions (~15 s).
    pytest.importorskip("numba")
    ctm, smc = controllers["ctm"], controllers["smc"]
    d = ctm.definition
    assert smc.definition is d
    text = ("import math\nfrom numba import njit\n\n" + law_numba_source(
        d, "lf", jit_line="@njit(cache=False, error_model='numpy', nogil=True, _nrt=False)",
        entry_jit_line="@njit(cache=False, error_model='numpy', nogil=True)"))
    module = module_from_text("printed_lotfiani", text)
    P = d.params.stack([ctm.params, smc.params])
    S, W, sig = d.state.rows(2), d.work.rows(2), d.signals.rows(2)
    pys = [c.definition.instance(c.params) for c in (ctm, smc)]
    for y, r in _samples(100, seed=31):
        for row, py in enumerate(pys):
            u = np.zeros(2)
            module.lf_step(P, S, W, y, r, u, sig, row)
            np.testing.assert_array_equal(u, py.step(y, r))
            np.testing.assert_array_equal(sig.demand[row], py.signals.demand)


# --------------------------------------------------------------------------- the subset
def test_subset_nan_constant_is_nan_in_every_printing():
    # math.nan is in the subset, and a module constant that is nan inlines as nan (it used to
    # become inf): the unparsed source the numba printer writes evaluates to nan.
    text = ("import math\nNAN_C = math.nan\n\ndef f(x: float) -> float:\n"
            "    return x + NAN_C + math.nan\n")
    ns = {"math": math, "NAN_C": math.nan}
    src = LawSource([SourceModule(text, "nan_law.py", ns)])
    src.check("f")
    body = src.normalized("f").body[0].value
    values = [eval(ast.unparse(n)) for n in (body.left.right, body.right)]  # noqa: S307
    assert all(math.isnan(v) for v in values)


def test_fuzzy_planner_is_the_law_function():
    # FuzzyPlanner evaluates ballbot.controllers.laws.fuzzy.plan point by point (no copy).
    p = FuzzyPlanner(error_scale=2.0, rate_scale=0.5, output_limit=0.2)
    mu = [0.0] * 5
    expected = fuzzy_law.plan(0.7, -0.1, 2.0, 0.5, p.output_peaks.tolist(),
                              RULE_TABLE.ravel().tolist(), mu, list(mu))
    assert float(p(0.7, -0.1)) == expected
