"""Sweeps: spec validation, seeded sampling and replay, identical results with 1, 2 workers and
on a Dask LocalCluster, resume after SIGKILL, the Wilson interval and the region of attraction.

The sweeps here are tiny (10 runs of a 2 s 3D scenario with LQR) so the file runs in seconds.
"""

from __future__ import annotations

import copy
import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from ballbot.cli import main
from ballbot.errors import BallbotInputError
from ballbot.models.states import IX
from ballbot.sweep import (
    builtin_sweep_names,
    clopper_pearson_interval,
    evaluate_runs,
    load_sweep,
    parse_sweep,
    read_results,
    region_of_attraction,
    replay_run,
    resolve_backend,
    resolve_sweep_path,
    run_sweep,
    tilt_to_angles,
    wilson_interval,
)
from ballbot.sweep.spec import default_metrics, known_metrics
from ballbot.yamlfields import load_yaml_mapping

TINY: dict = {
    "name": "tiny",
    "scenario": {
        "name": "tiny-base",
        "robot": "pham-ball-segway",
        "model": "3d",
        "controller": {"kind": "lqr"},
        "sample_time": 0.015,
        "duration": 2.0,
        "initial_state": {"theta_deg": 2.0},
        "disturbances": [{"kind": "force-impulse", "start": 0.5, "duration": 0.1,
                          "force": [20.0, 0.0, 0.0], "height": 0.38}],
        "simulation": {"integrator": "rk45"},
    },
    "runs": 5,
    "seed": 7,
    "controllers": [{"kind": "lqr"},
                    {"kind": "lqr", "label": "lqr-soft", "params": {"R": [10.0, 10.0, 10.0]}}],
    "vary": {
        "robot.body.mass": {"percent": 30},
        "robot.body.inertia": {"percent": 30},
        "initial_state.phi_deg": {"normal": [0.0, 1.0]},
        "disturbances[0].force[1]": {"uniform": [-10.0, 10.0]},
    },
    "metrics": ["peak_tilt_deg", "final_tilt_deg", "max_motor_torque_Nm"],
}


def write_spec(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def rows(out_dir: Path) -> list[dict]:
    """Result rows without the wall-clock column (the one column that is not reproducible)."""
    return read_results(out_dir).drop_columns(["wall_s"]).to_pylist()


def same_rows(a: list[dict], b: list[dict]) -> bool:
    if len(a) != len(b):
        return False
    for ra, rb in zip(a, b, strict=True):
        if ra.keys() != rb.keys():
            return False
        for key in ra:
            x, y = ra[key], rb[key]
            if isinstance(x, float) and math.isnan(x):
                if not (isinstance(y, float) and math.isnan(y)):
                    return False
            elif x != y:
                return False
    return True


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory) -> Path:
    return write_spec(tmp_path_factory.mktemp("spec") / "tiny.yaml", TINY)


@pytest.fixture(scope="module")
def reference_sweep(spec_file, tmp_path_factory) -> Path:
    """The tiny sweep run in-process (workers=1), uninterrupted."""
    out = tmp_path_factory.mktemp("ref") / "out"
    summary = run_sweep(load_sweep(spec_file), out, workers=1, progress=False,
                        backend="reference")
    assert summary["complete"] and summary["runs_new"] == 10
    return out


# --------------------------------------------------------------------------- validation
def _mutate(**changes):
    data = copy.deepcopy(TINY)
    for key, value in changes.items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    return data


def _vary(extra: dict, drop: tuple = ()) -> dict:
    data = copy.deepcopy(TINY)
    for key in drop:
        data["vary"].pop(key)
    data["vary"].update(extra)
    return data


@pytest.mark.parametrize("data, field, words", [
    (_vary({"robot.body.colour": {"uniform": [0, 1]}}), "vary.robot.body.colour",
     "unknown field of robot.body"),
    (_vary({"robot.hat.mass": {"uniform": [0, 1]}}), "vary.robot.hat.mass", "SECTION one of"),
    (_vary({"nowhere": {"uniform": [0, 1]}}), "vary.nowhere", "not a known path"),
    (_vary({"robot.body.mass": {"uniform": [80, 60]}}), "vary.robot.body.mass.uniform",
     "low < high"),
    (_vary({"robot.body.mass": {"uniform": [-5, 60]}}), "vary.robot.body.mass",
     "robot.body.mass = -5.0 is not allowed"),
    (_vary({"robot.body.mass": {"normal": [68, 0]}}), "vary.robot.body.mass.normal", "std > 0"),
    (_vary({"robot.body.mass": {"gamma": [1, 2]}}), "vary.robot.body.mass", "exactly one of"),
    (_vary({"robot.body.mass": {"uniform": [60, 70], "percent": 3}}), "vary.robot.body.mass",
     "exactly one of"),
    (_vary({"robot.body.mass": {"percent": 150}}), "vary.robot.body.mass.percent", "<= 99.999"),
    (_vary({"robot.friction.ball_ground_viscous": {"percent": 30}}),
     "vary.robot.friction.ball_ground_viscous", "nominal robot.friction.ball_ground_viscous is 0"),
    (_vary({"robot.body.inertia": {"uniform": [1, 2]}}), "vary.robot.body.inertia.uniform",
     "vary one element"),
    (_vary({"robot.body.inertia[3]": {"uniform": [1, 2]}}), "vary.robot.body.inertia[3]",
     "out of range"),
    (_vary({"robot.drive.zenith_angle": {"uniform": [50, 60]}}),
     "vary.robot.drive.zenith_angle", "robot.drive.zenith_angle_deg"),
    (_vary({"robot.drive.zenith_angle_deg": {"uniform": [50, 95]}}),
     "vary.robot.drive.zenith_angle_deg", "zenith_angle_deg"),
    (_vary({"disturbances[3].start": {"uniform": [1, 2]}}), "vary.disturbances[3].start",
     "1 disturbance(s)"),
    (_vary({"disturbances[0].duration": {"uniform": [-0.1, 0.2]}}),
     "vary.disturbances[0].duration", "duration must be finite and > 0"),
    (_vary({"initial_state.phi_deg": {"uniform": [0, 1]}, "initial_state.tilt_deg":
            {"grid": [0, 10, 2]}}), "vary", "not both"),
    (_vary({"initial_state.tilt_deg": {"grid": [0, 10, 2.5]}}, drop=("initial_state.phi_deg",)),
     "vary.initial_state.tilt_deg.grid", "n an integer"),
    (_vary({"controller.params.Q[0]": {"uniform": [1, 2]}}), "vary.controller.params.Q[0]",
     "must be a list"),
    (_vary({"robot.sensors.encoder_counts_per_rev": {"uniform": [1, 2]}}),
     "vary.robot.sensors.encoder_counts_per_rev.uniform", "integer"),
    (_mutate(runs=0), "runs", "an integer in [1,"),
    (_mutate(seed=None), "seed", "required"),
    (_mutate(design="optimistic"), "design", "allowed: nominal, perturbed"),
    (_mutate(metrics=["peak_tilt_deg", "happiness"]), "metrics", "unknown metric 'happiness'"),
    (_mutate(success={"happiness": 1.0}), "success.happiness", "unknown metric"),
    (_mutate(controllers=[{"kind": "telepathy"}]), "controllers[0].kind", "allowed:"),
    (_mutate(controllers=["lqr", "lqr"]), "controllers[1].label", "unique"),
    (_mutate(controllers=[{"kind": "lqr", "params": {"Q": [1, 2]}}]), "controllers[0].params.Q",
     "list of 10 numbers"),
    (_mutate(model="4d"), "model", "allowed: planar, 3d"),
    (_mutate(scenario="no-such-scenario"), "scenario", "unknown scenario"),
    (_mutate(colour="blue"), "colour", "unknown field"),
    (_mutate(set={"robot.body.mass": -1.0}), "set.robot.body.mass", "body.mass"),
])
def test_spec_errors_are_one_line_naming_file_and_field(data, field, words):
    with pytest.raises(BallbotInputError) as info:
        parse_sweep(data, source="study.yaml")
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("study.yaml: "), msg
    assert f"field '{field}'" in msg, msg
    assert words in msg, msg


def test_grid_runs_must_be_a_multiple_of_the_grid():
    data = _vary({"initial_state.tilt_deg": {"grid": [1, 5, 3]}},
                 drop=("initial_state.phi_deg",))
    assert parse_sweep(copy.deepcopy(data) | {"runs": 6}).runs == 6
    with pytest.raises(BallbotInputError, match=r"field 'runs' = 5: a multiple of the 3 grid"):
        parse_sweep(data, source="g.yaml")


def test_bad_spec_on_the_command_line_exits_2(tmp_path, capsys):
    bad = write_spec(tmp_path / "bad.yaml", _vary({"robot.body.mass": {"uniform": [2, 1]}}))
    code = main(["sweep", str(bad), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "vary.robot.body.mass.uniform" in err
    assert main(["sweep", "no-such-sweep", "--out", str(tmp_path / "o")]) == 2
    assert "pham-robustness" in capsys.readouterr().err  # lists the built-in sweeps


# --------------------------------------------------------------------------- sampling
def test_sampling_is_deterministic_and_per_sample(spec_file):
    a, b = load_sweep(spec_file), load_sweep(spec_file)
    assert a.spec_hash == b.spec_hash
    for k in range(a.n_runs):
        assert a.case(k).values == b.case(k).values
    # Sample i's draws depend on (seed, i, path) only: the order of evaluation is irrelevant.
    assert a.sample_values(3) == load_sweep(spec_file).sample_values(3)
    # Common random numbers: both controllers of a sample see the same robot.
    assert a.case(6).values == a.case(7).values and a.case(6).sample == a.case(7).sample == 3
    assert a.case(6).controller == "lqr" and a.case(7).controller == "lqr-soft"
    # Another seed, other draws.
    other = parse_sweep(_mutate(seed=8))
    assert other.case(0).values != a.case(0).values and other.spec_hash != a.spec_hash


def test_adding_a_vary_entry_keeps_the_other_draws():
    base = parse_sweep(copy.deepcopy(TINY))
    more = parse_sweep(_vary({"robot.ball.mass": {"uniform": [18.0, 21.0]}}))
    for i in range(base.runs):
        va, vb = base.sample_values(i), more.sample_values(i)
        assert {k: v for k, v in vb.items() if k in va} == va


def test_distributions_respect_their_bounds():
    data = _vary({"robot.ball.mass": {"uniform": [18.0, 21.0]},
                  "robot.ball.radius": {"choice": [0.2, 0.22, 0.24]},
                  "robot.drive.wheel_inertia": {"percent": 10}})
    data["runs"] = 60
    spec = parse_sweep(data)
    nominal = spec.base.robot
    masses, radii, wheel, inertia_ratio = [], [], [], []
    for i in range(spec.runs):
        v = spec.sample_values(i)
        masses.append(v["robot.ball.mass"])
        radii.append(v["robot.ball.radius"])
        wheel.append(v["robot.drive.wheel_inertia"])
        inertia_ratio.append(np.array(v["robot.body.inertia"]) / np.array(nominal.body.inertia))
    assert 18.0 <= min(masses) and max(masses) <= 21.0
    assert set(radii) <= {0.2, 0.22, 0.24} and len(set(radii)) == 3
    assert all(abs(w / nominal.drive.wheel_inertia - 1) <= 0.1 for w in wheel)
    # percent on a whole vector: one factor for every element (the shape is kept).
    for r in inertia_ratio:
        assert np.allclose(r, r[0], rtol=1e-14) and abs(r[0] - 1) <= 0.3


def test_percent_independent_gives_each_element_its_own_factor():
    spec = parse_sweep(_vary({"robot.body.inertia": {"percent": 5, "independent": True}}))
    nominal = np.array(spec.base.robot.body.inertia)
    r = np.array(spec.sample_values(0)["robot.body.inertia"]) / nominal
    assert np.all(np.abs(r - 1) <= 0.05) and np.ptp(r) > 0


def test_values_are_applied_to_the_scenario(spec_file):
    spec = load_sweep(spec_file)
    case = spec.case(4)
    sc = case.scenario
    assert sc.robot.body.mass == case.values["robot.body.mass"]
    assert sc.robot.body.inertia == tuple(case.values[f"robot.body.inertia[{j}]"]
                                          for j in range(3))
    assert sc.x0[IX["phi"]] == pytest.approx(math.radians(case.values["initial_state.phi_deg"]),
                                             rel=1e-15)
    assert sc.x0[IX["theta"]] == pytest.approx(math.radians(2.0))
    assert sc.disturbances[0].force == (20.0, case.values["disturbances[0].force[1]"], 0.0)
    # design: nominal (default) designs the controller on the unperturbed robot.
    assert case.design_scenario.robot == spec.base.robot != sc.robot
    perturbed = parse_sweep(_mutate(design="perturbed")).case(4)
    assert perturbed.design_scenario is perturbed.scenario


def test_invalid_sample_is_recorded_not_raised():
    # The Pham body's inertias are near the triangle inequality's limit: independent +-30 %
    # breaks it in many samples; those runs are 'invalid', with the robot-file rule as reason.
    data = _vary({"robot.body.inertia": {"percent": 30, "independent": True}})
    data["runs"] = 8
    spec = parse_sweep(data, source="inv.yaml")
    invalid = [spec.case(k) for k in range(spec.n_runs) if spec.case(k).invalid]
    assert invalid
    assert "triangle inequality" in invalid[0].invalid and invalid[0].scenario is None
    row = evaluate_runs(spec, [invalid[0].run])[0]
    assert row["status"] == "invalid" and "triangle inequality" in row["reason"]
    assert math.isnan(row["peak_tilt_deg"])


def test_set_overrides_and_grid_order():
    data = _vary({"initial_state.tilt_deg": {"grid": [1.0, 3.0, 3]},
                  "initial_state.tilt_direction_deg": {"grid": [0.0, 90.0, 2]}},
                 drop=("initial_state.phi_deg",))
    data["runs"] = 12
    data["set"] = {"duration": 1.5, "disturbances[0].start": 0.25,
                   "controller.params.R": [2.0, 2.0, 2.0]}
    spec = parse_sweep(data)
    assert spec.base.duration == 1.5 and spec.base.disturbances[0].start == 0.25
    assert spec.controller_scenarios[0].controller_params["R"] == [2.0, 2.0, 2.0]
    points = [(spec.sample_values(i)["initial_state.tilt_deg"],
               spec.sample_values(i)["initial_state.tilt_direction_deg"]) for i in range(12)]
    # first grid entry slowest; sample i at grid point i % 6
    assert points[:6] == [(1.0, 0.0), (1.0, 90.0), (2.0, 0.0), (2.0, 90.0), (3.0, 0.0),
                          (3.0, 90.0)]
    assert points[6:] == points[:6]


def test_controller_parameter_lists_are_one_column_per_element():
    data = _vary({"controller.params.R": {"choice": [[1.0, 1.0, 1.0], [10.0, 10.0, 10.0]]}})
    data.pop("controllers")
    spec = parse_sweep(data)
    names = [c for c, _ in spec.columns()]
    assert {"controller.params.R[0]", "controller.params.R[2]"} <= set(names)
    case = spec.case(1)
    assert case.scenario.controller_params["R"] == [case.values[f"controller.params.R[{j}]"]
                                                   for j in range(3)]
    row = evaluate_runs(spec, [1])[0]
    assert row["status"] == "ok" and row["controller.params.R[0]"] in (1.0, 10.0)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 80.0), st.floats(-360.0, 360.0))
def test_tilt_to_angles_is_exact(tilt_deg, direction_deg):
    tilt, direction = math.radians(tilt_deg), math.radians(direction_deg)
    phi, theta = tilt_to_angles(tilt, direction)
    # body z axis in world coordinates for R = Ry(theta) Rx(phi)
    axis = np.array([math.sin(theta) * math.cos(phi), -math.sin(phi),
                     math.cos(theta) * math.cos(phi)])
    expected = np.array([math.sin(tilt) * math.cos(direction),
                         math.sin(tilt) * math.sin(direction), math.cos(tilt)])
    assert np.allclose(axis, expected, atol=1e-13)
    assert math.acos(min(1.0, math.cos(phi) * math.cos(theta))) == pytest.approx(tilt, abs=1e-7)


# --------------------------------------------------------------------------- running
def test_reference_sweep_writes_results_and_summaries(reference_sweep, spec_file):
    table = read_results(reference_sweep)
    assert table.column("run").to_pylist() == list(range(10))
    assert set(table.column("status").to_pylist()) == {"ok"}
    for name in ("manifest.json", "results.parquet", "summary.json", "summary.md",
                 "success.png", "metrics.png"):
        assert (reference_sweep / name).is_file(), name
    assert not list((reference_sweep / "parts").glob("*.parquet"))  # consolidated
    summary = json.loads((reference_sweep / "summary.json").read_text())
    lqr = summary["controllers"]["lqr"]
    assert lqr["valid"] == 5 and lqr["successes"] == 5
    assert lqr["ci95_wilson"] == pytest.approx(list(wilson_interval(5, 5)))
    assert lqr["metrics"]["peak_tilt_deg"]["count"] == 5
    assert "| lqr-soft |" in (reference_sweep / "summary.md").read_text()
    # Rerunning a finished sweep computes nothing and gives the same rows.
    again = run_sweep(load_sweep(spec_file), reference_sweep, workers=1, progress=False)
    assert again["runs_new"] == 0 and again["complete"]


def test_replay_of_run_k_equals_the_sweeps_run_k(reference_sweep, spec_file, tmp_path):
    spec = load_sweep(spec_file)
    row = rows(reference_sweep)[7]
    summary, result = replay_run(spec, 7, tmp_path / "replay", plots=False)
    assert summary["status"] == row["status"] == "ok"
    for m in ("peak_tilt_deg", "max_motor_torque_Nm"):
        assert summary["metrics"][m]["value"] == row[m]
    assert math.degrees(result.tilt()[-1]) == row["final_tilt_deg"]
    info = json.loads((tmp_path / "replay" / "sweep_run.json").read_text())
    assert info["run"] == 7 and info["controller"] == "lqr-soft"
    assert (tmp_path / "replay" / "timeseries.csv").is_file()
    # Into the sweep's own folder: written under replay-K instead.
    code = main(["sweep", str(spec_file), "--out", str(reference_sweep), "--replay", "2",
                 "--no-plots", "--format", "json"])
    assert code == 0 and (reference_sweep / "replay-2" / "summary.json").is_file()
    with pytest.raises(BallbotInputError, match="out of range"):
        replay_run(spec, 10, tmp_path / "x")


def test_replay_through_run_and_write_when_designed_on_the_sampled_robot(tmp_path):
    data = _mutate(design="perturbed", runs=1, controllers=None)
    spec = parse_sweep(data)
    row = evaluate_runs(spec, [0])[0]
    summary, _ = replay_run(spec, 0, tmp_path, plots=False)
    assert summary["metrics"]["peak_tilt_deg"]["value"] == row["peak_tilt_deg"]


def test_two_workers_give_identical_results(reference_sweep, spec_file, tmp_path):
    run_sweep(load_sweep(spec_file), tmp_path / "w2", workers=2, progress=False, plots=False,
              backend="reference")
    assert same_rows(rows(tmp_path / "w2"), rows(reference_sweep))


def test_dask_local_cluster_gives_identical_results(reference_sweep, spec_file, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        summary = run_sweep(load_sweep(spec_file), tmp_path / "dask", backend="reference",
                            scheduler=cluster.scheduler_address, progress=False, plots=False)
    assert summary["complete"]
    assert same_rows(rows(tmp_path / "dask"), rows(reference_sweep))


def test_resume_after_sigkill_loses_and_repeats_nothing(reference_sweep, spec_file, tmp_path):
    out = tmp_path / "killed"
    # The reference backend: the compiled one could finish before the kill.
    cmd = [sys.executable, "-m", "ballbot.cli", "sweep", str(spec_file), "--out", str(out),
           "--workers", "1", "--quiet", "--no-plots", "--backend", "reference"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list((out / "parts").glob("part-*.parquet"))) >= 3:
                break
            time.sleep(0.005)
        assert proc.poll() is None, "the sweep ended before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
        if proc.stderr is not None:
            proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    partial = read_results(out).column("run").to_pylist()
    assert 3 <= len(partial) < 10 and not (out / "results.parquet").exists()
    # Restart with the same command: only the missing runs are computed.
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    final = rows(out)
    assert [r["run"] for r in final] == list(range(10))  # every run exactly once
    assert same_rows(final, rows(reference_sweep))
    assert not list(out.rglob(".*.tmp"))


def test_folder_of_another_sweep_is_refused(reference_sweep):
    with pytest.raises(BallbotInputError, match="holds results of another sweep"):
        run_sweep(parse_sweep(_mutate(seed=99)), reference_sweep, workers=1, progress=False)


def test_resume_after_a_code_change_is_flagged(reference_sweep, spec_file, tmp_path, capsys):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(reference_sweep, out)
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["code_hashes"] = ["0" * 64]
    (out / "manifest.json").write_text(json.dumps(manifest))
    code = main(["sweep", str(spec_file), "--out", str(out), "--quiet", "--no-plots"])
    err = capsys.readouterr().err
    assert code == 0 and "another version of the code" in err
    assert json.loads((out / "manifest.json").read_text())["code_hashes"][0] == "0" * 64
    assert json.loads((out / "summary.json").read_text())["code_changed"] is True


def test_progress_bar_goes_to_stderr(tmp_path, capsys):
    spec = parse_sweep(_mutate(runs=1, controllers=None))
    run_sweep(spec, tmp_path / "p", workers=1, progress=True, plots=False)
    assert "1/1" in capsys.readouterr().err


def test_unknown_backend_is_a_user_error(tmp_path):
    with pytest.raises(BallbotInputError, match=r"unknown simulation backend 'warp' "
                                                r"\(available: auto, fast, fast-vecmath, "
                                                r"reference\)"):
        run_sweep(parse_sweep(_mutate(runs=1)), tmp_path / "b", backend="warp")


# The fast backend's rows equal the reference's to rounding (observed ~1e-13 relative on the
# settling times, ~1e-16 elsewhere; docs/performance.md), not bit for bit.
FAST_RTOL = 1e-9


def close_rows(a: list[dict], b: list[dict], rtol: float = FAST_RTOL) -> bool:
    """Rows equal in every non-float column and within ``rtol`` (or both nan) in the floats."""
    if len(a) != len(b):
        return False
    for ra, rb in zip(a, b, strict=True):
        if ra.keys() != rb.keys():
            return False
        for key, x in ra.items():
            y = rb[key]
            if isinstance(x, float) and isinstance(y, float):
                if not (math.isnan(x) and math.isnan(y)) and not math.isclose(
                        x, y, rel_tol=rtol, abs_tol=1e-12):
                    return False
            elif x != y:
                return False
    return True


def manifest_backend(out_dir: Path) -> str:
    return json.loads((out_dir / "manifest.json").read_text())["backend"]


SHORT = _mutate(runs=2)  # runs 0-3 of TINY (the draws depend on the sample, not on runs)


@pytest.fixture(scope="module")
def fast_sweep(tmp_path_factory) -> Path:
    """SHORT run uninterrupted with the default backend, where numba is installed."""
    pytest.importorskip("numba")
    out = tmp_path_factory.mktemp("fast") / "out"
    summary = run_sweep(parse_sweep(SHORT), out, workers=1, progress=False, plots=False)
    assert summary["complete"] and summary["backend"] == "fast"
    return out


def test_auto_backend_is_fast_with_numba(fast_sweep, reference_sweep):
    assert resolve_backend("auto") == "fast"
    assert manifest_backend(fast_sweep) == "fast"
    assert json.loads((fast_sweep / "summary.json").read_text())["backend"] == "fast"
    assert "backend `fast`" in (fast_sweep / "summary.md").read_text()
    assert close_rows(rows(fast_sweep), rows(reference_sweep)[:4])


def test_auto_backend_falls_back_to_reference_without_numba(monkeypatch, reference_sweep,
                                                            fast_sweep, tmp_path):
    monkeypatch.setitem(sys.modules, "numba", None)  # import numba raises ImportError
    assert resolve_backend("auto") == "reference"
    summary = run_sweep(parse_sweep(SHORT), tmp_path / "ref", workers=1, progress=False,
                        plots=False)
    assert summary["backend"] == manifest_backend(tmp_path / "ref") == "reference"
    assert same_rows(rows(tmp_path / "ref"), rows(reference_sweep)[:4])  # bit for bit
    with pytest.raises(BallbotInputError, match=r"backend 'fast': .*pip install 'ballbot\[fast"):
        run_sweep(parse_sweep(SHORT), tmp_path / "f", backend="fast")
    # A folder of fast runs is not continued with the reference simulator: no mixed folder.
    with pytest.raises(BallbotInputError, match="holds results of the 'fast' backend, which "
                                                "cannot run here"):
        run_sweep(parse_sweep(SHORT), fast_sweep, workers=1, progress=False)


@pytest.mark.parametrize("first", ["reference", "fast"])
def test_resume_keeps_the_folders_backend(first, fast_sweep, reference_sweep, tmp_path):
    """The backend is not in the spec hash: the default (auto) resumes a folder with the
    backend that computed its runs, whatever this machine would pick for a new one, and the
    rows are those of an uninterrupted sweep with that backend, bit for bit. Another backend
    named explicitly is refused, so a folder never mixes backends."""
    out = tmp_path / first
    part = run_sweep(parse_sweep(SHORT), out, workers=1, progress=False, plots=False,
                     backend=first, max_runs=2)
    assert not part["complete"]
    summary = run_sweep(parse_sweep(SHORT), out, workers=1, progress=False, plots=False)
    assert summary["complete"] and summary["runs_new"] == 2
    assert summary["backend"] == manifest_backend(out) == first
    expected = rows(reference_sweep)[:4] if first == "reference" else rows(fast_sweep)
    assert same_rows(rows(out), expected)
    other = "fast" if first == "reference" else "reference"
    with pytest.raises(BallbotInputError, match=f"holds results of the '{first}' backend, not "
                                                f"'{other}': resume with --backend {first}"):
        run_sweep(parse_sweep(SHORT), out, backend=other)


def test_builtin_study_rows_equal_with_the_default_and_reference_backends(tmp_path, capsys):
    """A built-in study (shortened) on the command line: the default backend is the fast one
    here, it runs every case in the compiled loop, and its rows are the reference's."""
    pytest.importorskip("numba")
    import ballbot.sweep.executor as executor

    path = resolve_sweep_path("pham-robustness")
    short = write_spec(tmp_path / "pham.yaml",
                       load_yaml_mapping(path) | {"runs": 2, "duration": 3.0})
    out = {}
    for backend in ("reference", None):
        out[backend] = tmp_path / str(backend)
        argv = ["sweep", str(short), "--out", str(out[backend]), "--workers", "1", "--no-plots"]
        assert main(argv + (["--backend", backend] if backend else [])) == 0
        assert f"(backend: {backend or 'fast'})" in capsys.readouterr().out
    assert manifest_backend(out[None]) == "fast"
    assert close_rows(rows(out[None]), rows(out["reference"]))
    assert {r["status"] for r in rows(out[None])} == {"ok"}
    # Every run of the study goes through the compiled loop, none to the reference simulator.
    spec = load_sweep(short)
    fallbacks = []
    original = executor.simulate_case

    def spy(case):
        fallbacks.append(case.run)
        return original(case)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(executor, "simulate_case", spy)
        evaluate_runs(spec, range(spec.n_runs), backend="auto")
    assert fallbacks == []


@pytest.mark.slow
@pytest.mark.parametrize("study", ["pham-robustness", "lotfiani-robustness"])
def test_robustness_rows_equal_with_the_default_and_reference_backends(tmp_path, study):
    """The whole built-in study, both ways (Pham's about 30 s on 2 cores, Lotfiani's, at 1 ms
    samples in the reference simulator, about 5 min)."""
    pytest.importorskip("numba")
    for backend in ("reference", "auto"):
        assert main(["sweep", study, "--out", str(tmp_path / backend), "--quiet",
                     "--no-plots", "--backend", backend]) == 0
    assert manifest_backend(tmp_path / "auto") == "fast"
    assert close_rows(rows(tmp_path / "auto"), rows(tmp_path / "reference"))


# --------------------------------------------------------------------------- statistics
def test_wilson_interval_against_hand_computed_values():
    # k = 8 of n = 10, z = 1.959964: p = 0.8, z^2 = 3.841459,
    # centre = (0.8 + 3.841459/20) / (1 + 3.841459/10) = 0.992073 / 1.384146 = 0.716740,
    # half = 1.959964 * sqrt(0.016 + 3.841459/400) / 1.384146 = 0.313617 / 1.384146 = 0.226578,
    # so [0.716740 - 0.226578, 0.716740 + 0.226578] = [0.490162, 0.943318].
    low, high = wilson_interval(8, 10)
    assert low == pytest.approx(0.490162, abs=2e-6)
    assert high == pytest.approx(0.943318, abs=2e-6)
    # k = 0: lower bound 0, upper z^2 / (n + z^2).
    z2 = 1.959963984540054 ** 2
    assert wilson_interval(0, 20) == pytest.approx((0.0, z2 / (20 + z2)), abs=1e-12)
    assert wilson_interval(20, 20)[1] == 1.0
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_clopper_pearson_closed_form_at_zero_successes():
    # k = 0: upper bound 1 - (alpha/2)^(1/n).
    assert clopper_pearson_interval(0, 10) == pytest.approx((0.0, 1 - 0.025 ** 0.1), rel=1e-12)
    lo, hi = clopper_pearson_interval(8, 10)
    wl, wh = wilson_interval(8, 10)
    assert lo < wl and hi > wh  # the exact interval is the wider one here


def test_region_of_attraction_on_a_synthetic_grid():
    directions = np.arange(0.0, 360.0, 45.0)
    tilts = np.arange(1.0, 11.0)
    true_radius = {d: 5.0 + 3.0 * math.cos(math.radians(d)) for d in directions}
    mag, dirs, ok = [], [], []
    for d in directions:
        for m in tilts:
            for _ in range(2):  # two runs per grid point
                mag.append(m)
                dirs.append(d + (360.0 if d == 0.0 else 0.0))  # 360 is direction 0
                ok.append(m <= true_radius[d] + 1e-9)
    ok = np.array(ok)
    # A hole: at 90 deg one of the two runs at 3 deg fails, which bounds that direction at 2.
    hole = [i for i, (m, d) in enumerate(zip(mag, dirs, strict=True)) if d == 90 and m == 3][0]
    ok[hole] = False
    roa = region_of_attraction(mag, dirs, ok)
    assert roa["directions_deg"] == list(directions)
    expect = [math.floor(true_radius[d] + 1e-9) for d in directions]
    expect[2] = 2.0
    assert roa["radius_deg"] == expect
    assert roa["first_failure_deg"][2] == 3.0 and roa["first_failure_deg"][0] == 9.0
    assert roa["min_radius_deg"] == 2.0
    assert all(roa["bounded"])
    all_ok = region_of_attraction(mag, dirs, np.ones(len(mag), bool))
    assert all_ok["radius_deg"] == [10.0] * 8 and not any(all_ok["bounded"])
    assert all_ok["first_failure_deg"] == [None] * 8
    none_ok = region_of_attraction(mag, dirs, np.zeros(len(mag), bool))
    assert none_ok["radius_deg"] == [0.0] * 8


def test_region_of_attraction_summary_from_a_tilt_grid(tmp_path):
    data = _vary({"initial_state.tilt_deg": {"grid": [2.0, 6.0, 2]},
                  "initial_state.tilt_direction_deg": {"grid": [0.0, 180.0, 2]}},
                 drop=("initial_state.phi_deg", "robot.body.mass", "robot.body.inertia",
                       "disturbances[0].force[1]"))
    data.pop("seed")
    data.pop("runs")
    data["controllers"] = [{"kind": "lqr"}]
    data["set"] = {"duration": 1.0}
    summary = run_sweep(parse_sweep(data), tmp_path / "roa", workers=1, progress=False)
    roa = summary["controllers"]["lqr"]["region_of_attraction"]
    assert roa["directions_deg"] == [0.0, 180.0] and roa["radius_deg"] == [6.0, 6.0]
    assert (tmp_path / "roa" / "roa.png").is_file()
    assert "Region of attraction" in (tmp_path / "roa" / "summary.md").read_text()


# --------------------------------------------------------------------------- built-ins
def test_metric_names_match_summary_metrics(spec_file):
    from ballbot.metrics import summary_metrics
    from ballbot.scenarios import run_scenario

    spec = load_sweep(spec_file)
    keys = set(summary_metrics(run_scenario(spec.case(0).scenario)))
    assert set(default_metrics(True)) - {"final_tilt_deg"} <= keys
    assert keys - {"t_end_s"} <= set(known_metrics())


def _hardware_scenario():
    """A built-in scenario with sensor and actuator models, shortened; None if there is none."""
    from dataclasses import replace

    from ballbot.scenarios import builtin_scenario_names, load_scenario

    for name in builtin_scenario_names():
        sc = load_scenario(name)
        if getattr(sc, "sensors", None) is not None:
            return replace(sc, duration=0.5)
    return None


def test_nominal_design_is_run_scenario_with_the_nominal_design_robot(spec_file, monkeypatch):
    """design: nominal runs run_scenario(sampled scenario, design_robot=nominal robot): the
    sweep's row is that run's, and its controller's gains are the nominal robot's design, not
    the sampled robot's."""
    import ballbot.scenarios as scenarios
    from ballbot.metrics import summary_metrics

    spec = load_sweep(spec_file)
    case = spec.case(2)
    built = []

    def spy(scenario):
        built.append(original(scenario))
        return built[-1]

    original = scenarios.scenario_controller
    monkeypatch.setattr(scenarios, "scenario_controller", spy)
    result = scenarios.run_scenario(case.scenario, design_robot=spec.base.robot)
    monkeypatch.undo()
    nominal = original(replace(case.scenario, robot=spec.base.robot)).design.K
    perturbed = original(case.scenario).design.K
    assert len(built) == 1 and np.array_equal(built[0].design.K, nominal)
    assert not np.allclose(nominal, perturbed, rtol=1e-6, atol=0.0)
    row = evaluate_runs(spec, [2], backend="reference")[0]
    metrics = summary_metrics(result)
    assert row["status"] == result.status == "ok"
    for m in ("peak_tilt_deg", "max_motor_torque_Nm"):
        assert row[m] == metrics[m][0], m
    assert row["final_tilt_deg"] == math.degrees(result.tilt()[-1])


def test_sensor_noise_gets_a_seed_per_sample():
    sc = _hardware_scenario()
    if sc is None:
        pytest.skip("no built-in scenario with a sensor model")
    data = {"scenario": sc.name, "runs": 3, "seed": 5, "duration": 0.3,
            "controllers": [sc.controller, "lqr"],
            "vary": {"robot.body.mass": {"percent": 10}}}
    spec = parse_sweep(data)
    seeds = [spec.case(k).scenario.seed for k in range(spec.n_runs)]
    assert seeds[0] == seeds[1] != seeds[2]  # same sample, same noise; next sample, new noise
    assert spec.case(0).values["sensors.seed"] == seeds[0]
    assert ("sensors.seed", "int64") in spec.columns()
    fixed = parse_sweep(data | {"noise_seed": "scenario"})
    assert {fixed.case(k).scenario.seed for k in range(fixed.n_runs)} == {sc.seed}


def test_builtin_sweeps_load_and_run_their_first_runs():
    from ballbot.controllers.registry import CONTROLLERS

    names = builtin_sweep_names()
    assert {"pham-robustness", "pham-roa", "zhou-robustness", "lotfiani-robustness",
            "bonci-robustness"} <= set(names)
    for name in names:
        spec = load_sweep(name)
        assert all(c.kind in CONTROLLERS for c in spec.controllers)
        assert spec.n_runs <= 400, "keep built-in studies modest"
        # Every controller's first run, shortened to 1 s.
        path = resolve_sweep_path(name)
        short = parse_sweep(load_yaml_mapping(path) | {"duration": 1.0}, source=str(path),
                            base_dir=path.parent)
        for first in evaluate_runs(short, range(len(short.controllers))):
            assert first["status"] == "ok", (name, first["controller"], first["reason"])
    roa = load_sweep("pham-roa")
    assert roa.grid_shape == (15, 12)
