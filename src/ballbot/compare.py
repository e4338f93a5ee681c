"""Several runs side by side: what ``ballbot compare`` writes.

A comparison is a list of named runs: scenarios, or one scenario under several controllers
(each designed by the scenario's own design settings, ``--controllers lqr,mpc``). Each run is
simulated and written like ``ballbot simulate`` writes it (``OUT/<label>/``); the table of
their metrics (``comparison.md``, ``comparison.json``) is rewritten after every run, so an
interrupted comparison keeps the runs already done, and the overlay figure
(``comparison.png``: tilt, ball position and ball speed against time) is drawn at the end.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ballbot.errors import BallbotInputError

#: The metrics the table shows, in its order, with their labels; a row appears when at least
#: one run has the metric (the MPC solver's times only for MPC runs, the tracking error only
#: for a moving reference).
TABLE_METRICS: tuple[tuple[str, str], ...] = (
    ("peak_tilt_deg", "peak tilt [deg]"),
    ("final_tilt_deg", "final tilt [deg]"),
    ("settling_time_tilt_s", "tilt 2 % settling [s]"),
    ("peak_position_excursion_m", "peak ball excursion [m]"),
    ("final_position_error_m", "final position error [m]"),
    ("peak_tracking_error_m", "peak tracking error [m]"),
    ("rms_tracking_error_m", "RMS tracking error [m]"),
    ("peak_ball_speed_m_s", "peak ball speed [m/s]"),
    ("max_motor_torque_Nm", "max motor torque [N m]"),
    ("saturation_fraction", "time at the torque limit [%]"),
    ("control_energy_J", "control energy [J]"),
    ("mpc_solve_time_median_ms", "MPC solve time, median [ms]"),
    ("mpc_solve_time_max_ms", "MPC solve time, worst [ms]"),
    ("mpc_fallback_samples", "MPC fallback samples"),
)

_LABEL = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


@dataclass(frozen=True)
class ComparedRun:
    """One run of a comparison: its label (also its folder's name) and its scenario."""

    label: str
    scenario: Any


def comparison_runs(scenarios: Sequence[str], *, controllers: Sequence[str] = (),
                    duration: float | None = None, sets: Sequence[str] = ()) -> list[ComparedRun]:
    """The runs of ``ballbot compare``: each scenario, or one scenario under each controller.

    Parameters
    ----------
    scenarios : sequence of str
        Built-in scenario names or scenario files; two or more, or one with ``controllers``.
    controllers : sequence of str, optional
        Controller kinds to run the one scenario under (its parameters are kept for its own
        kind and dropped for the others, as ``ballbot simulate --controller`` does).
    duration : float, optional
        Simulated time [s] of every run.
    sets : sequence of str
        ``KEY=VALUE`` changes applied to every run (``--set``).
    """
    from ballbot.overrides import load_scenario_with

    if controllers and len(scenarios) != 1:
        raise BallbotInputError(f"--controllers compares one scenario under several "
                                f"controllers: got {len(scenarios)} scenarios")
    if not controllers and len(scenarios) < 2:
        raise BallbotInputError("compare needs two or more scenarios, or one scenario with "
                                "--controllers KIND,KIND")
    if controllers:
        _check_labels(controllers)
        return [ComparedRun(kind, load_scenario_with(scenarios[0], controller=kind,
                                                     duration=duration, sets=sets)[0])
                for kind in controllers]
    runs = []
    for name in scenarios:
        scenario, _ = load_scenario_with(name, duration=duration, sets=sets)
        runs.append(ComparedRun(scenario.name, scenario))
    _check_labels([r.label for r in runs])
    return runs


def _check_labels(labels: Sequence[str]) -> None:
    for label in labels:
        if labels.count(label) > 1:
            raise BallbotInputError(f"compare: run '{label}' appears twice; each run is "
                                    "compared once")
        if not _LABEL.fullmatch(label) or label in (".", ".."):
            raise BallbotInputError(f"compare: run name '{label}' cannot name a folder "
                                    "(letters, digits, '.', '_', '-')")


def _value(summary: dict[str, Any], key: str) -> float | None:
    entry = summary.get("metrics", {}).get(key)
    if not entry or entry.get("value") is None:
        return None
    value = float(entry["value"])
    if not math.isfinite(value):
        return None
    return 100.0 * value if key == "saturation_fraction" else value


def comparison_table(summaries: Sequence[dict[str, Any]], labels: Sequence[str]) -> dict[str, Any]:
    """The metrics of several runs as a table: one row per metric, one column per run.

    Returns a dict with ``runs`` (each run's label, scenario, controller, status, end time
    and reason) and ``rows`` (each a metric's key, label and one value per run, None where the
    run has no such metric or it is not finite).
    """
    runs = [{"label": label, "scenario": s.get("scenario"),
             "controller": s.get("controller_kind"), "status": s.get("status"),
             "t_end_s": s.get("t_end_s"), "reason": s.get("reason") or ""}
            for label, s in zip(labels, summaries, strict=True)]
    rows = []
    for key, text in TABLE_METRICS:
        values = [_value(s, key) for s in summaries]
        if any(v is not None for v in values):
            rows.append({"metric": key, "label": text, "values": values})
    return {"runs": runs, "rows": rows}


def _cell(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.4g}"


def comparison_markdown(table: dict[str, Any], title: str, *, overlay: bool = True) -> str:
    """The table of :func:`comparison_table` as a Markdown page (``overlay``: it names the
    overlay figure)."""
    labels = [r["label"] for r in table["runs"]]
    head = "| | " + " | ".join(f"`{x}`" for x in labels) + " |"
    lines = [f"# {title}", "", head, "|---|" + "---:|" * len(labels)]
    lines.append("| scenario | " + " | ".join(str(r["scenario"]) for r in table["runs"]) + " |")
    lines.append("| controller | " + " | ".join(str(r["controller"]) for r in table["runs"])
                 + " |")
    lines.append("| status | " + " | ".join(
        str(r["status"]) + ("" if r["status"] == "ok" else f" at {r['t_end_s']:.3g} s")
        for r in table["runs"]) + " |")
    for row in table["rows"]:
        lines.append(f"| {row['label']} | " + " | ".join(_cell(v) for v in row["values"])
                     + " |")
    stopped = [r for r in table["runs"] if r["status"] != "ok" and r["reason"]]
    if stopped:
        lines += ["", "## Runs that stopped", ""]
        lines += [f"- `{r['label']}`: {r['reason']}" for r in stopped]
    lines += ["", "Each run's own results (time series, summary and plots) are in its folder"
              + ("; `comparison.png` overlays them." if overlay else ".")]
    return "\n".join(lines) + "\n"


def run_comparison(runs: Sequence[ComparedRun], out_dir: Path, *, backend: str = "auto",
                   plots: bool = True, notify: Callable[[str], None] | None = None,
                   progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Simulate each run, write it and the comparison; return the table.

    Parameters
    ----------
    runs : sequence of ComparedRun
        From :func:`comparison_runs`.
    out_dir : Path
        Folder of the comparison; each run is written to ``out_dir/<label>``.
    backend : {"auto", "fast", "reference"}
        The simulator (:func:`ballbot.backends.simulate_scenario`).
    plots : bool
        Write each run's plots and the overlay figure.
    notify : callable, optional
        Told when the compiled loop compiles first.
    progress : callable, optional
        Told ``"label: status"`` after each run.
    """
    from ballbot.backends import simulate_scenario
    from ballbot.resultfiles import atomic_write_text
    from ballbot.runner import run_and_write

    out_dir.mkdir(parents=True, exist_ok=True)
    title = "ballbot compare: " + " vs ".join(r.label for r in runs)
    summaries: list[dict[str, Any]] = []
    results = []
    labels: list[str] = []
    table: dict[str, Any] = {"runs": [], "rows": []}
    for run in runs:
        result, choice = simulate_scenario(run.scenario, backend=backend, notify=notify)
        summary, result = run_and_write(run.scenario, out_dir / run.label, plots=plots,
                                        result=result,
                                        extra_summary={"backend": choice.name,
                                                       "backend_note": choice.note})
        summaries.append(summary)
        results.append(result)
        labels.append(run.label)
        table = comparison_table(summaries, labels)
        atomic_write_text(out_dir / "comparison.json", json.dumps(table, indent=2))
        atomic_write_text(out_dir / "comparison.md",
                          comparison_markdown(table, title, overlay=plots))
        if progress is not None:
            progress(f"{run.label}: {summary['status']}")
    if plots:
        from ballbot.plotting import overlay_runs

        overlay_runs(results, labels, out_dir / "comparison.png", title=title)
    return table
