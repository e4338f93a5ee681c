"""`ballbot compare`: several runs side by side, their table equal to each run's own summary,
written as the runs finish; bad requests get one line."""

from __future__ import annotations

import json

import pytest

from ballbot import compare
from ballbot.cli import main
from ballbot.compare import comparison_runs, run_comparison
from ballbot.errors import BallbotInputError


def _metric(summary: dict, key: str) -> float:
    return summary["metrics"][key]["value"]


def test_compare_controllers_table_equals_each_runs_summary(tmp_path, capsys):
    out = tmp_path / "cmp"
    code = main(["compare", "pham-balance", "--controllers", "pham-double-loop,lqr",
                 "--duration", "1.0", "--backend", "reference", "--out", str(out),
                 "--format", "json"])
    assert code == 0
    printed = json.loads(capsys.readouterr().out)
    table = json.loads((out / "comparison.json").read_text())
    assert printed == table
    assert [r["label"] for r in table["runs"]] == ["pham-double-loop", "lqr"]
    assert [r["controller"] for r in table["runs"]] == ["pham-double-loop", "lqr"]
    rows = {row["metric"]: row["values"] for row in table["rows"]}
    for j, label in enumerate(("pham-double-loop", "lqr")):
        summary = json.loads((out / label / "summary.json").read_text())
        assert summary["controller_kind"] == label
        # the table holds the run's own numbers, not a second computation of them
        assert rows["peak_tilt_deg"][j] == _metric(summary, "peak_tilt_deg")
        assert rows["max_motor_torque_Nm"][j] == _metric(summary, "max_motor_torque_Nm")
    # two different controllers: different torques (the runs are not one run twice)
    assert rows["max_motor_torque_Nm"][0] != rows["max_motor_torque_Nm"][1]
    # no MPC run: no MPC rows
    assert not any(k.startswith("mpc_") for k in rows)
    md = (out / "comparison.md").read_text()
    assert "| | `pham-double-loop` | `lqr` |" in md
    assert (out / "comparison.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_compare_scenarios_and_an_interrupted_comparison_keeps_the_runs_done(
        tmp_path, monkeypatch):
    runs = comparison_runs(["pham-balance", "pham-impulse"], duration=0.3)
    assert [r.label for r in runs] == ["pham-balance", "pham-impulse"]
    import ballbot.backends as backends

    real = backends.simulate_scenario
    calls = []

    def second_run_breaks(scenario, **kw):
        calls.append(scenario.name)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(scenario, **kw)

    monkeypatch.setattr(backends, "simulate_scenario", second_run_breaks)
    with pytest.raises(KeyboardInterrupt):
        run_comparison(runs, tmp_path, backend="reference", plots=False)
    table = json.loads((tmp_path / "comparison.json").read_text())
    assert [r["label"] for r in table["runs"]] == ["pham-balance"]
    assert "`comparison.png`" not in (tmp_path / "comparison.md").read_text()


def test_comparison_table_rows_only_for_metrics_some_run_has():
    a = {"scenario": "a", "status": "ok", "metrics": {
        "peak_tilt_deg": {"value": 1.5, "unit": "deg"},
        "saturation_fraction": {"value": 0.25, "unit": "-"}}}
    b = {"scenario": "b", "status": "fell", "t_end_s": 0.7, "reason": "tilt beyond 60 deg",
         "metrics": {"peak_tilt_deg": {"value": float("nan"), "unit": "deg"},
                     "mpc_solve_time_max_ms": {"value": 3.0, "unit": "ms"}}}
    table = compare.comparison_table([a, b], ["a", "b"])
    rows = {r["metric"]: r["values"] for r in table["rows"]}
    assert rows == {"peak_tilt_deg": [1.5, None], "saturation_fraction": [25.0, None],
                    "mpc_solve_time_max_ms": [None, 3.0]}
    md = compare.comparison_markdown(table, "t")
    assert "| status | ok | fell at 0.7 s |" in md
    assert "- `b`: tilt beyond 60 deg" in md


@pytest.mark.parametrize("argv, message", [
    (["pham-balance"], "two or more scenarios"),
    (["pham-balance", "pham-balance"], "appears twice"),
    (["pham-balance", "pham-impulse", "--controllers", "lqr"], "one scenario"),
    (["pham-balance", "--controllers", "lqr,nope"], "'nope'"),
    (["no-such-scenario", "pham-balance"], "no-such-scenario"),
])
def test_compare_bad_requests_get_one_line_and_exit_2(tmp_path, capsys, argv, message):
    assert main(["compare", *argv, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err
    assert not (tmp_path / "x").exists()


def test_comparison_runs_rejects_a_label_that_cannot_name_a_folder():
    with pytest.raises(BallbotInputError, match="cannot name a folder"):
        comparison_runs(["pham-balance"], controllers=["lqr", "../up"])
