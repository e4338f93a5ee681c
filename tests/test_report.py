"""``ballbot reproduce``: the report (HTML self-contained, Markdown copy), its figures, its
comparison tables and model tables, on one or two shortened scenarios."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import numpy as np
import pytest

from ballbot.cli import build_parser, main
from ballbot.report import PAPERS, paper_scenarios, reproduce
from ballbot.report.figures import angles_figure, figure_label, png_bytes, scenario_figures
from ballbot.report.html import markdown_to_html, to_html, to_markdown
from ballbot.report.reproduce import run_one, validation_sections
from ballbot.scenarios import builtin_scenario_names
from ballbot.simulation.result import REFERENCE_NAMES, SimResult

VALIDATION = Path(__file__).resolve().parents[1] / "docs" / "validation.md"
needs_doc = pytest.mark.skipif(not VALIDATION.is_file(), reason="docs/validation.md not found")


# --------------------------------------------------------------------------- markdown
def test_markdown_subset():
    md = """# Title

Some `code | x`, **bold**, *italic*, 2 * pi * r, a [doc](other.md) and
a [site](https://example.org).

| a | b |
|---|---|
| 1 < 2 | **x** |

* item one
  continued
* item two
"""
    html = markdown_to_html(md, shift=1)
    assert "<h2>Title</h2>" in html
    assert "<code>code | x</code>" in html and "<strong>bold</strong>" in html
    assert "<em>italic</em>" in html and "2 * pi * r" in html
    assert "a doc and" in html and '<a href="https://example.org">site</a>' in html
    assert "<td>1 &lt; 2</td>" in html and "<td><strong>x</strong></td>" in html
    assert "<ul>\n<li>item one\ncontinued</li>\n<li>item two</li>\n</ul>" in html


def test_markdown_fenced_code_ordered_lists_and_raw_html():
    # Old code (a hand-written converter): a fenced block became a paragraph with its "#"
    # lines as headings, "1." lines a paragraph, and the tag <b> went through as markup.
    md = """Steps:

1. install
2. run `ballbot demo`
3. read **summary.md**

```bash
# a comment, not a heading
ballbot simulate pham-balance --out out   # *not* emphasis
```

<b>raw</b> and [a relative link](docs/x.md)
"""
    html = markdown_to_html(md, shift=2)
    assert ("<ol>\n<li>install</li>\n<li>run <code>ballbot demo</code></li>\n"
            "<li>read <strong>summary.md</strong></li>\n</ol>") in html
    assert ('<pre><code class="language-bash"># a comment, not a heading\n'
            "ballbot simulate pham-balance --out out   # *not* emphasis\n</code></pre>") in html
    assert "<h" not in html  # no heading made of the code's "#" line
    assert "&lt;b&gt;raw&lt;/b&gt; and a relative link" in html


def test_markdown_copy_shifts_headings_but_not_code():
    from ballbot.report.html import MarkdownText

    text = "# One\n\nSetext\n------\n\n```\n# code\n```\n"
    md = to_markdown([MarkdownText(text, shift=1)])
    # Old code shifted every line that looked like a heading, the fenced "# code" too.
    assert md == "## One\n\n### Setext\n\n```\n# code\n```\n"


@needs_doc
def test_validation_sections_belong_to_papers():
    _, sections = validation_sections(VALIDATION.read_text(encoding="utf-8"))
    owner = {s.heading.split(".")[0]: s.paper for s in sections}
    assert owner["4"] == owner["5"] == owner["6"] == "pham"
    assert owner["7"] == "zhou-hong" and owner["8"] == "bonci" and owner["10"] == "lotfiani"
    assert owner["1"] == owner["3"] == ""  # about every paper: common


def test_papers_and_their_scenarios():
    assert list(PAPERS) == ["pham", "zhou-hong", "bonci", "lotfiani"]
    usage = build_parser()._subparsers._group_actions[0].choices["reproduce"].format_help()
    assert all(key in usage for key in PAPERS)
    names = builtin_scenario_names()
    assert set(paper_scenarios("pham")) >= {n for n in names if n.startswith("pham-")}
    assert paper_scenarios("pham")[0] == "pham-balance"  # ordered by figure number (Fig. 8)
    for key, p in PAPERS.items():
        assert all(n.startswith(p.prefix) for n in paper_scenarios(key)) or key == "bonci"


def test_figure_label():
    assert figure_label("Pham et al. 2018, Numerical Simulation, Fig. 10 (dotted)") == "Fig. 10"
    assert figure_label("Lotfiani et al., section VI.A, Figs. 6-9") == "Figs. 6-9"
    assert figure_label("no figure") == ""


# --------------------------------------------------------------------------- figures
def _result(reference_name: str = "line", yaw: bool = True) -> SimResult:
    t = np.arange(0.0, 3.0 + 1e-9, 0.01)
    n = t.size
    x = np.zeros((n, 10))
    x[:, 0] = 0.2 * t
    x[:, 2] = 0.02 * np.sin(t)
    x[:, 4] = 0.3 * t if yaw else 0.0
    x[:, 5] = 0.2
    refs = np.zeros((n, len(REFERENCE_NAMES)))
    refs[:, 0] = 0.2 * t
    refs[:, 2] = 0.2
    u = np.column_stack([np.sin(t)] * 3)
    rng = np.random.default_rng(0)
    sig = {"phi_meas": x[:, 2] + 1e-3 * rng.normal(size=n),
           "theta_meas": x[:, 3] + 1e-3 * rng.normal(size=n),
           "x_meas": x[:, 0] + 1e-3 * rng.normal(size=n),
           "y_meas": x[:, 1] + 1e-3 * rng.normal(size=n),
           "voltage_1": np.sin(t), "current_1": np.cos(t)}
    return SimResult(time=t, states=x, inputs=u, commanded_inputs=u, references=refs,
                     signals=sig, signal_units={k: "" for k in sig},
                     status="ok", t_end=3.0, reason="", plant_name="3d", robot_name="r",
                     controller_name="c", reference_name=reference_name,
                     input_names=("tau_1", "tau_2", "tau_3"), input_units=("N m",) * 3)


def test_scenario_figures_follow_what_the_run_does():
    figs = scenario_figures(_result(), paper="pham", source="x, Fig. 16", name="s")
    keys = [f.key for f in figs]
    assert keys[:3] == ["angles", "path", "position"]
    assert {"yaw", "velocity", "measured-angles", "measured-path", "motors"} <= set(keys)
    assert keys[-1] == "torques"
    assert all(f.png.startswith(b"\x89PNG") for f in figs)
    assert "(as Fig. 16)" in figs[0].caption
    lot = scenario_figures(_result("hold", yaw=False), paper="lotfiani", name="s")
    assert "psi" in lot[0].caption and "yaw" not in [f.key for f in lot]


def test_blocks_render_the_same_in_html_and_markdown():
    from ballbot.report.html import Figure, Figures, Heading, Paragraph, Table

    png = png_bytes(angles_figure(_result()))
    blocks = [Heading("T", 1), Paragraph("a `b`"), Table(("q", "verdict"),
                                                         (("x | y", "not reproduced"),), 1),
              Figures((Figure(png, "cap", "s/figures/angles.png"),))]
    html = to_html(blocks, "title")
    assert '<td class="bad">not reproduced</td>' in html
    assert html.count("data:image/png;base64,") == 1
    md = to_markdown(blocks)
    assert "| x \\| y | not reproduced |" in md and "![cap](s/figures/angles.png)" in md


# --------------------------------------------------------------------------- reproduce
def _no_external_resources(html: str) -> None:
    assert not re.search(r"<(script|link|iframe)\b", html)
    assert not re.search(r'src="(?!data:)', html)
    assert "@import" not in html and "url(" not in html


@needs_doc
def test_reproduce_one_short_scenario(tmp_path):
    rep = reproduce(tmp_path, ["pham"], scenarios=["pham-impulse"], max_duration=0.6,
                    viewer=False, validation=VALIDATION, progress=False)
    assert rep.ok and [r.name for r in rep.runs] == ["pham-impulse"]
    run = rep.runs[0]
    assert run.status == "ok" and run.wall_s > 0
    folder = tmp_path / "pham-impulse"
    assert (folder / "timeseries.csv").is_file() and (folder / "summary.json").is_file()
    html = rep.html_path.read_text(encoding="utf-8")
    _no_external_resources(html)
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', html)
    assert len(images) >= 3
    assert all(base64.b64decode(i).startswith(b"\x89PNG") for i in images)
    # The comparison table: the paper's numbers beside ours, with verdicts and explanations.
    assert ("<th>quantity</th><th>paper</th><th>ours</th><th>unit</th><th>our metric</th>"
            "<th>verdict</th>") in html
    assert "peak roll after the y-z impulse" in html and "Fig. 9(a)" in html
    assert "shortened from 30 s to 0.6 s" in html
    # The model tables of docs/validation.md, as HTML tables.
    assert "Model tables" in html and "g_r3(0)" in html and "<td>0.16443</td>" in html
    md = rep.md_path.read_text(encoding="utf-8")
    assert "| quantity | paper | ours | unit | our metric | verdict | explanation |" in md
    links = re.findall(r"\]\(([^)\s]+\.png)\)", md)
    assert links and all((tmp_path / p).is_file() for p in links)
    data = json.loads(rep.json_path.read_text())
    assert data["scenarios"][0]["name"] == "pham-impulse" and data["planned"] == 1


def test_interrupted_run_keeps_what_is_done(tmp_path):
    def stop(run):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        reproduce(tmp_path, ["pham"], scenarios=["pham-balance", "pham-impulse"],
                  max_duration=0.3, viewer=False, progress=False, on_done=stop)
    assert (tmp_path / "pham-balance" / "summary.json").is_file()
    assert not (tmp_path / "pham-impulse").exists()
    html = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert "partial: 1 of 2 scenarios done (interrupted)" in html
    assert json.loads((tmp_path / "report.json").read_text())["interrupted"] is True


def test_a_failing_scenario_is_reported_not_raised(tmp_path):
    run = run_one("no-such-scenario", "pham", tmp_path)
    assert run.status == "error" and "no-such-scenario" in run.error


def test_bonci_report_is_model_tables(tmp_path):
    rep = reproduce(tmp_path, ["bonci"], viewer=False, progress=False,
                    validation=VALIDATION if VALIDATION.is_file() else None)
    html = rep.html_path.read_text(encoding="utf-8")
    assert "his section is the model tables" in html
    if VALIDATION.is_file():
        assert "14-state" in html


@needs_doc
def test_cli_reproduce(tmp_path, capsys):
    code = main(["reproduce", "pham", "--scenario", "pham-balance", "--max-duration", "0.3",
                 "--out", str(tmp_path), "--no-viewer", "--validation", str(VALIDATION),
                 "--jobs", "1"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "pham-balance" in out and "report written to" in out
    assert (tmp_path / "report.html").is_file() and (tmp_path / "report.md").is_file()


def test_cli_reproduce_errors_one_line(tmp_path, capsys):
    code = main(["reproduce", "pham", "--scenario", "zhou-square", "--out", str(tmp_path)])
    _, err = capsys.readouterr()
    assert code == 2 and err.startswith("ballbot: error: ") and err.count("\n") == 1
    code = main(["reproduce", "no-such-paper", "--out", str(tmp_path)])
    _, err = capsys.readouterr()
    assert code == 2 and "unknown paper 'no-such-paper'" in err and err.count("\n") == 1


def test_parallel_jobs_keep_the_papers_order(tmp_path):
    rep = reproduce(tmp_path, ["pham"], scenarios=["pham-balance", "pham-impulse"],
                    max_duration=0.2, viewer=False, progress=False, jobs=2)
    assert [r.name for r in rep.runs] == ["pham-balance", "pham-impulse"]
    assert all(r.status == "ok" for r in rep.runs)
    assert "with 2 worker processes" in rep.html_path.read_text(encoding="utf-8")


@needs_doc
def test_validation_verdicts_agree_with_the_scenario_files():
    """A row of docs/validation.md about a scenario claims no verdict its file cannot give.

    The report shows both: the scenario's table (verdicts from its file: "reproduced" / "not
    reproduced" only for a paper number with a tolerance, else "reported") and the embedded
    doc. Old docs: pham-exp-line's final error was "reported" in one and "not reproduced" in
    the other (with a third number, 2.8 mm); six more rows did the same.
    """
    from ballbot.scenarios import load_scenario

    _, sections = validation_sections(VALIDATION.read_text(encoding="utf-8"))
    checked = 0
    for sec in sections:
        if not sec.paper:
            continue
        scenarios = {n: load_scenario(n) for n in paper_scenarios(sec.paper)}
        for line in sec.text.splitlines():
            if not line.startswith("|") or set(line) <= set("|-: "):
                continue
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if cells[-1] in ("verdict", "verdicts"):
                continue
            about = {n for n in scenarios
                     if re.search(rf"(?<![\w-]){re.escape(n)}(?![\w-])", cells[0])}
            for number in re.findall(r"Figs?\.\s*(\d+)", " ".join(cells[:2])):
                about |= {n for n, s in scenarios.items()
                          if re.search(rf"Figs?\.\s*{number}\b", s.source or "")}
            if not about:
                continue  # a model table or a claim across scenarios
            checked += 1
            verdict = re.sub(r"[*_]", "", cells[-1]).strip().lower()
            can_judge = any(pr.value is not None and pr.tolerance > 0
                            for n in about for pr in scenarios[n].paper_results)
            if verdict.startswith(("reproduced", "not reproduced")):
                assert can_judge, (sorted(about), cells[-1][:80])
    assert checked >= 12  # the rows about pham, zhou and lotfiani scenarios were found


def test_key_metrics_say_which_number_they_are():
    # Old code: "final position error 0.003293 m" (the true position) beside a comparison row
    # "final position error ... 0.00302" (the odometry) with nothing to tell them apart.
    from ballbot.report.reproduce import _comparison_table, _key_metrics

    summary = {"metrics": {"final_position_error_m": {"value": 0.003293, "unit": "m"},
                           "final_position_error_measured_m": {"value": 0.00302, "unit": "m"},
                           "saturation_fraction": {"value": 0.25, "unit": "-"}}}
    text = _key_metrics(summary)
    assert "final position error (true position) 0.003293 m" in text
    assert "final position error (encoder odometry) 0.00302 m" in text
    assert "time at the torque limit 25 %" in text
    table = _comparison_table([{"quantity": "final position error", "paper": 0.2,
                                "ours": 0.00302, "unit": "m", "verdict": "reported",
                                "metric": "final_position_error_measured_m", "note": ""}])
    assert table.rows[0][4] == "`final_position_error_measured_m`"
    assert table.headers[table.verdict_column] == "verdict"
