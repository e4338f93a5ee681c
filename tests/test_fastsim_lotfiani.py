"""Lotfiani's CTM and SMC controllers in the compiled loop, against the reference and itself.

Tolerances. The compiled loop runs the controller's law (``ballbot.controllers.laws.lotfiani``)
printed into its kernel module, the law ``LotfianiController.step`` runs in Python: the same
operations on the same generated nominal model, so the torques agree to rounding (libm against
Python's math; asserted: 1e-10 relative to their size, observed 0). The differences of the
closed loops then come from the plant's arithmetic: states at every controller sample are
asserted to 1e-10 absolute over the runs below (the loops are stable, so rounding does not
grow), torques to 1e-8 N m (the SMC's boundary-layer gain eta / phi = 567 and the CTM's k_p
scale a state difference into the torque). Batch against single runs: bitwise, as for the
linear controllers.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ballbot.controllers.base import ReferenceSample
from ballbot.controllers.lotfiani import (
    LotfianiController,
    design_lotfiani_ctm,
    design_lotfiani_smc,
)
from ballbot.errors import BallbotInputError
from ballbot.models.factory import make_plant
from ballbot.robotfile import load_robot
from ballbot.scenarios import effective_torque_limit, load_scenario
from ballbot.simulation import TorquePulse, simulate
from ballbot.simulation.references import Line

numba = pytest.importorskip("numba")

from ballbot.fastsim import simulate_batch, simulate_fast  # noqa: E402
from ballbot.fastsim.batch import controller_law  # noqa: E402
from ballbot.fastsim.compiled import law_records, load_kernel  # noqa: E402
from ballbot.fastsim.lotfiani import to_lotfiani_form  # noqa: E402
from ballbot.models.threed import Ballbot3D  # noqa: E402

# The paper's disturbance (eq. 21), moved from 10 s to 0.5 s to keep the reference runs short.
KICK = TorquePulse(start=0.5, duration=0.01, torque=(4.5, 5.5, 0.0))


@pytest.fixture(scope="module")
def cmu():
    return load_robot("lotfiani-cmu-ballbot")


def _controller(robot, law, *, limit=None, dt=None, uncertain=False):
    scale = {"nominal_mass_scale": 0.7, "nominal_friction_scale": 0.7} if uncertain else {}
    if law == "ctm":
        design = design_lotfiani_ctm(robot, dt=0.001 if dt is None else dt, **scale)
    else:
        design = design_lotfiani_smc(robot, dt=0.001 if dt is None else dt, **scale)
    return LotfianiController(design, robot, torque_limit=limit)


# --------------------------------------------------------------------------- one step
def _kernel(robot, ctrl):
    """The kernel module of a Lotfiani controller and its law's records (one row)."""
    law, params, _ = controller_law(to_lotfiani_form(ctrl))
    kernel = load_kernel(Ballbot3D(robot).options, law)
    return kernel, law_records(kernel, law, [params])


@pytest.mark.parametrize("law", ["ctm", "smc"])
@pytest.mark.parametrize("uncertain", [False, True])
def test_compiled_step_equals_python_step(cmu, law, uncertain):
    """The kernel's law step == LotfianiController.step to 1e-10 relative (rounding).

    With ``uncertain`` the internal model has 0.7 x the masses and friction (eq. 20): the
    compiled step must use the nominal robot's parameters, not the plant's.
    """
    ctrl = _controller(cmu, law, limit=math.inf, uncertain=uncertain)
    kernel, rec = _kernel(cmu, ctrl)
    kernel.law_reset(rec.params, rec.state, 0)
    rng = np.random.default_rng(7)
    u = np.empty(2)
    worst = 0.0
    for _ in range(200):
        y = rng.normal(size=10) * np.array([2.0, 2.0, 0.2, 0.2, 3.0, 1.0, 1.0, 1.0, 1.0, 1.0])
        ref = ReferenceSample(position=rng.normal(size=2) * 3.0,
                              velocity=rng.normal(size=2) * 0.5)
        r = np.array([*ref.position, *ref.velocity, 0.0, 0.0])
        expected = ctrl.step(0.0, y, ref)
        kernel.law_step(rec.params, rec.state, rec.work, y, r, u, rec.signals, 0)
        scale = np.max(np.abs(expected))
        worst = max(worst, float(np.max(np.abs(u - expected)) / scale))
    assert worst < 1e-10


def test_compiled_step_clips_to_the_controller_limit(cmu):
    ctrl = _controller(cmu, "smc", limit=0.5)
    kernel, rec = _kernel(cmu, ctrl)
    y = np.zeros(10)
    y[2] = 0.2
    u = np.empty(2)
    kernel.law_step(rec.params, rec.state, rec.work, y, np.zeros(6), u, rec.signals, 0)
    expected = ctrl.step(0.0, y, ReferenceSample())
    demand = rec.signals.demand[0]  # the torques before the clip
    assert np.max(np.abs(demand)) > 0.5
    np.testing.assert_array_equal(u, np.clip(demand, -0.5, 0.5))
    np.testing.assert_allclose(u, expected, rtol=1e-10, atol=0.0)


# --------------------------------------------------------------------------- closed loop
@pytest.mark.parametrize("scenario, law", [("lotfiani-line-ctm-disturbed", "ctm"),
                                           ("lotfiani-line-smc-disturbed", "smc")])
def test_rk4_equals_reference_at_every_sample(cmu, scenario, law):
    """simulate_fast == simulate(rk4) at every controller sample: a kick and a clipping limit.

    The scenario starts 0.2 rad off upright and tracks a line; the controller's limit of 1 N m
    clips its first samples (both laws) and the SMC's answer to the kick (asserted below); the
    internal model has 0.7 x the masses and friction (eq. 20).
    """
    s = load_scenario(scenario)
    plant = make_plant(s.robot, "3d")
    ctrl = _controller(s.robot, law, limit=1.0, uncertain=True)
    kw = dict(x0=s.x0, t_final=1.5, reference=s.reference, disturbances=(KICK,),
              torque_limit=effective_torque_limit(s), fall_tilt=s.fall_tilt)
    fast = simulate_fast(plant, ctrl, integrator="rk4", rk4_substeps=2, **kw)
    ref = simulate(plant, ctrl, integrator="rk4", rk4_substeps=2, **kw)
    assert fast.status == ref.status == "ok"
    np.testing.assert_array_equal(fast.time, ref.time)
    np.testing.assert_allclose(fast.states, ref.states, rtol=0.0, atol=1e-10)
    np.testing.assert_allclose(fast.commanded_inputs, ref.commanded_inputs, rtol=0.0, atol=1e-8)
    np.testing.assert_allclose(fast.inputs, ref.inputs, rtol=0.0, atol=1e-8)
    clipped = np.any(np.abs(ref.commanded_inputs) == 1.0, axis=1)
    assert np.mean(clipped[ref.time < 0.2]) > 0.05
    if law == "smc":
        assert np.any(clipped[ref.time > 0.5])
    assert np.max(np.abs(ref.states[:, 5:7])) > 0.05  # the robot moved: not a trivial match
    assert fast.controller_name == ref.controller_name == f"lotfiani-{law}"
    # the law's signals at every sample (planner output, v, sliding variables, demand), named
    # as the reference names them; nan where the law gives nan (the CTM's s)
    assert list(fast.signals) == list(ref.signals) and "phi_des" in fast.signals
    for key, values in ref.signals.items():
        np.testing.assert_allclose(fast.signals[key], values, rtol=1e-8, atol=1e-8, err_msg=key)


def test_rk45_equals_reference_at_tight_tolerance(cmu):
    s = load_scenario("lotfiani-line-smc-disturbed")
    plant = make_plant(s.robot, "3d")
    ctrl = _controller(s.robot, "smc", limit=2.0)
    kw = dict(x0=s.x0, t_final=0.6, reference=s.reference, disturbances=(KICK,),
              fall_tilt=s.fall_tilt, rtol=1e-10, atol=1e-12)
    fast = simulate_fast(plant, ctrl, integrator="rk45", **kw)
    ref = simulate(plant, ctrl, integrator="rk45", **kw)
    assert fast.status == ref.status == "ok"
    np.testing.assert_allclose(fast.states, ref.states, rtol=0.0, atol=1e-8)


def test_batch_equals_single_runs_bitwise(cmu):
    """A block of 16 lanes, a padded block and kicked lone runs; CTM and SMC mixed."""
    rng = np.random.default_rng(11)
    n = 27  # 22 on one grid (a block of 16, a padded block of 6), 5 kicked (lone runs)
    x0 = np.zeros((n, 10))
    x0[:, 2:4] = rng.uniform(-0.2, 0.2, (n, 2))
    robots = [dataclasses.replace(cmu, body=dataclasses.replace(cmu.body, mass=cmu.body.mass * f))
              for f in rng.uniform(0.8, 1.2, n)]
    ctrls = [_controller(cmu, "ctm" if i % 2 else "smc", limit=0.8, dt=0.002,
                         uncertain=i % 3 == 0) for i in range(n)]
    dists = [() if i < 22 else (KICK,) for i in range(n)]
    kw = dict(t_final=0.8, reference=Line(velocity=(0.1, 0.1)), torque_limit=10.0)
    plant = Ballbot3D(cmu)
    batch = simulate_batch(plant, x0=x0, robots=robots, controllers=ctrls, disturbances=dists,
                           record=True, **kw)
    assert set(batch.status_names) == {"ok"}
    for i in range(n):
        single = simulate_fast(Ballbot3D(robots[i]), ctrls[i], x0=x0[i], disturbances=dists[i],
                               **kw)
        run = batch.result(i)
        assert (run.status, run.t_end) == (single.status, single.t_end)
        np.testing.assert_array_equal(run.states, single.states)
        np.testing.assert_array_equal(run.commanded_inputs, single.commanded_inputs)
    assert np.any(np.abs(batch.commanded_inputs) == 0.8)  # the limit clipped


def test_unsupported_combinations_say_so(cmu):
    from ballbot.controllers.registry import make_controller

    plant = Ballbot3D(cmu)
    ctrl = _controller(cmu, "ctm")
    lqr = make_controller(cmu, "lqr", dt=0.001)
    with pytest.raises(BallbotInputError, match="not both"):
        simulate_batch(plant, x0=np.zeros((2, 10)), controllers=[ctrl, lqr], t_final=0.1)
    prescribed = LotfianiController(ctrl.design, cmu, body_reference=lambda t: (
        np.zeros(2), np.zeros(2), np.zeros(2)))
    with pytest.raises(BallbotInputError, match="body_reference"):
        simulate_fast(plant, prescribed, x0=np.zeros(10), t_final=0.1)
    # a plant with the ball's spin has 12 states; the controller reads the 10 of the model
    # without it (LotfianiController.step rejects a 12-entry measurement as well)
    spinning = Ballbot3D(cmu, ball_spin="free")
    with pytest.raises(BallbotInputError, match="this plant has 12"):
        simulate_fast(spinning, ctrl, x0=np.zeros(12), t_final=0.1)


def test_sweep_backend_runs_lotfiani_compiled_with_the_reference_rows(monkeypatch):
    """The 'fast' backend batches the CTM and SMC runs (no fallback); rows == reference rows."""
    from ballbot.fastsim import batch as batch_module
    from ballbot.sweep.executor import evaluate_runs
    from ballbot.sweep.spec import parse_sweep, resolve_sweep_path
    from ballbot.yamlfields import load_yaml_mapping

    data = load_yaml_mapping(resolve_sweep_path("lotfiani-robustness"))
    data["scenario"]["duration"] = 1.0
    data["scenario"]["disturbances"][0]["start"] = 0.5
    data["controllers"] = data["controllers"][:2]  # CTM and SMC
    data["runs"] = 4
    spec = parse_sweep(data)
    calls: list[int] = []
    real = batch_module.simulate_batch

    def counting(*args, **kwargs):
        calls.append(len(kwargs["controllers"]))
        return real(*args, **kwargs)

    monkeypatch.setattr(batch_module, "simulate_batch", counting)
    runs = [0, 1, 2, 3]
    fast = evaluate_runs(spec, runs, backend="fast")
    assert sum(calls) == len(runs)  # every run compiled, none fell back
    ref = evaluate_runs(spec, runs, backend="reference")
    for a, b in zip(fast, ref, strict=True):
        assert a["status"] == b["status"] == "ok"
        for key, value in b.items():
            if isinstance(value, float) and not key.startswith("wall") and math.isfinite(value):
                assert a[key] == pytest.approx(value, rel=1e-9, abs=1e-10), key
