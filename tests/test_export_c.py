"""The C target: exported libraries compile clean and equal the Python law (software in the loop).

Expected values come from the Python target of the same law definition (the controller's own
``step``); the C build prints the same operations in the same order, so the double build is
equal to it to 1e-12 relative (in practice bit for bit). The float build is bounded by
``FLOAT_BOUND`` (docs/export-c.md), measured on the commands the law gives for the
measurements of a run, which isolates the law's arithmetic from the closed loop (a quantised
encoder can turn a 1e-7 difference of the plant into a count and so into a different
measurement).
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest

import ballbot as bb
from ballbot.cli import main
from ballbot.controllers.base import ReferenceSample, reference_vector
from ballbot.errors import BallbotInputError
from ballbot.models.factory import make_plant
from ballbot.scenarios import (
    builtin_scenario_names,
    effective_torque_limit,
    load_scenario,
    run_scenario,
    scenario_controller,
)
from ballbot.simulation import simulate
from ballbot.targets.c import c_library
from ballbot.targets.sil import CLaw, NotExportable, export_c, load_c_controller

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="no C compiler on this machine (the C target is tested "
                                       "where one is)")

FLOAT_BOUND = 1e-4
"""Largest |u_float - u_double| / max |u_double| over a run's samples (docs/export-c.md)."""

DOUBLE_RTOL = 1e-12


# every built-in controller with a linear form exports (the MPC kinds solve a QP each sample:
# Python only, docs/controller-mpc.md)
SCENARIOS = [n for n in builtin_scenario_names()
             if load_scenario(n).controller not in ("mpc", "nmpc")]
# One scenario per controller kind and feature for the default run (planar and 3D plants,
# sensors with noise, computation delay, motor drivers); every one, whole, under slow.
QUICK = ("pham-transfer-step", "pham-exp-line", "pham-exp-kick", "zhou-square",
         "lotfiani-line-ctm", "lotfiani-circle-smc")


def _random_inputs(rng):
    y = rng.normal(size=10) * 0.3
    y[4] = rng.uniform(-10.0, 10.0)  # yaw beyond +-pi: the wrap and the heading frame
    r = np.concatenate([rng.normal(size=2), 0.2 * rng.normal(size=2),
                        [rng.uniform(-4.0, 4.0), rng.normal()]])
    return y, r


@pytest.mark.parametrize("robot, kind, model, limit", [
    ("pham-ball-segway", "pham-double-loop", "planar", 3.0),
    ("pham-ball-segway", "lqr", "3d", 2.0),
    ("zhou-hong-ballbot", "zhou-multiloop", "3d", 1.0),
    ("bonci-ballbot", "lqr", "3d", None),
    ("pham-ball-segway", "none", "3d", None),
])
def test_c_build_equals_the_python_law(robot, kind, model, limit):
    ctrl = bb.make_controller(robot, kind, model=model, torque_limit=limit)
    builds = {real: CLaw.from_library(c_library(ctrl.definition, ctrl.params, real=real))
              for real in ("double", "float")}
    rng = np.random.default_rng(3)
    ctrl.reset()
    saturated = 0
    for _ in range(300):
        y, r = _random_inputs(rng)
        u = ctrl.step(0.0, y, ReferenceSample(r[:2], r[2:4], r[4], r[5]))
        u_c = builds["double"].step(y, r)
        u_f = builds["float"].step(y, r)
        py, c = ctrl.signals(), builds["double"].signal_values()
        # relative to the largest term: the demand before clipping (random states ask for
        # hundreds of N m, whose float rounding shows in a clipped-to-small output)
        demand = [v for k, v in py.items() if k.startswith("tau_demand_")] or [0.0]
        scale = max(1.0, float(np.max(np.abs(u))), float(np.max(np.abs(demand))))
        assert np.all(np.abs(u_c - u) <= DOUBLE_RTOL * scale)
        assert np.all(np.abs(u_f - u) <= FLOAT_BOUND * scale)
        assert py.keys() == c.keys()
        assert all(abs(py[k] - c[k]) <= DOUBLE_RTOL * max(1.0, abs(py[k])) for k in py)
        saturated += py.get("saturated", 0.0)
    if limit is not None:
        assert saturated > 0  # the clipping and anti-windup branches ran


class _Recorder:
    """Passes a controller through and keeps what it was given and what it returned."""

    def __init__(self, inner):
        self.inner, self.dt, self.n_outputs = inner, inner.dt, inner.n_outputs
        self.name, self.samples = inner.name, []

    def reset(self):
        self.inner.reset()
        self.samples.clear()

    def step(self, t, y, ref):
        u = self.inner.step(t, y, ref)
        self.samples.append((np.array(y), reference_vector(ref), u.copy()))
        return u

    def signals(self):
        return self.inner.signals()

    def signal_units(self):
        return self.inner.signal_units()


def _short(name: str, duration: float):
    sc = load_scenario(name)
    return dataclasses.replace(sc, duration=min(sc.duration, duration))


def _sil_checks(name: str, duration: float, tmp_path: Path) -> None:
    sc = _short(name, duration)
    ref = run_scenario(sc)
    export_c(scenario_controller(sc), tmp_path / "double")
    sil = run_scenario(sc, controller_c=tmp_path / "double")
    assert sil.status == ref.status
    a, b = ref.commanded_inputs, sil.commanded_inputs
    assert a.shape == b.shape and len(a) > 10
    np.testing.assert_allclose(b, a, rtol=0.0, atol=DOUBLE_RTOL * np.max(np.abs(a)))
    # the float build on the measurements of the Python run
    rec = _Recorder(scenario_controller(sc))
    kw = dict(x0=sc.x0, t_final=sc.duration, reference=sc.reference,
              disturbances=sc.disturbances, torque_limit=effective_torque_limit(sc),
              fall_tilt=sc.fall_tilt, integrator=sc.integrator)
    if sc.sensors is not None or sc.actuators is not None or sc.delay_steps:
        kw.update(sensors=sc.sensors, actuators=sc.actuators, delay_steps=sc.delay_steps,
                  seed=sc.seed)
    simulate(make_plant(sc.robot, sc.model), rec, **kw)
    export_c(scenario_controller(sc), tmp_path / "float", real="float")
    flt = load_c_controller(tmp_path / "float", scenario_controller(sc)).runner
    flt.reset()
    u_d = np.array([u for _, _, u in rec.samples])
    u_f = np.array([flt.step(y, r) for y, r, _ in rec.samples])
    assert np.max(np.abs(u_f - u_d)) <= FLOAT_BOUND * np.max(np.abs(u_d))


@pytest.mark.parametrize("name", QUICK)
def test_sil_equals_python_controller_short(name, tmp_path):
    """A scenario per controller kind and feature, its first 0.6 s (every built-in scenario,
    whole, is the slow test below)."""
    _sil_checks(name, 0.6, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_sil_equals_python_controller_whole_scenario(name, tmp_path):
    _sil_checks(name, 1e9, tmp_path)


def test_export_writes_library_readme_and_manifest_and_keeps_other_files(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["export-c", "pham-impulse", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"ballbot_controller.h", "ballbot_controller.c", "README.md",
            "ballbot_controller.json", "notes.txt"} <= names
    assert (out / "notes.txt").read_text() == "mine"
    readme = (out / "README.md").read_text()
    assert "ballbot_controller_step(&m, &r, &c)" in readme and "0.015 s" in readme
    header = (out / "ballbot_controller.h").read_text()
    assert "#define BALLBOT_CONTROLLER_SAMPLE_TIME 0.015" in header
    assert "double phi;  /* body roll" in header and "[rad] */" in header
    source = (out / "ballbot_controller.c").read_text()
    # nothing from the C library but math.h; no heap; one mutable struct
    assert [line for line in source.splitlines() if line.startswith("#include")] == [
        "#include <math.h>", '#include "ballbot_controller.h"']
    assert "malloc" not in source and source.count("static struct {") == 1


def test_perturbing_a_coefficient_or_a_line_changes_every_target(changed_module):
    from ballbot.controllers.laws import lti as law
    from ballbot.law.definition import LawDefinition

    ctrl = bb.make_controller("pham-ball-segway", "pham-double-loop")  # no limit: no clipping
    y, r = _random_inputs(np.random.default_rng(5))
    ref = ReferenceSample(r[:2], r[2:4], r[4], r[5])

    def both(definition, params):
        py = definition.instance(params).step(y, r)
        c = CLaw.from_library(c_library(definition, params)).step(y, r)
        return py, c

    base_py, base_c = both(ctrl.definition, ctrl.params)
    assert np.array_equal(base_py, base_c)
    assert np.array_equal(base_py, ctrl.step(0.0, y, ref))
    # one coefficient
    params = ctrl.definition.params.make(ctrl.definition.params.as_dict(ctrl.params))
    params.D[0, 2] *= 1.01
    py, c = both(ctrl.definition, params)
    assert not np.array_equal(py, base_py) and np.array_equal(py, c)
    # one line of the law: the anti-windup-free increment gets the opposite sign of B
    module = changed_module(law, "acc += p.B[j, k] * w.w[k]", "acc -= p.B[j, k] * w.w[k]",
                            "lti_perturbed")
    d = ctrl.definition
    perturbed = LawDefinition(name="lti", modules=(module, *d.modules[1:]), params=d.params,
                              state=d.state, work=d.work, signals=d.signals,
                              measurement=d.measurement, reference=d.reference,
                              command=d.command, dt=d.dt)
    p_inst, c_inst = perturbed.instance(ctrl.params), CLaw.from_library(
        c_library(perturbed, ctrl.params))
    ok_inst = ctrl.definition.instance(ctrl.params)
    for _ in range(2):  # the state update shows in the second sample's command
        a, b, ok = p_inst.step(y, r), c_inst.step(y, r), ok_inst.step(y, r)
    assert np.array_equal(a, b) and not np.array_equal(a, ok)


def test_bad_input_one_line_and_exit_2(tmp_path, capsys, monkeypatch):
    def run(*argv):
        code = main(list(argv))
        err = capsys.readouterr().err.strip().splitlines()
        return code, err

    code, err = run("export-c", "--robot", "pham-ball-segway", "--controller", "nope",
                    "--out", str(tmp_path / "a"))
    assert code == 2 and len(err) == 1 and "unknown controller 'nope'" in err[0]
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    code, err = run("export-c", "pham-impulse", "--out", str(blocker / "sub"))
    assert code == 2 and len(err) == 1 and "cannot write" in err[0]
    code, err = run("export-c", "--out", str(tmp_path / "b"))
    assert code == 2 and "give a scenario, or --robot and --controller" in err[0]
    code, err = run("simulate", "pham-impulse", "--out", str(tmp_path / "r"),
                    "--controller-c", str(tmp_path / "nothing-here"), "--no-plots")
    assert code == 2 and any("not a folder written by 'ballbot export-c'" in e for e in err)
    export_c(bb.make_controller("pham-ball-segway", "pham-double-loop"), tmp_path / "c")
    monkeypatch.setenv("CC", "no-such-compiler-here")
    code, err = run("simulate", "pham-impulse", "--out", str(tmp_path / "r2"),
                    "--controller-c", str(tmp_path / "c"), "--no-plots")
    assert code == 2 and any("no-such-compiler-here" in e for e in err)
    monkeypatch.delenv("CC")
    # an export for another controller is refused, not run
    export_c(bb.make_controller("zhou-hong-ballbot", "zhou-multiloop"), tmp_path / "z")
    code, err = run("simulate", "pham-impulse", "--out", str(tmp_path / "r3"),
                    "--controller-c", str(tmp_path / "z"), "--no-plots")
    assert code == 2 and any("export it again for this scenario" in e for e in err)


def test_a_controller_without_a_law_is_not_exportable(tmp_path):
    class Handmade:
        name = "handmade"
        dt = 0.01

    with pytest.raises(NotExportable, match="no law definition"):
        export_c(Handmade(), tmp_path)
    with pytest.raises(BallbotInputError, match="allowed"):
        export_c(bb.make_controller("pham-ball-segway", "lqr"), tmp_path, real="half")
