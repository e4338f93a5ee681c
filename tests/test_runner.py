"""The main job: `ballbot demo` and `ballbot simulate`, end to end, on both plants."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ballbot.cli import main
from ballbot.resultfiles import read_timeseries
from ballbot.scenarios import load_scenario, run_scenario


def test_demo_writes_results_plots_and_table(tmp_path, capsys):
    # The README's main job. Pham et al. 2018, Fig. 10: the ramp's peak tilt is smaller than
    # the step's; every scenario balances (status ok).
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out)]) == 0
    table = json.loads((out / "summary.json").read_text())
    rows = {r["scenario"]: r for r in table["rows"]}
    assert set(rows) == {"pham-balance", "pham-impulse", "pham-transfer-step",
                         "pham-transfer-ramp"}
    assert all(r["status"] == "ok" for r in rows.values())
    assert rows["pham-transfer-ramp"]["peak_tilt_deg"] < rows["pham-transfer-step"][
        "peak_tilt_deg"]
    for name in rows:
        for png in ("tilt.png", "position.png", "path.png", "torques.png"):
            assert (out / name / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "transfer-step-vs-ramp.png").is_file()
    assert "| pham-balance | ok |" in (out / "summary.md").read_text()
    capsys.readouterr()


def test_pham_balance_on_3d_plant_with_planar_design():
    # Issue: the Pham scenarios run on the 3D plant with the planar-designed controller. From
    # 2 deg roll + 2 deg pitch the 3D plant settles upright (tilt < 0.05 deg at 20 s) and the
    # ball returns to the origin (< 1 mm).
    scenario = load_scenario("pham-balance").with_model("3d")
    assert scenario.design_model == "planar"
    result = run_scenario(scenario)
    assert result.status == "ok"
    assert math.degrees(result.tilt()[-1]) < 0.05
    assert np.hypot(result.state("x")[-1], result.state("y")[-1]) < 1e-3


def test_simulate_cli_writes_files_with_units(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", "pham-balance", "--out", str(out), "--no-plots",
                 "--format", "json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["status"] == "ok" and summary["scenario"] == "pham-balance"
    header = (out / "timeseries.csv").read_text().splitlines()[0]
    assert "t [s]" in header and "phi [rad]" in header and "tau_1 [N m]" in header
    columns = read_timeseries(out / "timeseries.csv")
    assert columns["phi"][0] == pytest.approx(math.radians(2.0), rel=1e-12)


def test_simulate_cli_draws_plots_in_plot_processes(tmp_path, capsys):
    # Without --no-plots the plot processes (ballbot.plotjob) draw the four PNGs from the files.
    out = tmp_path / "sim"
    assert main(["simulate", "pham-balance", "--out", str(out), "--format", "json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["status"] == "ok"
    for name in ("tilt", "position", "path", "torques"):
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_reports_a_fall_with_exit_1(tmp_path, capsys):
    # Open loop from a tilt: the run ends with status 'fell', the time and the reason.
    scenario = tmp_path / "fall.yaml"
    scenario.write_text(
        "name: fall\nrobot: pham-ball-segway\nmodel: planar\ncontroller: {kind: none}\n"
        "duration: 5.0\ninitial_state: {phi_deg: 2.0}\n")
    code = main(["simulate", str(scenario), "--out", str(tmp_path / "o"), "--no-plots",
                 "--format", "json"])
    summary = json.loads(capsys.readouterr().out)
    assert code == 1
    assert summary["status"] == "fell" and 0.0 < summary["t_end_s"] < 5.0
    assert "tilt" in summary["reason"]


@pytest.mark.parametrize("robot", ["zhou-hong-ballbot", "bonci-ballbot"])
def test_lqr_baseline_balances_other_robots(tmp_path, robot):
    # The 3D LQR baseline balances each omniwheel robot from 5 deg roll on the 3D plant.
    path = tmp_path / "s.yaml"
    path.write_text(
        f"name: lqr\nrobot: {robot}\nmodel: 3d\ncontroller: {{kind: lqr}}\nsample_time: 0.01\n"
        "duration: 6.0\ninitial_state: {phi_deg: 5.0}\n")
    result = run_scenario(load_scenario(str(path)))
    assert result.status == "ok"
    assert math.degrees(result.tilt()[-1]) < 0.1
