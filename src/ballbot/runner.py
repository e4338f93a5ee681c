"""Run scenarios and write their results: what ``ballbot simulate`` and ``ballbot demo`` do.

Each scenario's files are written as soon as it finishes, and the demo's summary table is
rewritten after every scenario, so an interrupted run keeps everything already computed.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from ballbot.params import RobotParams
from ballbot.plotjob import PlotJob
from ballbot.resultfiles import atomic_write_text
from ballbot.scenarios import Scenario, effective_torque_limit, load_scenario, run_scenario

DEMO_SCENARIOS = ("pham-balance", "pham-impulse", "pham-transfer-step", "pham-transfer-ramp")


def paper_comparison(scenario: Scenario, metrics: dict[str, Any]) -> list[dict[str, Any]]:
    """Each number the paper reports for the scenario beside ours, with a verdict.

    The verdict is ``reproduced`` / ``not reproduced`` where the paper gives a value, a metric
    and a tolerance; otherwise ``reported`` (ours shown for comparison, no verdict claimed).
    """
    rows = []
    for pr in scenario.paper_results:
        ours = metrics.get(pr.metric, {}).get("value") if pr.metric else None
        verdict = "reported"
        if pr.value is not None and ours is not None and pr.tolerance > 0:
            scale = max(abs(pr.value), 1e-12)
            ok = math.isfinite(ours) and abs(ours - pr.value) <= pr.tolerance * scale
            verdict = "reproduced" if ok else "not reproduced"
        rows.append({"quantity": pr.quantity, "paper": pr.value, "ours": ours, "unit": pr.unit,
                     "metric": pr.metric, "verdict": verdict, "note": pr.note})
    return rows


def scenario_warnings(scenario: Scenario) -> list[str]:
    """What a run of the scenario does that its files may not make obvious, one line each.

    Today: no torque limit at all (a robot file without a ``motor`` torque limit, a scenario
    without ``simulation.torque_limit`` and no motor-driver model, whose voltage and current
    limits would bound the torque), so the wheels get whatever torque the controller asks for.
    """
    out = []
    if effective_torque_limit(scenario) is None and scenario.actuators is None:
        out.append(f"robot '{scenario.robot.name}' has no motor torque limit and the scenario "
                   "sets no simulation.torque_limit: the wheel torques are unlimited (give "
                   "motor.torque_limit in the robot file or simulation.torque_limit in the "
                   "scenario)")
    return out


def run_and_write(
    scenario: Scenario, out_dir: Path, *, plots: bool | PlotJob = True,
    design_robot: RobotParams | None = None, result: Any = None,
    extra_summary: dict[str, Any] | None = None,
) -> tuple[dict[str, Any], Any]:
    """Simulate a scenario and write timeseries.csv, summary.json and plots into ``out_dir``.

    Parameters
    ----------
    scenario : Scenario
    out_dir : Path
    plots : bool or PlotJob
        Write the PNG plots: in this process (``True``), or in a plot process started before
        (:class:`ballbot.plotjob.PlotJob`), or not at all (``False``).
    design_robot : RobotParams, optional
        The robot the controller is designed for (default: the scenario's; see
        :func:`ballbot.scenarios.run_scenario`).
    result : SimResult, optional
        The scenario already simulated (e.g. in the compiled loop by
        :func:`ballbot.backends.simulate_scenario`); default: simulated here with
        :func:`ballbot.scenarios.run_scenario` (the Python loop).
    extra_summary : dict, optional
        More top-level keys for summary.json (e.g. the backend that ran).

    Returns
    -------
    summary : dict
        The content of summary.json; besides :func:`ballbot.resultfiles.summary_dict`'s keys
        ``torque_limit_Nm`` (the limit in force, null for none) and ``warnings``
        (:func:`scenario_warnings`, for the caller to show).
    result : SimResult
        The simulation result.
    """
    from ballbot.metrics import summary_metrics
    from ballbot.resultfiles import write_result

    out_dir.mkdir(parents=True, exist_ok=True)
    if result is None:
        result = run_scenario(scenario, design_robot=design_robot)
    metrics = {k: {"value": v, "unit": u} for k, (v, u) in summary_metrics(result).items()}
    extra = {
        "description": scenario.description,
        "source": scenario.source,
        "controller_kind": scenario.controller,
        "sample_time_s": scenario.sample_time,
        **(extra_summary or {}),
        "paper_comparison": paper_comparison(scenario, metrics),
        "torque_limit_Nm": effective_torque_limit(scenario),
        "warnings": scenario_warnings(scenario),
    }
    write_result(result, out_dir, scenario_name=scenario.name, extra_summary=extra)
    if isinstance(plots, PlotJob):
        plots.draw(out_dir)
    elif plots:
        from ballbot.plotting import plot_result

        plot_result(result, out_dir, scenario=scenario.name)
    return json.loads((out_dir / "summary.json").read_text()), result


def _row(summary: dict[str, Any]) -> dict[str, Any]:
    m = summary.get("metrics", {})

    def val(key: str) -> float | None:
        v = m.get(key, {}).get("value")
        return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else v

    return {
        "scenario": summary["scenario"], "status": summary["status"],
        "t_end_s": summary.get("t_end_s"),
        "peak_tilt_deg": val("peak_tilt_deg"),
        "settling_time_tilt_s": val("settling_time_tilt_s"),
        "final_position_error_m": val("final_position_error_m"),
        "max_motor_torque_Nm": val("max_motor_torque_Nm"),
        "saturation_fraction": val("saturation_fraction"),
        "warnings": list(summary.get("warnings") or []),
    }


def group_warnings(rows: list[dict[str, Any]]) -> dict[str, list[str]]:
    """The demo rows' warnings, each once, with the scenarios that gave it."""
    out: dict[str, list[str]] = {}
    for row in rows:
        for warning in row.get("warnings") or []:
            out.setdefault(warning, []).append(row["scenario"])
    return out


def format_table(rows: list[dict[str, Any]]) -> str:
    """A Markdown table of demo rows."""
    cols = [("scenario", "scenario", "{}"), ("status", "status", "{}"),
            ("peak_tilt_deg", "peak tilt [deg]", "{:.3f}"),
            ("settling_time_tilt_s", "tilt 2 % settling [s]", "{:.2f}"),
            ("final_position_error_m", "final position error [m]", "{:.4f}"),
            ("max_motor_torque_Nm", "max motor torque [N m]", "{:.2f}"),
            ("saturation_fraction", "time at torque limit", "{:.0%}")]
    lines = ["| " + " | ".join(c[1] for c in cols) + " |",
             "|" + "|".join("---" for _ in cols) + "|"]
    for r in rows:
        cells = []
        for key, _, fmt in cols:
            v = r.get(key)
            cells.append("n/a" if v is None else fmt.format(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def run_demo(out_dir: Path, *, model: str = "planar",
             names: tuple[str, ...] = DEMO_SCENARIOS) -> dict[str, Any]:
    """Run Pham et al.'s simulated scenarios and write their results and a metrics table.

    Writes ``out_dir/<scenario>/`` for each scenario, ``out_dir/transfer-step-vs-ramp.png``
    (tilt of the two transfer references overlaid, as in Pham's Fig. 10), and
    ``out_dir/summary.md`` / ``summary.json`` (rewritten after every scenario).
    """
    from ballbot.plotting import overlay_tilt

    out_dir.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    results: dict[str, Any] = {}
    comparisons: dict[str, Any] = {}
    for name in names:
        scenario = load_scenario(name).with_model(model)
        summary, results[name] = run_and_write(scenario, out_dir / name)
        rows.append(_row(summary))
        comparisons[name] = summary.get("paper_comparison", [])
        table = {"model": model, "rows": rows, "paper_comparison": comparisons}
        atomic_write_text(out_dir / "summary.json", json.dumps(table, indent=2, default=str))
        atomic_write_text(out_dir / "summary.md", _demo_markdown(table))
    if "pham-transfer-step" in results and "pham-transfer-ramp" in results:
        overlay_tilt([results["pham-transfer-step"], results["pham-transfer-ramp"]],
                     ["step reference", "ramp reference (0.01 m/s)"],
                     out_dir / "transfer-step-vs-ramp.png",
                     title=f"pham-transfer-step vs pham-transfer-ramp ({model} plant)\n"
                           "body angles, step against ramp reference (Pham Fig. 10)")
    return {"model": model, "rows": rows, "paper_comparison": comparisons}


def _demo_markdown(table: dict[str, Any]) -> str:
    lines = [f"# ballbot demo: Pham et al. 2018 scenarios ({table['model']} plant)", "",
             format_table(table["rows"]), "", "## Paper numbers beside ours", ""]
    for name, rows in table["paper_comparison"].items():
        for r in rows:
            ours = "n/a" if r["ours"] is None else f"{r['ours']:.4g}"
            paper = "-" if r["paper"] is None else f"{r['paper']:g}"
            # the metric's name says which number "ours" is (peak or final, true or measured)
            metric = f" (`{r['metric']}`)" if r.get("metric") else ""
            lines.append(f"- **{name}**: {r['quantity']}: paper {paper} {r['unit']}, ours {ours} "
                         f"{r['unit']}{metric} ({r['verdict']}). {r['note']}")
    warned = group_warnings(table["rows"])
    if warned:
        lines += ["", "## Warnings", ""] + [f"- **{', '.join(names)}**: {w}"
                                            for w, names in warned.items()]
    return "\n".join(lines) + "\n"
