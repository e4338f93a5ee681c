"""The compiled fast path (ballbot.fastsim) against the reference simulator and itself.

Tolerances. RK4: the compiled loop evaluates the same generated equations with the same RK4
arithmetic on the same time grid, so states agree to rounding; we assert 1e-12 (observed
~1e-16). RK45: the same Dormand-Prince algorithm and step control as scipy's RK45; a step
decision may differ at the last bit, so at rtol 1e-10 we assert 1e-8 (observed ~1e-16). Batch
against single runs: bitwise. Linear forms against the Python controllers: 1e-12 relative to
the size of the terms.
"""

from __future__ import annotations

import ast
import dataclasses
import math
import sys

import numpy as np
import pytest

from ballbot.controllers.base import ReferenceSample
from ballbot.controllers.registry import make_controller
from ballbot.fastsim.linear_controller import NotLinearError, to_linear_controller
from ballbot.metrics import summary_metrics
from ballbot.models.factory import make_plant
from ballbot.params import Friction
from ballbot.robotfile import load_robot
from ballbot.scenarios import effective_torque_limit, load_scenario, scenario_controller
from ballbot.simulation import ForceImpulse, Ramp, TorquePulse, simulate

numba = pytest.importorskip("numba")

from ballbot.fastsim import (  # noqa: E402  (after the numba check)
    FastPathUnavailable,
    require_numba,
    simulate_batch,
    simulate_fast,
)
from ballbot.models.threed import Ballbot3D  # noqa: E402


@pytest.fixture(scope="module")
def pham():
    return load_robot("pham-ball-segway")


@pytest.fixture(scope="module")
def pham_plant(pham):
    return Ballbot3D(pham)


@pytest.fixture(scope="module")
def rough_pham(pham):
    """Pham's robot with friction at both contacts (Pham gives none), for the friction code."""
    return dataclasses.replace(pham, friction=Friction(
        ball_ground_viscous=0.5, ball_ground_coulomb=1.0, ball_body_viscous=0.1,
        ball_body_coulomb=0.05, smoothing_velocity=0.01))


def _scenario_kwargs(s, t_final):
    return dict(x0=s.x0, t_final=t_final, reference=s.reference, disturbances=s.disturbances,
                torque_limit=effective_torque_limit(s), fall_tilt=s.fall_tilt)


# --------------------------------------------------------------------------- linear forms
def _random_inputs(rng):
    y = rng.normal(size=10) * 0.3
    y[4] = rng.uniform(-10.0, 10.0)  # yaw beyond +-pi: wrapping and the heading frame
    ref = ReferenceSample(position=rng.normal(size=2), velocity=0.2 * rng.normal(size=2),
                          yaw=rng.uniform(-4.0, 4.0), yaw_rate=rng.normal())
    return y, ref


def _lti_kernel(options, ctrl):
    """The kernel module of a linear controller, its law and its records (one row)."""
    from ballbot.fastsim.batch import controller_law
    from ballbot.fastsim.compiled import law_records, load_kernel

    law, params, definition = controller_law(to_linear_controller(ctrl))
    kernel = load_kernel(options, law)
    return kernel, law, definition, law_records(kernel, law, [params])


def test_compiled_law_step_equals_the_python_law(pham_plant, pham):
    """The kernel's controller sample (the printed law on the kernel's records) against the
    controller's Python step (the same law run in Python): 200 random samples with yaw beyond
    +-pi and saturation; rounding only (1e-12 N m, observed 0)."""
    ctrl = make_controller(pham, "pham-double-loop", torque_limit=2.5, dt=0.015)
    kernel, _, _, rec = _lti_kernel(pham_plant.options, ctrl)
    rng = np.random.default_rng(2)
    ctrl.reset()
    kernel.law_reset(rec.params, rec.state, 0)
    u = np.zeros(3)
    for _ in range(200):
        y, ref = _random_inputs(rng)
        r = np.array([*ref.position, *ref.velocity, ref.yaw, ref.yaw_rate])
        kernel.law_step(rec.params, rec.state, rec.work, y, r, u, rec.signals, 0)
        expected = ctrl.step(0.0, y, ref)
        np.testing.assert_allclose(u, expected, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(rec.state.xc[0], ctrl.state_vector, rtol=0.0, atol=1e-13)


def test_kernel_module_runs_the_law_printed_from_its_definition(pham_plant, pham):
    """The kernel module holds the LTI law as ballbot.targets.numba_source prints it from the
    definition, and the loops call it; no hand-written controller is left in it."""
    from ballbot.fastsim import compiled
    from ballbot.targets.numba_source import law_numba_source

    kernel, law, definition, _ = _lti_kernel(pham_plant.options, make_controller(
        pham, "pham-double-loop", dt=0.015))
    text = open(kernel.__file__, encoding="utf-8").read()
    printed = law_numba_source(definition, "_lti", jit_line=compiled._LAW_INLINE_JIT_LINE,
                               entry_jit_line=compiled._LAW_JIT_LINE)
    assert printed in text
    assert "_law_step = _lti_step\n" in text and "_law_reset = _lti_reset\n" in text
    for gone in ("controller_update", "lotfiani_update", "CONTROLLER", "_solve_small"):
        assert gone not in text
    # every controller function of the module is one of the printed law's
    import ast

    defined = {n.name for n in ast.parse(text).body if isinstance(n, ast.FunctionDef)}
    law_fns = {n.name for n in ast.parse(printed).body if isinstance(n, ast.FunctionDef)}
    assert {"_lti_step", "_lti_reset"} <= law_fns <= defined
    assert not {n for n in defined - law_fns if n.startswith("_lti_")}


def test_kernel_functions_without_a_python_wrapper_are_the_templates_own(pham_plant, pham):
    """numba crashes the interpreter when a function compiled without its CPython wrapper is
    called from Python: only the template's internal functions and the law's printed ones
    (leading underscore) go without; the loops, the model's functions and the law's Python
    entries can be called."""
    from numba.core.registry import CPUDispatcher

    kernel = _lti_kernel(pham_plant.options, make_controller(pham, "lqr", dt=0.01))[0]
    dispatchers = {k: v for k, v in vars(kernel).items() if isinstance(v, CPUDispatcher)}
    bare = {k for k, v in dispatchers.items() if v.targetoptions.get("no_cpython_wrapper")}
    assert bare and all(k.startswith("_") for k in bare)
    assert {"run_block_rk4", "run_one_rk45", "law_step", "law_reset", "rhs_one",
            "rhs_lanes"} <= set(dispatchers) - bare


def test_law_records_are_one_importable_class_per_record(pham, rough_pham):
    """Kernel modules of one law (here: with and without friction terms) take the law's records
    as the same classes, attributes of ballbot.fastsim.layouts: numba's disk cache names them
    (pickled by reference), and a second class of the same fields would send the calls of one
    module through numba's slow search for a compatible signature."""
    import pickle

    ctrl = make_controller(pham, "lqr", dt=0.01)
    a = _lti_kernel(Ballbot3D(pham).options, ctrl)
    b = _lti_kernel(Ballbot3D(rough_pham).options, ctrl)
    assert a[0] is not b[0]  # two kernel modules
    for rec_a, rec_b in zip(a[3], b[3], strict=True):
        cls = type(rec_a)
        assert cls is type(rec_b)
        assert cls.__module__ == "ballbot.fastsim.layouts"
        assert pickle.loads(pickle.dumps(cls)) is cls


def test_a_perturbed_coefficient_changes_the_compiled_loop(pham):
    """One entry of D changed in the controller's parameters: the compiled loop's torques
    change, and equal the reference simulator's run of the changed controller (rounding)."""
    s = load_scenario("pham-impulse").with_model("3d")
    plant, ctrl = make_plant(s.robot, "3d"), scenario_controller(s)
    form = to_linear_controller(ctrl)
    D = np.array(form.D)
    D[0, 2] *= 1.05  # the first torque's gain on the roll angle
    changed = dataclasses.replace(form, D=D)
    kw = _scenario_kwargs(s, 1.0)
    kw["x0"] = np.array(kw["x0"], dtype=float)
    kw["x0"][2] = math.radians(2.0)  # a roll to correct (the kick comes later)
    base = simulate_fast(plant, form, **kw)
    fast = simulate_fast(plant, changed, **kw)
    ref = simulate(plant, changed.controller(), integrator="rk4", rk4_substeps=15, **kw)
    assert np.max(np.abs(fast.inputs - base.inputs)) > 1e-4
    np.testing.assert_allclose(fast.inputs, ref.inputs, rtol=0.0, atol=1e-10)
    np.testing.assert_allclose(fast.states, ref.states, rtol=0.0, atol=1e-12)


@pytest.mark.slow  # compiles a kernel module for the changed law (tens of seconds)
def test_a_perturbed_line_of_the_law_changes_the_compiled_loop(changed_module, monkeypatch):
    """The LTI law's module copied with one operator changed (the integrator update's sign):
    the kernel generated from that definition runs the changed law, sample for sample what the
    changed law gives in Python, and no longer what the real one gives."""
    from ballbot.controllers.law_controller import LawController
    from ballbot.controllers.laws import common
    from ballbot.controllers.laws import lti as lti_module
    from ballbot.controllers.lti import lti_law
    from ballbot.fastsim import batch as batch_module

    line = "        s.xc[j] = s.xc[j] + w.dx[j]\n"
    changed = changed_module(lti_module, line, line.replace(" + ", " - "), "lti_changed")

    def changed_law(form):
        definition, params = lti_law(form)
        return dataclasses.replace(definition, modules=(changed, common)), params

    s = load_scenario("pham-impulse").with_model("3d")
    plant, ctrl = make_plant(s.robot, "3d"), scenario_controller(s)
    kw = _scenario_kwargs(s, 1.0)
    kw["x0"] = np.array(kw["x0"], dtype=float)
    kw["x0"][2] = math.radians(2.0)  # a roll to correct: the integrators move
    base = simulate_fast(plant, ctrl, **kw)
    monkeypatch.setattr(batch_module, "lti_law", changed_law)
    fast = simulate_fast(plant, ctrl, **kw)
    definition, params = changed_law(to_linear_controller(ctrl))
    python = LawController(definition, params, name="changed")
    ref = simulate(plant, python, integrator="rk4", rk4_substeps=15, **kw)
    assert np.max(np.abs(fast.inputs - base.inputs)) > 1e-4
    np.testing.assert_allclose(fast.inputs, ref.inputs, rtol=0.0, atol=1e-10)
    np.testing.assert_allclose(fast.states, ref.states, rtol=0.0, atol=1e-12)


def test_nonlinear_controller_has_no_linear_form():
    class Sliding:
        name = "smc"

    with pytest.raises(NotLinearError, match="no linear"):
        to_linear_controller(Sliding())


def test_missing_numba_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "numba", None)
    with pytest.raises(FastPathUnavailable, match=r"pip install 'ballbot\[fast\]'"):
        require_numba()


# --------------------------------------------------------------------------- printed order
def _plain(source, namespace):
    """Run printed kernel functions as plain Python (the decorator a no-op; a function lowered
    by ballbot.fastsim.irprint runs as the printed Python function it is lowered from)."""
    ns = dict(namespace, njit=lambda **kw: (lambda f: f))

    def straight_line(text, arrays):
        exec(text, ns)
        return ns[ast.parse(text).body[0].name]

    ns["straight_line"] = straight_line
    exec("from math import cos, sin, sqrt, tan, tanh\n" + source, ns)
    return ns


def test_scheduled_code_computes_bitwise_the_generated_code(rough_pham):
    """rhs_one (critical path first) and rk4_step_one (4 stages interleaved) only reorder the
    generated statements: as plain Python they give bitwise the generated rhs and its RK4 step
    (the arithmetic of run_block_rk4), and so do the compiled functions."""
    from ballbot.fastsim import model_source as ms
    from ballbot.fastsim.schedule import rk4_step_source
    from ballbot.models import threed

    plant = Ballbot3D(rough_pham)
    opts = plant.options
    gen = threed.numeric_module(opts)
    text = ms.model_module_text(opts)[1]
    rhs = ms._Rhs(ms._function(text, "rhs"), len(threed.PARAMETER_NAMES))
    step_src = rk4_step_source(rhs.stmts, rhs.outputs, rhs.unpack, opts.n_x, ms.JIT_LINE)
    ns = _plain(rhs.prepare_source() + ms.rhs_one_source(rhs) + step_src, {})
    kernel = _lti_kernel(opts, make_controller(rough_pham, "lqr", dt=0.01))[0]
    p = np.ascontiguousarray(plant.parameters, dtype=float)
    px = np.empty(kernel.N_PX)
    ns["prepare_parameters"](p, px)
    rng = np.random.default_rng(5)
    for _ in range(20):
        x = rng.normal(size=opts.n_x) * 0.5
        x[5:] *= 0.05  # velocities where the smoothed Coulomb terms are not saturated
        T, Q = rng.normal(size=3), np.zeros(opts.n_q)
        h = 1e-3
        dx = np.empty(opts.n_x)
        ns["rhs_one"](x, T, Q, px, dx)
        assert np.array_equal(dx, np.asarray(gen.rhs(x, T, Q, p), dtype=float))
        ks, xt = [], x
        for c in (0.5 * h, 0.5 * h, h, None):  # the template's RK4 step, statement by statement
            k = np.asarray(gen.rhs(xt, T, Q, p), dtype=float)
            ks.append(k)
            if c is not None:
                xt = np.array([x[i] + c * k[i] for i in range(opts.n_x)])
        k1, k2, k3, k4 = ks
        h6 = h / 6.0
        want = np.array([x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                         for i in range(opts.n_x)])
        xn, xk = np.empty(opts.n_x), np.empty(opts.n_x)
        ns["rk4_step_one"](x, T, Q, px, h, 0.5 * h, h6, xn)
        assert np.array_equal(xn, want)
        kernel.rk4_step_one(x, T, Q, px, h, 0.5 * h, h6, xk)  # compiled: IEEE-strict
        assert np.array_equal(xk, want)
        kernel.rhs_one(x, T, Q, px, dx)
        assert np.array_equal(dx, k1)


@pytest.mark.parametrize("changed", ["schedule.py", "kernel/loops.py", "layouts.py", "irprint.py"])
def test_kernel_key_covers_the_generator_and_the_templates(tmp_path, monkeypatch, changed):
    """A changed scheduler, template part or layout gives a new kernel key (no stale kernel)."""
    import shutil

    from ballbot.fastsim import compiled

    before = compiled._generator_digest()
    copy = tmp_path / "fastsim"
    shutil.copytree(compiled._HERE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    with open(copy / changed, "a", encoding="utf-8") as fh:
        fh.write("\n# changed\n")
    monkeypatch.setattr(compiled, "_HERE", copy)
    monkeypatch.setattr(compiled, "_KERNEL_DIR", copy / "kernel")
    compiled._generator_digest.cache_clear()
    try:
        assert compiled._generator_digest() != before
    finally:
        compiled._generator_digest.cache_clear()
        compiled._kernel_key.cache_clear()


# --------------------------------------------------------------------------- vs reference
@pytest.mark.parametrize("name, t_final", [("pham-balance", 10.0), ("pham-impulse", 16.0)])
def test_rk4_equals_reference(name, t_final):
    """Same grid and arithmetic as simulate(integrator='rk4'): equal to rounding."""
    s = load_scenario(name).with_model("3d")
    plant, ctrl = make_plant(s.robot, "3d"), scenario_controller(s)
    kw = _scenario_kwargs(s, t_final)
    fast = simulate_fast(plant, ctrl, integrator="rk4", step=1e-3, **kw)
    ref = simulate(plant, ctrl, integrator="rk4", rk4_substeps=15, **kw)
    assert fast.status == ref.status == "ok"
    np.testing.assert_array_equal(fast.time, ref.time)
    np.testing.assert_allclose(fast.states, ref.states, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(fast.inputs, ref.inputs, rtol=0.0, atol=1e-10)
    np.testing.assert_allclose(fast.references, ref.references, rtol=0.0, atol=0.0)
    # the law's signals at every sample (the last row repeats the last sample's), named and
    # in the order of the reference's
    assert list(fast.signals) == list(ref.signals) and "tau_demand_1" in fast.signals
    assert fast.signal_units == ref.signal_units
    for key, values in ref.signals.items():
        np.testing.assert_allclose(fast.signals[key], values, rtol=0.0, atol=1e-10, err_msg=key)
    if name == "pham-impulse":  # the kick moved the robot: the comparison is not trivial
        assert np.max(np.abs(ref.states[ref.time > 15.0, 2])) > math.radians(0.3)


@pytest.mark.parametrize("name, t_final", [("pham-balance", 3.0), ("pham-impulse", 16.0)])
def test_rk45_equals_reference_at_tight_tolerance(name, t_final):
    s = load_scenario(name).with_model("3d")
    plant, ctrl = make_plant(s.robot, "3d"), scenario_controller(s)
    kw = _scenario_kwargs(s, t_final)
    fast = simulate_fast(plant, ctrl, integrator="rk45", rtol=1e-10, atol=1e-12, **kw)
    ref = simulate(plant, ctrl, integrator="rk45", rtol=1e-10, atol=1e-12, **kw)
    assert fast.status == ref.status == "ok"
    np.testing.assert_allclose(fast.states, ref.states, rtol=0.0, atol=1e-8)


def test_friction_saturation_torque_pulse_and_lqr_equal_reference(rough_pham):
    """Friction terms, a torque limit that clips, a torque pulse, the three linear controllers."""
    plant = Ballbot3D(rough_pham)
    assert plant.options.friction
    x0 = np.zeros(10)
    x0[[2, 3, 4]] = math.radians(3.0), math.radians(-3.0), 2.0
    dist = (TorquePulse(start=0.5, duration=0.2, torque=(0.0, 0.0, 8.0)),
            ForceImpulse(start=1.0, duration=0.05, force=(30.0, -20.0, 0.0), height=0.5))
    ref_traj = Ramp(target=(0.3, -0.2), speed=0.2)
    for kind, limit in (("pham-double-loop", 10.0), ("lqr", 20.0), ("zhou-multiloop", 20.0)):
        ctrl = make_controller(rough_pham, kind, dt=0.015, torque_limit=limit)
        kw = dict(x0=x0, t_final=2.0, reference=ref_traj, disturbances=dist,
                  torque_limit=limit)
        fast = simulate_fast(plant, ctrl, **kw)
        ref = simulate(plant, ctrl, integrator="rk4", rk4_substeps=15, **kw)
        assert (fast.status, fast.t_end) == (ref.status, pytest.approx(ref.t_end, abs=1e-12))
        assert ref.status == "ok" or kind == "zhou-multiloop"  # Zhou's gains: not for Pham's
        assert np.any(np.abs(ref.commanded_inputs) >= limit - 1e-12)  # the limit was reached
        np.testing.assert_allclose(fast.states, ref.states, rtol=0.0, atol=1e-11)
        np.testing.assert_allclose(fast.inputs, ref.inputs, rtol=0.0, atol=1e-9)
        # commanded = the controller's output after its own clip, as the reference records it
        # (not the unclipped linear command), so saturation metrics agree too
        np.testing.assert_allclose(fast.commanded_inputs, ref.commanded_inputs, rtol=0.0,
                                   atol=1e-9)
        m_fast, m_ref = summary_metrics(fast), summary_metrics(ref)
        for key in ("max_commanded_torque_Nm", "saturation_fraction"):
            assert m_fast[key][0] == pytest.approx(m_ref[key][0], rel=1e-9, abs=1e-12), key


def test_fall_is_detected_as_the_reference(pham, pham_plant):
    none = make_controller(pham, "none", dt=0.015)
    x0 = np.zeros(10)
    x0[3] = math.radians(10.0)
    kw = dict(x0=x0, t_final=5.0, fall_tilt=math.radians(30.0))
    fast = simulate_fast(pham_plant, none, **kw)
    ref = simulate(pham_plant, none, integrator="rk4", rk4_substeps=15, **kw)
    assert fast.status == ref.status == "fell"
    assert fast.t_end == pytest.approx(ref.t_end, abs=1e-12)
    np.testing.assert_allclose(fast.states, ref.states, rtol=0.0, atol=1e-12)
    tilt = math.acos(math.cos(fast.states[-1, 2]) * math.cos(fast.states[-1, 3]))
    assert tilt == pytest.approx(math.radians(30.0), abs=1e-9)
    x0[3] = math.radians(40.0)  # already fallen: one row, t_end 0
    fast = simulate_fast(pham_plant, none, x0=x0, t_final=1.0)
    assert (fast.status, fast.t_end, fast.time.shape) == ("fell", 0.0, (1,))
    batch = simulate_batch(pham_plant, none, x0=np.array([x0, 0.25 * x0]), t_final=0.1)
    assert batch.status_names.tolist() == ["fell", "ok"]


def test_fall_at_the_last_sample_leaves_no_row_after_it(pham, pham_plant):
    """A run exactly at the fall tilt at t = 0 (the margin is 0, not below) falls in its first
    step, and the crossing is the step's start: the block ends the run at the step's end for
    now, and finish_falls moves the end back to t = 0 and drops the row it added after the
    sample. The reference records the one sample row too."""
    none = make_controller(pham, "none", dt=0.015)
    x0 = np.zeros(10)
    x0[3] = 0.3
    kw = dict(x0=x0, t_final=0.5, fall_tilt=0.3)
    fast = simulate_fast(pham_plant, none, **kw)
    ref = simulate(pham_plant, none, integrator="rk4", **kw)
    assert (ref.status, ref.t_end, ref.time.shape) == ("fell", 0.0, (1,))
    assert (fast.status, fast.t_end, fast.time.shape) == ("fell", 0.0, (1,))
    np.testing.assert_array_equal(fast.states, ref.states)
    batch = simulate_batch(pham_plant, none, x0=np.tile(x0, (20, 1)), record=True, **{
        k: v for k, v in kw.items() if k != "x0"})
    assert batch.status_names.tolist() == ["fell"] * 20
    np.testing.assert_array_equal(batch.n_rows, 1)
    assert np.isnan(batch.time[:, 1:]).all() and np.isnan(batch.states[:, 1:]).all()
    assert np.isnan(batch.law_signals[:, 1:]).all()


def test_the_fall_crossing_is_compiled_only_when_a_run_falls():
    """The RK4 loop leaves the crossing inside a step to finish_falls, a second entry that
    numba compiles (or loads) only when a run has fallen: a fresh process that runs only
    upright rollouts has not compiled it; its first fall has."""
    import subprocess

    code = (
        "import math, numpy as np\n"
        "from ballbot.controllers.registry import make_controller\n"
        "from ballbot.fastsim import compiled, simulate_fast\n"
        "from ballbot.models.threed import Ballbot3D\n"
        "from ballbot.robotfile import load_robot\n"
        "pham = load_robot('pham-ball-segway')\n"
        "plant, none = Ballbot3D(pham), make_controller(pham, 'none', dt=0.015)\n"
        "x0 = np.zeros(10)\n"
        "x0[3] = math.radians(1.0)\n"
        "up = simulate_fast(plant, none, x0=x0, t_final=0.3)\n"
        "(kernel,) = compiled._KERNELS.values()\n"
        "n_up = len(kernel.finish_falls.signatures)\n"
        "x0[3] = math.radians(25.0)\n"
        "down = simulate_fast(plant, none, x0=x0, t_final=2.0)\n"
        "print(up.status, n_up, down.status, len(kernel.finish_falls.signatures))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=600)
    assert out.stdout.split() == ["ok", "0", "fell", "1"]


def test_no_kernel_function_is_called_with_an_integer_literal():
    """numba compiles a function called from compiled code once for each literal argument
    value: ``f(x, 0)`` and ``f(x, 1)`` are two compiles, and ``f(x, FELL)`` a third (the heading
    rotation was compiled five times, _stop_lane three). The kernel's template calls none of
    its own functions with an int constant, except those inlined (numba's inlining types the
    body in place: no compile of its own)."""
    from pathlib import Path

    import ballbot.fastsim.kernel as kernel_pkg

    codes = {"OK", "FELL", "DIVERGED", "FAILED"}
    trees = {p.name: ast.parse(p.read_text(encoding="utf-8"))
             for p in Path(kernel_pkg.__file__).parent.glob("*.py")}
    inlined, functions = set(), set()
    for tree in trees.values():
        for fn in (n for n in tree.body if isinstance(n, ast.FunctionDef)):
            jitted = [d for d in fn.decorator_list if "njit" in ast.unparse(d)]
            if jitted:
                functions.add(fn.name)
            for d in jitted:
                if isinstance(d, ast.Call) and any(
                        k.arg == "inline" and isinstance(k.value, ast.Constant)
                        and k.value.value == "always" for k in d.keywords):
                    inlined.add(fn.name)
    assert {"_stop_lane", "_controller_sample", "_record"} <= functions
    bad = []
    for name, tree in trees.items():
        for call in (n for n in ast.walk(tree) if isinstance(n, ast.Call)):
            f = call.func
            if not (isinstance(f, ast.Name) and f.id in functions - inlined):
                continue
            for a in call.args:
                if (isinstance(a, ast.Constant) and type(a.value) is int) or (
                        isinstance(a, ast.Name) and a.id in codes):
                    bad.append(f"{name}:{call.lineno}: {ast.unparse(call)}")
    assert not bad, bad


def test_non_finite_is_diverged_and_bad_torques_failed(pham, pham_plant):
    x0 = np.zeros(10)
    x0[2] = 0.01
    ctrl = make_controller(pham, "pham-double-loop", dt=0.015)
    params = np.array(pham_plant.parameters)
    params[[1, 3, 4, *range(6, 18)]] = 0.0  # no mass, no inertia: M = 0, the solve gives NaN
    out = simulate_batch(pham_plant, ctrl, x0=x0, t_final=1.0, parameters=params, record=True)
    assert out.status_names.tolist() == ["diverged"]
    assert out.t_end[0] == 0.0
    np.testing.assert_array_equal(out.x_end[0], x0)
    assert out.result(0).status == "diverged"
    lti = to_linear_controller(ctrl)
    bad = dataclasses.replace(lti, u0=np.full(lti.n_u, math.nan))
    res = simulate_fast(pham_plant, bad, x0=x0, t_final=1.0)
    assert (res.status, res.t_end) == ("failed", 0.0)
    assert "non-finite torques" in res.reason


def test_block_stops_lanes_as_lone_runs_do(pham, pham_plant):
    """One block of 16 lanes in which lanes fall at t = 0, fall mid-run and diverge at their
    first step while the others balance: each lane stops as its lone run does (the block's
    checks are vectorised across lanes, the lone run's are not), bitwise, and a diverged lane
    keeps its last finite state (here x0: its first step overflows)."""
    ctrl = make_controller(pham, "none", dt=0.015)  # no torque: a tilted lane falls
    rng = np.random.default_rng(11)
    x0 = np.zeros((16, 10))
    x0[:12, 2:4] = np.radians(rng.uniform(-25.0, 25.0, (12, 2)))
    x0[:, 4] = rng.uniform(-3.0, 3.0, 16)  # lanes 12-15 upright: they stay up
    x0[1, 2] = math.radians(40.0)  # beyond the fall tilt at t = 0
    x0[6, 7] = 1e170  # finite, but its squares overflow: diverges at its first step
    x0[9, 5] = 1e160
    kw = dict(t_final=2.0, fall_tilt=math.radians(30.0))
    block = simulate_batch(pham_plant, ctrl, x0=x0, parallel=False, **kw)
    names = block.status_names.tolist()
    assert names[1] == "fell" and block.t_end[1] == 0.0
    assert names[6] == names[9] == "diverged"
    assert block.t_end[6] == block.t_end[9] == 0.0
    np.testing.assert_array_equal(block.x_end[[6, 9]], x0[[6, 9]])
    mid = [i for i in range(16) if names[i] == "fell" and block.t_end[i] > 0.0]
    assert len(mid) >= 8 and len(set(block.t_end[mid])) == len(mid)  # falls at their own times
    assert names[12:] == ["ok"] * 4
    for i in range(16):
        lone = simulate_fast(pham_plant, ctrl, x0=x0[i], **kw)
        assert lone.status == names[i], i
        assert lone.t_end == block.t_end[i], i
        np.testing.assert_array_equal(lone.states[-1], block.x_end[i])


# --------------------------------------------------------------------------- batch
def test_batch_equals_single_runs_bitwise(rough_pham):
    """Blocks (vectorised lanes, padded) and lone runs give exactly the single-run numbers."""
    plant = Ballbot3D(rough_pham)
    rng = np.random.default_rng(3)
    n = 30  # 23 on one grid (a block of 16 and a padded block of 7), 7 kicked (lone runs)
    x0 = np.zeros((n, 10))
    x0[:, 2:4] = rng.uniform(-0.25, 0.25, (n, 2))
    x0[:, 4] = rng.uniform(-3.0, 3.0, n)
    x0[:, 5:7] = rng.normal(scale=0.1, size=(n, 2))
    robots = [dataclasses.replace(rough_pham, body=dataclasses.replace(
        rough_pham.body, mass=rough_pham.body.mass * f)) for f in rng.uniform(0.8, 1.2, n)]
    kick = (ForceImpulse(start=0.4, duration=0.1, force=(60.0, 0.0, 0.0), height=0.38),)
    dists = [() if i < 23 else kick for i in range(n)]
    ctrl = make_controller(rough_pham, "pham-double-loop", dt=0.015)
    kw = dict(t_final=1.5, reference=Ramp(target=(0.5, 0.0), speed=0.3), torque_limit=30.0)
    batch = simulate_batch(plant, ctrl, x0=x0, robots=robots, disturbances=dists, record=True,
                           **kw)
    again = simulate_batch(plant, ctrl, x0=x0, robots=robots, disturbances=dists, record=True,
                           parallel=False, **kw)
    assert {"ok", "fell"} <= set(batch.status_names)
    for field in ("status", "t_end", "x_end", "peak_tilt", "n_steps", "states", "inputs"):
        np.testing.assert_array_equal(getattr(batch, field), getattr(again, field))
    for i in range(n):
        single = simulate_fast(Ballbot3D(robots[i]), ctrl, x0=x0[i], disturbances=dists[i],
                               **kw)
        run = batch.result(i)
        assert (run.status, run.t_end) == (single.status, single.t_end)
        np.testing.assert_array_equal(run.states, single.states)
        np.testing.assert_array_equal(run.inputs, single.inputs)


def test_determinism_and_columns(pham, pham_plant):
    rng = np.random.default_rng(4)
    x0 = np.zeros((20, 10))
    x0[:, 2:4] = rng.uniform(-0.1, 0.1, (20, 2))
    ctrl = make_controller(pham, "lqr", dt=0.01)
    runs = [simulate_batch(pham_plant, ctrl, x0=x0, t_final=1.0, threads=t) for t in (1, 2, 2)]
    for other in runs[1:]:
        for field in ("status", "t_end", "x_end", "peak_tilt", "max_torque"):
            np.testing.assert_array_equal(getattr(runs[0], field), getattr(other, field))
    cols = runs[0].columns()
    assert set(cols["status"]) == {"ok"}
    assert np.all(cols["peak_tilt_deg"] >= cols["final_tilt_deg"])
    assert runs[0].rollout_steps == 20 * 1000


def test_sweep_backend_gives_the_reference_rows():
    """The 'fast' sweep backend batches what it can; its result rows equal the reference's."""
    from ballbot.sweep import load_sweep
    from ballbot.sweep.executor import backend_names, evaluate_runs

    assert "fast" in backend_names()
    spec = load_sweep("zhou-robustness")
    runs = [0, 1, 2, 3]
    fast = evaluate_runs(spec, runs, backend="fast")
    ref = evaluate_runs(spec, runs, backend="reference")
    for a, b in zip(fast, ref, strict=True):
        assert a["status"] == b["status"]
        for key, value in b.items():
            if isinstance(value, float) and not key.startswith("wall") and math.isfinite(value):
                assert a[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
