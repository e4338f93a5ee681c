"""Each number a summary, the demo table or a paper comparison shows is the one its label names.

And a run without any torque limit says so (issue 14: a robot without a motor section ran with
unlimited torque and no word).
"""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from ballbot.cli import main
from ballbot.runner import _demo_markdown, _row, format_table, run_and_write, scenario_warnings
from ballbot.scenarios import builtin_scenario_names, load_scenario

# words of a claim's quantity -> what its metric's name must then contain
_LABEL_WORDS = {"final": ("final", "steady_state"), "peak": ("peak", "max"),
                "largest": ("peak", "max"), "settl": ("settling",), "rms": ("rms",)}


@pytest.fixture(scope="module")
def balance(tmp_path_factory):
    """pham-balance shortened to 2 s, its files written (no plots)."""
    scenario = dataclasses.replace(load_scenario("pham-balance"), duration=2.0)
    out = tmp_path_factory.mktemp("balance")
    summary, result = run_and_write(scenario, out, plots=False)
    return summary, result


def test_every_builtin_claim_reads_a_metric_its_words_name():
    # Old code: pham-balance's "all states stabilised (final tilt)" read peak_tilt_deg.
    from ballbot.sweep.spec import known_metrics

    known = set(known_metrics())
    checked = 0
    for name in builtin_scenario_names():
        for pr in load_scenario(name).paper_results:
            if not pr.metric:
                continue
            assert pr.metric in known, (name, pr.metric)
            words = pr.quantity.lower()
            for word, markers in _LABEL_WORDS.items():
                if word in words:
                    assert any(m in pr.metric for m in markers), (name, pr.quantity, pr.metric)
                    checked += 1
    assert checked > 20  # the rule is not vacuous


def test_pham_balance_final_tilt_claim_shows_the_final_tilt(balance):
    # Old code: "ours" was the peak tilt (2.83 deg), not the final one.
    summary, result = balance
    row = next(r for r in summary["paper_comparison"] if "final tilt" in r["quantity"])
    assert row["metric"] == "final_tilt_deg"
    assert row["ours"] == pytest.approx(math.degrees(result.tilt()[-1]), rel=1e-12)
    assert row["ours"] < summary["metrics"]["peak_tilt_deg"]["value"]


def test_demo_table_and_markdown_name_what_they_show(balance):
    # Old code: the Markdown gave "ours" without saying which metric it is.
    summary, _ = balance
    row = _row(summary)
    assert row["saturation_fraction"] == summary["metrics"]["saturation_fraction"]["value"]
    table = format_table([row])
    assert "time at torque limit" in table.splitlines()[0]
    text = _demo_markdown({"model": "planar", "rows": [row],
                           "paper_comparison": {"pham-balance": summary["paper_comparison"]}})
    assert "(`final_tilt_deg`)" in text
    # the built-in robot has no motor limit: the demo's Markdown says so once
    assert "## Warnings" in text and "unlimited" in text


def test_no_torque_limit_is_said_in_summary_and_on_stderr(tmp_path, capsys):
    # Old code: no word, and summary.json had no top-level limit or warnings.
    out = tmp_path / "sim"
    assert main(["simulate", "pham-balance", "--out", str(out), "--no-plots",
                 "--format", "json"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary["torque_limit_Nm"] is None
    assert len(summary["warnings"]) == 1 and "unlimited" in summary["warnings"][0]
    lines = [ln for ln in captured.err.splitlines() if ln.startswith("ballbot: warning:")]
    assert len(lines) == 1 and "pham-ball-segway" in lines[0] and len(lines[0]) < 300
    assert json.loads((out / "summary.json").read_text())["warnings"] == summary["warnings"]


def test_a_scenario_limit_silences_the_warning(tmp_path, capsys):
    scenario = tmp_path / "limited.yaml"
    scenario.write_text("name: limited\nrobot: pham-ball-segway\nmodel: planar\n"
                        "controller: {kind: pham-double-loop}\nduration: 0.5\n"
                        "initial_state: {phi_deg: 1.0}\nsimulation: {torque_limit: 20}\n")
    assert main(["simulate", str(scenario), "--out", str(tmp_path / "o"), "--no-plots",
                 "--format", "json"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary["torque_limit_Nm"] == 20.0 and summary["warnings"] == []
    assert "warning" not in captured.err
    assert summary["settings"]["torque_limit_Nm"] == [20.0] * 3  # per wheel, for the metrics
    assert scenario_warnings(load_scenario("pham-exp-line")) == []  # its motor drivers limit
