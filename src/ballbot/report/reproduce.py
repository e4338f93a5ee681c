"""``ballbot reproduce``: run every built-in scenario of a paper and write one report.

For each paper (:data:`PAPERS`) the scenarios are the built-in ones whose name starts with the
paper's prefix (``pham-``, ``zhou-``, ``bonci-``, ``lotfiani-``) or whose ``tags`` name the
paper. Each scenario is simulated with :func:`ballbot.runner.run_and_write`, so its
``timeseries.csv`` and ``summary.json`` are written as soon as it finishes, followed by its
paper-style figures (PNG) and a 3D viewer page; the report (``report.html``, self-contained, with
the figures embedded as base64 PNG, and its Markdown copy ``report.md``, plus ``report.json``)
is rewritten after every scenario, so an interrupted run keeps everything already done.

Layout of ``OUT``::

    report.html  report.md  report.json
    <scenario>/timeseries.csv  summary.json  viewer.html  figures/<figure>.png
    figures/<paper>-<fig>.png       # runs of one paper figure overlaid (Pham Fig. 10)

The report holds, per scenario, the figures (:func:`ballbot.report.figures.scenario_figures`),
the table of each number the paper reports beside ours with verdict and explanation
(:func:`ballbot.runner.paper_comparison`) and the wall time; per paper, its sections of
``docs/validation.md`` (the model tables); at the end the sections that concern several papers.
Runs may be shortened (``max_duration``) or use another integrator (``integrator``); the report
then says so beside each scenario and at the top.
"""

from __future__ import annotations

import json
import math
import re
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from ballbot.errors import BallbotInputError
from ballbot.plotting import overlay_signals
from ballbot.report.figures import (
    PaperFigure,
    figure_label,
    overlay_figure,
    png_bytes,
    scenario_figures,
)
from ballbot.report.html import (
    Block,
    Figure,
    Figures,
    Heading,
    MarkdownText,
    Paragraph,
    Table,
    to_html,
    to_markdown,
)
from ballbot.resultfiles import atomic_write_bytes, atomic_write_text

REPORT_HTML = "report.html"
REPORT_MD = "report.md"
REPORT_JSON = "report.json"
INTEGRATORS = ("rk45", "dop853", "lsoda", "rk4")


@dataclass(frozen=True)
class Paper:
    """A paper whose results the package reproduces.

    Attributes
    ----------
    key : str
        Name on the command line.
    title : str
        Short title for headings.
    citation : str
        Full reference.
    prefix : str
        Scenario name prefix.
    tags : tuple of str
        Scenario tags that also select the paper.
    names : tuple of str
        Words naming the paper in ``docs/validation.md`` headings and text.
    note : str
        What the report shows for this paper besides its scenarios.
    """

    key: str
    title: str
    citation: str
    prefix: str
    tags: tuple[str, ...]
    names: tuple[str, ...]
    note: str = ""


PAPERS: dict[str, Paper] = {p.key: p for p in (
    Paper("pham", "Pham et al. 2018: ball segway, double-loop control",
          "D. B. Pham, H. Kim, J. Kim, S.-G. Lee, Balancing and Transferring Control of a Ball "
          "Segway Using a Double-Loop Approach, IEEE Control Systems Magazine 38(2), 2018",
          "pham-", ("pham", "pham-2018"), ("Pham",)),
    Paper("zhou-hong", "Zhou & Hong 2012: modelling and control design for a ballbot",
          "Zhou Aiguo, Hong Jia, Modeling and Control Design for a Ballbot, Mechatronics "
          "(Jidian Yitihua), 2012",
          "zhou-", ("zhou", "zhou-hong"), ("Zhou",)),
    Paper("bonci", "Bonci 2016: a new dynamic model for a ballbot",
          "A. Bonci, New dynamic model for a Ballbot system, IEEE/ASME MESA 2016",
          "bonci-", ("bonci",), ("Bonci",),
          note="Bonci's paper reports a model and its controllability and observability, not "
               "simulations: his section is the model tables below."),
    Paper("lotfiani", "Lotfiani et al. 2013: spherical wheeled robot (CMU ballbot)",
          "A. Lotfiani, M. Keshmiri, M. Danesh, Dynamic Analysis and Control Synthesis of a "
          "Spherical Wheeled Robot (Ballbot), IEEE RSI/ISM ICRoM 2013",
          "lotfiani-", ("lotfiani",), ("Lotfiani",)),
)}
"""The four papers, by command-line key."""


# --------------------------------------------------------------------------- selection
def _scenario_header(name: str) -> dict[str, Any]:
    """The raw mapping of a built-in scenario (for its tags and source), {} if unreadable."""
    from ballbot.scenarios import resolve_scenario_path
    from ballbot.yamlfields import load_yaml_mapping

    try:
        return load_yaml_mapping(resolve_scenario_path(name))
    except (BallbotInputError, OSError):
        return {}


def _tags(header: dict[str, Any]) -> set[str]:
    raw = header.get("tags") or []
    if isinstance(raw, str):
        raw = [raw]
    return {str(t).strip().lower().removeprefix("paper:") for t in raw
            if isinstance(t, (str, int))}


def _figure_order(source: str) -> tuple[float, str]:
    m = re.search(r"\bFigs?\.\s*(\d+)", source)
    return (float(m.group(1)) if m else math.inf, source)


def paper_scenarios(paper: str) -> list[str]:
    """Built-in scenarios of a paper, in the order of the paper's figures.

    A scenario belongs to a paper if its name starts with the paper's prefix or its ``tags``
    name the paper (``pham``, ``paper:pham``, ...).
    """
    p = _paper(paper)
    from ballbot.scenarios import builtin_scenario_names

    chosen = []
    for name in builtin_scenario_names():
        header = _scenario_header(name)
        if name.startswith(p.prefix) or _tags(header) & set(p.tags):
            chosen.append((_figure_order(str(header.get("source", ""))), name))
    return [name for _, name in sorted(chosen)]


def _paper(key: str) -> Paper:
    try:
        return PAPERS[key]
    except KeyError:
        raise BallbotInputError(f"unknown paper '{key}' (use one of: {', '.join(PAPERS)}, "
                                f"or all)") from None


def resolve_papers(keys: Sequence[str] | None) -> list[str]:
    """Paper keys in the standard order; None, [] or 'all' give all four."""
    if not keys or "all" in keys:
        return list(PAPERS)
    for k in keys:
        _paper(k)
    return [k for k in PAPERS if k in keys]


# --------------------------------------------------------------------------- validation.md
def find_validation_doc(path: str | Path | None = None) -> Path | None:
    """``docs/validation.md``: the given path, else beside the source tree, else under cwd."""
    if path is not None:
        p = Path(path)
        if not p.is_file():
            raise BallbotInputError(f"validation document '{p}' does not exist")
        return p
    here = Path(__file__).resolve()
    for candidate in (here.parents[3] / "docs" / "validation.md",
                      Path.cwd() / "docs" / "validation.md"):
        if candidate.is_file():
            return candidate
    return None


@dataclass(frozen=True)
class DocSection:
    """A level-2 section of ``docs/validation.md`` and the paper it belongs to ('' common)."""

    heading: str
    text: str
    paper: str


def validation_sections(text: str) -> tuple[str, list[DocSection]]:
    """Split ``docs/validation.md`` into its preamble and level-2 sections.

    A section belongs to the paper its heading names; failing that, to the only paper its text
    names; otherwise to none (common to several papers).
    """
    parts = re.split(r"(?m)^(?=## )", text)
    preamble, sections = parts[0], []
    for part in parts[1:]:
        heading = part.splitlines()[0][3:].strip()
        owner = ""
        for key, p in PAPERS.items():
            if any(n in heading for n in p.names):
                owner = key
                break
        if not owner:
            named = [k for k, p in PAPERS.items() if any(n in part for n in p.names)]
            owner = named[0] if len(named) == 1 else ""
        sections.append(DocSection(heading, part.rstrip() + "\n", owner))
    return preamble, sections


# --------------------------------------------------------------------------- running
@dataclass
class ScenarioRun:
    """One scenario of a report.

    Attributes
    ----------
    name, paper : str
    description, source : str
    status : str
        The result's status, ``"error"`` if the scenario could not run.
    wall_s : float
        Wall time of simulation, files and figures [s].
    summary : dict
        summary.json ({} on error).
    figures : list of PaperFigure
    notes : list of str
        Changes from the scenario file (shortened, other integrator).
    error : str
        Why it could not run ('' if it ran).
    result : SimResult or None
    viewer : bool
        Whether ``<name>/viewer.html`` was written.
    """

    name: str
    paper: str
    description: str = ""
    source: str = ""
    status: str = "error"
    wall_s: float = 0.0
    summary: dict[str, Any] = field(default_factory=dict)
    figures: list[PaperFigure] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    error: str = ""
    result: Any = None
    viewer: bool = False

    @property
    def comparison(self) -> list[dict[str, Any]]:
        """The rows of :func:`ballbot.runner.paper_comparison`."""
        return list(self.summary.get("paper_comparison") or [])

    def verdicts(self) -> dict[str, int]:
        """How many numbers are reproduced, not reproduced, reported."""
        counts = {"reproduced": 0, "not reproduced": 0, "reported": 0}
        for row in self.comparison:
            verdict = row.get("verdict") or "reported"
            counts[verdict] = counts.get(verdict, 0) + 1
        return counts


@dataclass
class ReproduceReport:
    """What :func:`reproduce` wrote."""

    out_dir: Path
    papers: list[str]
    runs: list[ScenarioRun]
    wall_s: float
    interrupted: bool = False

    @property
    def html_path(self) -> Path:
        return self.out_dir / REPORT_HTML

    @property
    def md_path(self) -> Path:
        return self.out_dir / REPORT_MD

    @property
    def json_path(self) -> Path:
        return self.out_dir / REPORT_JSON

    @property
    def ok(self) -> bool:
        """Whether every scenario ran (a scenario that ran may still report a fall)."""
        return not self.interrupted and all(not r.error for r in self.runs)

    def to_dict(self) -> dict[str, Any]:
        """The content of report.json."""
        per_paper: dict[str, float] = {}
        for r in self.runs:
            per_paper[r.paper] = per_paper.get(r.paper, 0.0) + r.wall_s
        return {
            "papers": self.papers, "wall_s": self.wall_s, "interrupted": self.interrupted,
            "wall_s_per_paper": per_paper,
            "files": {"html": REPORT_HTML, "markdown": REPORT_MD},
            "scenarios": [{
                "name": r.name, "paper": r.paper, "status": r.status, "wall_s": r.wall_s,
                "verdicts": r.verdicts(), "notes": r.notes, "error": r.error,
                "paper_comparison": r.comparison, "directory": r.name,
            } for r in self.runs],
        }


def _adjust(scenario: Any, max_duration: float | None, integrator: str | None
            ) -> tuple[Any, list[str]]:
    notes = []
    if max_duration is not None and scenario.duration > max_duration:
        notes.append(f"shortened from {scenario.duration:g} s to {max_duration:g} s: numbers "
                     f"measured after {max_duration:g} s are missing and verdicts may differ")
        scenario = replace(scenario, duration=float(max_duration))
    if integrator is not None and integrator != scenario.integrator:
        extra = " (15 fixed steps per sample)" if integrator == "rk4" else ""
        notes.append(f"integrator {integrator}{extra} instead of the scenario's "
                     f"{scenario.integrator}")
        scenario = replace(scenario, integrator=integrator)
    return scenario, notes


def run_one(name: str, paper: str, out_dir: Path, *, max_duration: float | None = None,
            integrator: str | None = None, viewer: bool = True) -> ScenarioRun:
    """Run one scenario into ``out_dir/<name>`` and draw its figures.

    A scenario that cannot be loaded or run (a user error or a failing controller) becomes a
    run with ``status == "error"`` and the message in ``error``; the report shows it.
    """
    from ballbot.runner import run_and_write
    from ballbot.scenarios import load_scenario

    run = ScenarioRun(name=name, paper=paper)
    start = time.perf_counter()
    try:
        scenario = load_scenario(name)
        run.description, run.source = scenario.description, scenario.source
        scenario, run.notes = _adjust(scenario, max_duration, integrator)
        folder = out_dir / name
        run.summary, run.result = run_and_write(scenario, folder, plots=False)
        run.status = run.result.status
        run.figures = scenario_figures(run.result, paper=paper, source=scenario.source,
                                       name=name)
        (folder / "figures").mkdir(exist_ok=True)
        for fig in run.figures:
            atomic_write_bytes(folder / "figures" / f"{fig.key}.png", fig.png)
        if viewer:
            from ballbot.viewer import write_viewer

            write_viewer(run.result, scenario.robot, folder / "viewer.html",
                         title=f"{name}: {scenario.description}", max_frames=1500)
            run.viewer = True
    except Exception as exc:  # noqa: BLE001 - one failing scenario must not lose the report
        run.status = "error"
        run.error = f"{type(exc).__name__}: {exc}".splitlines()[0]
    run.wall_s = time.perf_counter() - start
    return run


def reproduce(
    out_dir: str | Path,
    papers: Sequence[str] | None = None,
    *,
    max_duration: float | None = None,
    integrator: str | None = None,
    scenarios: Sequence[str] | None = None,
    validation: str | Path | None = None,
    viewer: bool = True,
    progress: bool | None = None,
    jobs: int | None = 1,
    on_done: Callable[[ScenarioRun], None] | None = None,
) -> ReproduceReport:
    """Run the papers' built-in scenarios and write the report into ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Output folder (created).
    papers : sequence of str, optional
        Keys of :data:`PAPERS`; default (or ``"all"``) all four.
    max_duration : float, optional
        Cap on each scenario's duration [s] (for a quick look; the report says so).
    integrator : str, optional
        Integrator for every scenario instead of its own (e.g. ``"rk4"``).
    scenarios : sequence of str, optional
        Only these scenarios (of the chosen papers).
    validation : str or Path, optional
        ``docs/validation.md``; default found beside the source tree or under the working
        directory (the report says when it is not found).
    viewer : bool
        Also write each scenario's 3D viewer page.
    progress : bool, optional
        Show a tqdm bar on stderr; default only when stderr is a terminal.
    jobs : int, optional
        Scenarios run at once, in worker processes (the longest first); ``None``: one per
        CPU; 1 (default): one after another in this process.
    on_done : callable, optional
        Called with each finished :class:`ScenarioRun`.

    Returns
    -------
    ReproduceReport
    """
    if max_duration is not None and not (max_duration > 0 and math.isfinite(max_duration)):
        raise BallbotInputError(f"max_duration must be a positive number of seconds, got "
                                f"{max_duration!r}")
    if integrator is not None and integrator not in INTEGRATORS:
        raise BallbotInputError(f"unknown integrator '{integrator}' (use one of: "
                                f"{', '.join(INTEGRATORS)})")
    keys = resolve_papers(papers)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plan: list[tuple[str, str]] = []
    for key in keys:  # a scenario tagged with two papers runs once, under the first
        plan += [(key, n) for n in paper_scenarios(key) if n not in {m for _, m in plan}]
    if scenarios:
        unknown = set(scenarios) - {n for _, n in plan}
        if unknown:
            raise BallbotInputError(
                f"scenario(s) {', '.join(sorted(unknown))} are not built-in scenarios of "
                f"{', '.join(keys)} (those are: {', '.join(n for _, n in plan) or 'none'})")
        plan = [(k, n) for k, n in plan if n in scenarios]
    doc = find_validation_doc(validation)
    doc_text = doc.read_text(encoding="utf-8") if doc is not None else None
    settings: dict[str, Any] = {"max_duration": max_duration, "integrator": integrator}
    report = ReproduceReport(out_dir=out, papers=keys, runs=[], wall_s=0.0)
    overlays: dict[tuple[str, str], PaperFigure] = {}
    jobs = _job_count(jobs, len(plan))
    settings["jobs"] = jobs
    done: dict[int, ScenarioRun] = {}
    start = time.perf_counter()
    bar = _progress_bar(len(plan), progress)

    labels = [(key, figure_label(str(_scenario_header(name).get("source", ""))))
              for key, name in plan]

    def finished(i: int, run: ScenarioRun) -> None:
        if not labels[i][1] or labels.count(labels[i]) < 2:
            run.result = None  # only the runs of a shared paper figure are overlaid
        done[i] = run
        report.runs = [done[j] for j in sorted(done)]
        report.wall_s = time.perf_counter() - start
        _write_report(report, doc_text, settings, overlays, len(plan))
        if bar is not None:
            bar.set_postfix_str(run.name)
            bar.update(1)
        if on_done is not None:
            on_done(run)

    kwargs = {"max_duration": max_duration, "integrator": integrator, "viewer": viewer}
    try:
        _write_report(report, doc_text, settings, overlays, len(plan))
        if jobs <= 1:
            for i, (key, name) in enumerate(plan):
                if bar is not None:
                    bar.set_postfix_str(name)
                finished(i, run_one(name, key, out, **kwargs))
        else:
            _run_parallel(plan, out, kwargs, jobs, finished)
    except KeyboardInterrupt:
        report.interrupted = True
        report.wall_s = time.perf_counter() - start
        _write_report(report, doc_text, settings, overlays, len(plan))
        raise
    finally:
        if bar is not None:
            bar.close()
    report.wall_s = time.perf_counter() - start
    _write_report(report, doc_text, settings, overlays, len(plan))
    return report


def _job_count(jobs: int | None, n: int) -> int:
    import os

    if jobs is None:
        jobs = os.cpu_count() or 1
    if isinstance(jobs, bool) or int(jobs) != jobs or jobs < 1:
        raise BallbotInputError(f"jobs must be a whole number >= 1, got {jobs!r}")
    return max(1, min(int(jobs), n))


def _cost(name: str) -> float:
    """Rough cost of a scenario, for scheduling the long ones first: its number of samples."""
    header = _scenario_header(name)
    try:
        samples = float(header.get("duration", 1.0)) / float(header.get("sample_time", 0.015))
    except (TypeError, ValueError, ZeroDivisionError):
        return 0.0
    return samples * (3.0 if header.get("model") == "3d" else 1.0)


def _run_parallel(plan: list[tuple[str, str]], out: Path, kwargs: dict[str, Any], jobs: int,
                  finished: Callable[[int, ScenarioRun], None]) -> None:
    """Run the plan on ``jobs`` worker processes, the costliest scenarios first."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    order = sorted(range(len(plan)), key=lambda i: -_cost(plan[i][1]))
    # "spawn": no fork of a process that may hold threads (tqdm's monitor) or open figures.
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"))
    try:
        futures = {pool.submit(run_one, plan[i][1], plan[i][0], out, **kwargs): i
                   for i in order}
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                run = fut.result()
            except BrokenProcessPool as exc:  # a worker died (killed, out of memory)
                run = ScenarioRun(name=plan[i][1], paper=plan[i][0],
                                  error=f"worker process died: {exc}")
            finished(i, run)
    except BaseException:
        # Interrupted: drop what has not started and stop what runs (a worker does not get
        # the SIGINT when only this process was signalled), so that exiting does not wait.
        workers = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in workers:
            if proc.is_alive():
                proc.terminate()
        for proc in workers:
            proc.join(timeout=5)
        raise
    pool.shutdown(wait=True)


def _progress_bar(total: int, progress: bool | None) -> Any:
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # tqdm is optional: no bar
        return None
    return tqdm(total=total, file=sys.stderr, unit="scenario", desc="reproduce")


# --------------------------------------------------------------------------- the document
def _fmt(value: Any) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "n/a"
        return f"{value:.4g}"
    return str(value)


def _comparison_table(rows: list[dict[str, Any]]) -> Table:
    body = []
    for r in rows:
        paper = "-" if r.get("paper") is None else f"{r['paper']:g}"
        metric = f"`{r['metric']}`" if r.get("metric") else "-"
        body.append((str(r.get("quantity", "")), paper, _fmt(r.get("ours")),
                     str(r.get("unit", "") or "-"), metric, str(r.get("verdict", "")),
                     str(r.get("note", "") or "-")))
    # the metric column says which of our numbers "ours" is (true or measured, peak or final)
    return Table(("quantity", "paper", "ours", "unit", "our metric", "verdict", "explanation"),
                 tuple(body), verdict_column=5)


def _key_metrics(summary: dict[str, Any]) -> str:
    m = summary.get("metrics", {})
    parts = []
    # Each label says which number it is: the true position's error and the odometry's
    # (what a robot logs, and what the papers' experiments report) differ.
    for key, label in (("peak_tilt_deg", "peak tilt"), ("settling_time_tilt_s",
                                                          "tilt 2 % settling"),
                       ("final_position_error_m", "final position error (true position)"),
                       ("final_position_error_measured_m",
                        "final position error (encoder odometry)"),
                       ("peak_tracking_error_m", "peak tracking error"),
                       ("max_motor_torque_Nm", "max motor torque"),
                       ("saturation_fraction", "time at the torque limit")):
        entry = m.get(key)
        if entry and entry.get("value") is not None:
            value, unit = entry["value"], entry.get("unit", "")
            if unit == "-":  # a fraction: shown in percent
                value, unit = 100.0 * value, "%"
            parts.append(f"{label} {_fmt(value)} {unit}".rstrip())
    return "; ".join(parts)


def _overlay(runs: list[ScenarioRun], key: str, label: str,
             cache: dict[tuple[str, str], PaperFigure], out: Path) -> PaperFigure:
    names = tuple(r.name for r in runs)
    cache_key = (key, label + "|" + ",".join(names))
    if cache_key not in cache:
        results = [r.result for r in runs]
        signals = overlay_signals(results)
        fig = overlay_figure(results, [r.name for r in runs], signals,
                             title=f"{PAPERS[key].title.split(':')[0]} {label}: "
                                   + (" vs ".join(names) if len(names) <= 2
                                      else f"{len(names)} runs"))
        stem = f"{key}-{re.sub(r'[^A-Za-z0-9]+', '', label).lower()}"
        png = png_bytes(fig)
        (out / "figures").mkdir(exist_ok=True)
        atomic_write_bytes(out / "figures" / f"{stem}.png", png)
        caption = (f"{label}: " + " and ".join(names) + " overlaid, "
                   + ", ".join(f"{s} [{'deg' if s in ('phi', 'theta') else 'm'}]"
                               for s in signals) + " against time [s]")
        cache[cache_key] = PaperFigure(stem, caption, png)
    return cache[cache_key]


def _scenario_blocks(run: ScenarioRun) -> list[Block]:
    blocks: list[Block] = [Heading(f"{run.name}", 3, anchor=run.name)]
    if run.description or run.source:
        text = run.description.strip()
        if text and not text.endswith("."):
            text += "."
        if run.source:
            text += f" Source: {run.source.rstrip('.')}."
        blocks.append(Paragraph(text.strip(), "meta"))
    for note in run.notes:
        blocks.append(Paragraph(f"Changed for this report: {note}.", "note"))
    if run.error:
        blocks.append(Paragraph(f"Could not run: `{run.error}`", "error"))
        return blocks
    s = run.summary
    status = f"**{s.get('status')}** at t = {_fmt(s.get('t_end_s'))} s ({s.get('reason', '')})"
    links = (f"[timeseries.csv]({run.name}/timeseries.csv), "
             f"[summary.json]({run.name}/summary.json)")
    if run.viewer:
        links += f", [3D viewer]({run.name}/viewer.html)"
    blocks.append(Paragraph(
        f"{s.get('robot')} on the {s.get('model')} plant, controller {s.get('controller')}, "
        f"sample time {_fmt(s.get('sample_time_s'))} s, integrator "
        f"{s.get('settings', {}).get('integrator')}. Status {status}. "
        f"{_key_metrics(s)}. Ran in {run.wall_s:.1f} s. Files: {links}.", "meta"))
    if run.figures:
        blocks.append(Figures(tuple(Figure(f.png, f.caption, f"{run.name}/figures/{f.key}.png")
                                    for f in run.figures)))
    if run.comparison:
        blocks.append(Paragraph("**The paper's numbers beside ours**"))
        blocks.append(_comparison_table(run.comparison))
    else:
        blocks.append(Paragraph("The scenario file lists no number of the paper to compare."))
    return blocks


_DOC_NOTE = ("From `docs/validation.md`, written by hand from full runs; the numbers of this "
             "run are the ones in the scenario tables above, with the verdicts the scenario "
             "files define.")


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("ballbot")
    except PackageNotFoundError:  # pragma: no cover - running from an uninstalled tree
        return "(unknown version)"


def build_blocks(report: ReproduceReport, doc_text: str | None, settings: dict[str, Any],
                 overlays: dict[tuple[str, str], PaperFigure], planned: int) -> list[Block]:
    """The report as blocks (see :mod:`ballbot.report.html`)."""
    version = _version()
    done = len(report.runs)
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    blocks: list[Block] = [Heading("ballbot: the papers' results reproduced", 1)]
    state = ("complete" if done == planned and not report.interrupted
             else f"**partial: {done} of {planned} scenarios done"
                  + (" (interrupted)" if report.interrupted else " (still running)") + "**")
    jobs = settings.get("jobs", 1)
    own = sum(r.wall_s for r in report.runs)
    blocks.append(Paragraph(
        f"Generated by ballbot {version} on {stamp} ({state}); {done} scenarios in "
        f"{report.wall_s:.1f} s of wall time with {jobs} worker process"
        f"{'es' if jobs != 1 else ''} (the scenarios' own times add up to {own:.1f} s). "
        "Papers: "
        + ", ".join(PAPERS[k].title for k in report.papers) + ". Every figure is drawn from "
        "the result files beside this report; every number of a paper is set beside ours "
        "with its verdict: *reproduced* / *not reproduced* where the scenario file gives a "
        "tolerance, *reported* where the paper's claim is qualitative or a bound (ours shown, "
        "no verdict claimed)."))
    changed = [f"every scenario capped at {settings['max_duration']:g} s"
               if settings.get("max_duration") else "",
               f"integrator {settings['integrator']} for every scenario"
               if settings.get("integrator") else ""]
    changed = [c for c in changed if c]
    if changed:
        blocks.append(Paragraph("Changed from the scenario files for this report: "
                                + "; ".join(changed) + ". Numbers may differ from a full run.",
                                "note"))
    rows = []
    for r in report.runs:
        v = r.verdicts()
        rows.append((f"[{r.name}](#{r.name})", r.paper, figure_label(r.source) or "-",
                     r.status if not r.error else "error",
                     str(v["reproduced"]), str(v["not reproduced"]), str(v["reported"]),
                     f"{r.wall_s:.1f}"))
    if rows:
        blocks.append(Table(("scenario", "paper", "figure", "status", "reproduced",
                             "not reproduced", "reported", "wall time [s]"), tuple(rows),
                            verdict_column=None))
    preamble, sections = validation_sections(doc_text) if doc_text else ("", [])
    for key in report.papers:
        p = PAPERS[key]
        runs = [r for r in report.runs if r.paper == key]
        total = sum(r.wall_s for r in runs)
        blocks.append(Heading(p.title, 2, anchor=f"paper-{key}"))
        blocks.append(Paragraph(f"{p.citation}. Scenarios run: {len(runs)}, "
                                f"{total:.1f} s.", "meta"))
        if p.note:
            blocks.append(Paragraph(p.note))
        for r in runs:
            blocks.extend(_scenario_blocks(r))
        groups: dict[str, list[ScenarioRun]] = {}
        for r in runs:
            label = figure_label(r.source)
            if label and r.result is not None:
                groups.setdefault(label, []).append(r)
        for label, members in groups.items():
            if len(members) >= 2:
                fig = _overlay(members, key, label, overlays, report.out_dir)
                blocks.append(Heading(f"{label}: the runs of one figure together", 3))
                blocks.append(Figures((Figure(fig.png, fig.caption,
                                              f"figures/{fig.key}.png"),)))
        own = [s for s in sections if s.paper == key]
        if own:
            blocks.append(Heading(f"Model tables: {p.title.split(':')[0]}", 3))
            blocks.append(Paragraph(_DOC_NOTE, "meta"))
            for s in own:
                blocks.append(MarkdownText(s.text, shift=2))
    if doc_text is None:
        blocks.append(Heading("Model tables", 2))
        blocks.append(Paragraph("`docs/validation.md` was not found (it is in the source "
                                "repository, not in an installed package): run from a "
                                "checkout or pass its path.", "note"))
    else:
        common = [s for s in sections if not s.paper]
        if common:
            blocks.append(Heading("Model tables common to several papers", 2,
                                  anchor="model-tables"))
            intro = re.sub(r"(?m)^# .*$", "", preamble).strip()
            if intro:
                blocks.append(MarkdownText(intro, shift=1))
            for s in common:
                blocks.append(MarkdownText(s.text, shift=1))
    return blocks


def _write_report(report: ReproduceReport, doc_text: str | None, settings: dict[str, Any],
                  overlays: dict[tuple[str, str], PaperFigure], planned: int) -> None:
    blocks = build_blocks(report, doc_text, settings, overlays, planned)
    title = "ballbot reproduce: " + ", ".join(report.papers)
    atomic_write_text(report.html_path, to_html(blocks, title))
    atomic_write_text(report.md_path, to_markdown(blocks))
    data = report.to_dict()
    data["planned"] = planned
    data["settings"] = settings
    atomic_write_text(report.json_path, json.dumps(data, indent=2, default=str,
                                                   allow_nan=False) + "\n")
