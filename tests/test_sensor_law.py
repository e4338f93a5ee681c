"""The sensor model is one law (ballbot.estimators.laws.sensing): its targets and its equations.

* ``SensorSuite.measure`` (the Python target) follows the equations of ``ballbot.sensors``'
  docstring, restated here with NumPy's matrices (R and E of ballbot.models.newton_euler,
  pinv(W), a deque for the delay: the hand-written model the law replaced), to 1e-12;
* the law printed for the compiled loop gives the Python target's numbers, bitwise, and the
  kernel module holds it as printed (no hand-written measurement left in the hardware part);
* one perturbed coefficient of the parameter record and one perturbed line of the law's module
  change both targets, which still agree (the slow test: the whole compiled loop against the
  reference simulator).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np
import pytest

from ballbot.estimators.laws import kinematics as kinematics_law
from ballbot.estimators.laws import sensing as sensing_law
from ballbot.models.newton_euler import euler_rate_matrix, rotation
from ballbot.models.threed import Ballbot3D
from ballbot.robotfile import load_robot
from ballbot.sensors import SensorModel, count_resolution, sensing_definition

PHAM = load_robot("pham-ball-segway")
NOISY = SensorModel(imu_angle_noise=math.radians(0.05), imu_rate_noise=math.radians(0.2),
                    imu_angle_bias=(0.002, -0.001, 0.003), imu_rate_bias=(0.001, 0.0, -0.002),
                    encoder_counts_per_rev=4000, wheel_speed="difference", delay_steps=2)
PLANAR = SensorModel(imu_rate_noise=math.radians(0.1), encoder_counts_per_rev=1000,
                     wheel_speed="exact", kinematics="planar", delay_steps=1)
DT = 0.015


@pytest.fixture(scope="module")
def plant():
    return Ballbot3D(PHAM)


def _inputs(n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """A smooth random trajectory: (state, wheel angles, wheel speeds) per sample."""
    rng = np.random.default_rng(seed)
    out = []
    x = np.zeros(10)
    x[2:5] = rng.normal(scale=0.05, size=3)
    wa = np.zeros(3)
    for _ in range(n):
        x[5:10] = rng.normal(scale=0.5, size=5)
        x[:5] += DT * x[5:10]
        speeds = rng.normal(scale=3.0, size=3)
        wa = wa + DT * speeds
        out.append((x.copy(), wa.copy(), speeds))
    return out


def _numpy_model(model: SensorModel, J: np.ndarray, r: float, x0: np.ndarray,
                 rng: np.random.Generator, samples) -> np.ndarray:
    """The sensor model as ``ballbot.sensors``' docstring states it, with matrices."""
    planar = model.kinematics == "planar"

    def maps(a):
        return (np.eye(3), np.eye(3)) if planar else (rotation(*a), euler_rate_matrix(a[1], a[2]))

    q = count_resolution(model.encoder_counts_per_rev)
    prev = None
    ring: deque[np.ndarray] = deque()
    out = []
    for x, wa, speeds in samples:
        angles = x[2:5] + np.array(model.imu_angle_bias)
        rates = x[7:10] + np.array(model.imu_rate_bias)
        if model.imu_angle_noise > 0.0:
            angles = angles + rng.normal(0.0, model.imu_angle_noise, 3)
        if model.imu_rate_noise > 0.0:
            rates = rates + rng.normal(0.0, model.imu_rate_noise, 3)
        enc = wa.copy() if model.encoder_counts_per_rev == 0 else np.floor(wa / q) * q
        if model.wheel_speed == "exact":
            w = speeds
        else:
            w = np.zeros(3) if prev is None else (enc - prev[0]) / DT
        rot, e = maps(angles)
        ob = rot @ (J @ w) + e @ rates
        vel = r * np.array([ob[1], -ob[0]])
        if prev is None:
            pos = x0[:2].copy()
        else:
            rot, e = maps(0.5 * (angles + prev[1]))
            d = rot @ (J @ (enc - prev[0])) + e @ (angles - prev[1])
            pos = prev[2] + r * np.array([d[1], -d[0]])
        prev = (enc, angles, pos)
        ring.append(np.concatenate([pos, angles, vel, rates]))
        while len(ring) > model.delay_steps + 1:
            ring.popleft()
        out.append(ring[0].copy())
    return np.array(out)


@pytest.mark.parametrize("model", [NOISY, PLANAR, SensorModel(wheel_speed="exact")],
                         ids=["noisy-3d", "planar-exact", "ideal"])
def test_suite_follows_the_documented_equations(plant, model):
    x0 = np.zeros(10)
    x0[:2] = 0.3, -0.2
    samples = _inputs(120, seed=4)
    suite = model.build(plant, DT, np.random.default_rng(9))
    suite.reset(x0)
    got = np.array([suite.measure(0.0, x, wa, w) for x, wa, w in samples])
    expected = _numpy_model(model, suite.J, suite.radius, x0, np.random.default_rng(9), samples)
    # the same equations: rounding only (matrix products against the law's sums), 1e-12
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-12)


# --------------------------------------------------------------------------- numba target
def _printed(definition, module_from_text, name):
    from ballbot.targets.numba_source import law_numba_source

    pytest.importorskip("numba")
    text = ("import math\nfrom numba import njit\n\n" + law_numba_source(
        definition, "sl", jit_line="@njit(cache=False, error_model='numpy', nogil=True)"))
    return module_from_text(name, text)


def _run_targets(definition, module, params, samples, draws):
    """What the controller receives, per sample and row: (Python target, printed law)."""
    d = definition
    P = d.params.stack(params)
    S, W, sig = d.state.rows(len(params)), d.work.rows(len(params)), d.signals.rows(len(params))
    pys = [d.instance(p) for p in params]
    for row in range(len(params)):
        module.sl_reset(P, S, row)
    py_out, nb_out = [], []
    for (x, wa, w), z in zip(samples, draws, strict=True):
        y = np.concatenate([x, wa, w])
        for row, py in enumerate(pys):
            u = np.zeros(10)
            module.sl_step(P, S, W, y, z, u, sig, row)
            py_out.append(py.step(y, z))
            nb_out.append(u)
            np.testing.assert_array_equal(sig.measurement[row], py.signals.measurement)
            np.testing.assert_array_equal(sig.encoder[row], py.signals.encoder)
            np.testing.assert_array_equal(sig.speeds[row], py.signals.speeds)
    return np.array(py_out), np.array(nb_out)


def test_printed_law_is_the_python_target_and_follows_its_perturbations(plant, module_from_text,
                                                                       changed_module):
    # Two rows of one stacked record (the noisy 3D model, the planar one with exact speeds and
    # another delay): the printed law's numbers are the Python target's, bitwise; a changed
    # coefficient (one entry of J) and a changed line (the wheel speed's difference quotient)
    # move both targets, which still agree bitwise.
    d = sensing_definition(3, 3)
    suites = [m.build(plant, DT, np.random.default_rng(0)) for m in (NOISY, PLANAR)]
    params = [s.law_params((0.3, -0.2), 3) for s in suites]
    samples = _inputs(60, seed=7)
    draws = list(np.random.default_rng(8).standard_normal((60, 6)))
    printed = _printed(d, module_from_text, "printed_sensing")
    base_py, base_nb = _run_targets(d, printed, params, samples, draws)
    np.testing.assert_array_equal(base_nb, base_py)

    values = d.params.as_dict(params[0])
    values["J"][0, 1] *= 1.001
    coef = [d.params.make(values), params[1]]
    coef_py, coef_nb = _run_targets(d, printed, coef, samples, draws)
    np.testing.assert_array_equal(coef_nb, coef_py)
    moved = np.abs(coef_py - base_py)[6::2]  # row 0 once the delay has passed its first sample
    # the ball velocity moved (not where wheel 2's reading did not change over the sample)
    assert np.mean(moved[:, 5:7].max(axis=1) > 1e-6) > 0.9
    np.testing.assert_array_equal(coef_py[1::2], base_py[1::2])  # row 1 is its own

    changed = changed_module(sensing_law, "            v = 0.0 if first else d / p.dt\n",
                             "            v = 0.0 if first else d / (2.0 * p.dt)\n",
                             "sensing_changed")
    d_line = dataclasses.replace(d, modules=(changed, kinematics_law))
    line_py, line_nb = _run_targets(d_line, _printed(d_line, module_from_text, "printed_changed"),
                                    params, samples, draws)
    np.testing.assert_array_equal(line_nb, line_py)
    moved = np.abs(line_py - base_py)[6::2]  # the difference speeds: row 0 (row 1 is exact)
    assert np.all(moved[:, 5:7].max(axis=1) > 1e-6)  # at every sample: the speeds halved
    np.testing.assert_array_equal(line_py[1::2], base_py[1::2])


def test_kernel_module_holds_the_sensor_law_as_printed(plant):
    # The hardware part runs the law printed from its definition, and writes none of its
    # arithmetic itself (no trigonometry, no rounding to counts).
    pytest.importorskip("numba")
    import ast

    from ballbot.controllers.registry import make_controller
    from ballbot.fastsim import compiled
    from ballbot.fastsim.batch import controller_law, fast_controller
    from ballbot.targets.numba_source import law_numba_source

    lqr = fast_controller(make_controller(PHAM, "lqr", dt=0.01))
    kernel = compiled.load_kernel(plant.options, controller_law(lqr)[0])
    text = open(kernel.__file__, encoding="utf-8").read()
    printed = law_numba_source(sensing_definition(3), "_sensors",
                               jit_line=compiled._LAW_INLINE_JIT_LINE,
                               entry_jit_line=compiled._LAW_INLINE_JIT_LINE)
    assert printed in text
    assert "_sens_step = _sensors_step\n" in text and "_sens_reset = _sensors_reset\n" in text
    hardware = text[text.index("# " + "=" * 74 + " kernel/hardware.py"):
                    text.index("# " + "=" * 74 + " kernel/raw.py")]
    for gone in ("_omega_world", "math.floor", "math.cos", "math.sin"):
        assert gone not in hardware
    calls = {n.func.id for n in ast.walk(ast.parse(hardware)) if isinstance(n, ast.Call)
             and isinstance(n.func, ast.Name)}
    assert {"_sens_step", "_sens_reset"} <= calls


@pytest.mark.slow  # compiles a kernel module for the changed sensor law (tens of seconds)
def test_a_perturbed_line_of_the_sensor_law_changes_both_loops(plant, changed_module,
                                                                 monkeypatch):
    """The sensor law's module copied with one line changed: the kernel generated from that
    definition and the reference simulator both run the changed law (they agree to rounding)
    and no longer what the real one gives."""
    from ballbot import sensors as sensors_module
    from ballbot.controllers.registry import make_controller
    from ballbot.fastsim import compiled, simulate_fast
    from ballbot.simulation import simulate

    ctrl = make_controller(PHAM, "pham-double-loop", dt=0.015, torque_limit=8.0)
    x0 = np.zeros(10)
    x0[[2, 3, 4]] = math.radians(2.0), math.radians(-1.5), 0.5
    kw = dict(x0=x0, t_final=1.5, sensors=NOISY, seed=11)
    base = simulate_fast(plant, ctrl, step=1e-3, **kw)
    changed = changed_module(sensing_law, "            v = 0.0 if first else d / p.dt\n",
                             "            v = 0.0 if first else d / (2.0 * p.dt)\n",
                             "sensing_changed")
    original = sensors_module.sensing_definition

    def changed_definition(n_wheels, ring_rows=1):
        return dataclasses.replace(original(n_wheels, ring_rows),
                                   modules=(changed, kinematics_law))

    monkeypatch.setattr(sensors_module, "sensing_definition", changed_definition)
    compiled.sensor_law.cache_clear()
    try:
        fast = simulate_fast(plant, ctrl, step=1e-3, **kw)
        ref = simulate(plant, ctrl, integrator="rk4", rk4_substeps=15, **kw)
    finally:
        monkeypatch.undo()
        compiled.sensor_law.cache_clear()
    assert np.max(np.abs(fast.signals["x_dot_meas"] - base.signals["x_dot_meas"])) > 1e-3
    np.testing.assert_allclose(fast.states, ref.states, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(fast.inputs, ref.inputs, rtol=0.0, atol=1e-10)
    np.testing.assert_allclose(fast.signals["x_dot_meas"], ref.signals["x_dot_meas"],
                               rtol=0.0, atol=1e-12)


def test_a_fresh_process_runs_without_sensors_after_a_run_with_them(plant):
    # Every kernel module's numba cache index holds the variants with sensors once one ran,
    # and it names the sensor law's record classes: a fresh process whose first run has no
    # sensors read that index before any record class existed (AttributeError: no
    # 'SensorParams' in ballbot.fastsim.layouts); load_kernel makes them first.
    pytest.importorskip("numba")
    import os
    import subprocess
    import sys

    from ballbot.controllers.registry import make_controller
    from ballbot.fastsim import simulate_fast

    ctrl = make_controller(PHAM, "lqr", dt=0.01)
    simulate_fast(plant, ctrl, x0=np.zeros(10), t_final=0.02, sensors=NOISY, seed=1)
    code = ("import numpy as np\n"
            "from ballbot.controllers.registry import make_controller\n"
            "from ballbot.fastsim import simulate_fast\n"
            "from ballbot.models.threed import Ballbot3D\n"
            "from ballbot.robotfile import load_robot\n"
            "robot = load_robot('pham-ball-segway')\n"
            "r = simulate_fast(Ballbot3D(robot), make_controller(robot, 'lqr', dt=0.01),\n"
            "                  x0=np.zeros(10), t_final=0.02)\n"
            "print(r.status)\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "ok"
