"""Plots of simulation results, written as PNG files.

Uses matplotlib's object-oriented API with the Agg renderer directly (``Figure`` without
``pyplot``): no display is needed, no global backend is changed and nothing is left open.
Results are SI; angles are converted to degrees for display only, and every axis says its unit.
Files are written atomically (see :func:`ballbot.resultfiles.atomic_write_bytes`).
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ballbot.resultfiles import atomic_write_bytes
from ballbot.simulation.result import COMMAND_SUFFIX, SimResult

_DPI = 120
_WIDTH = 7.0  # in
_HEIGHT = 4.5  # in
_MARGIN_LEFT, _MARGIN_RIGHT, _MARGIN_BOTTOM, _ROW_GAP = 0.85, 0.2, 0.55, 0.2  # in
# Smallest y ranges shown, so that signals at round-off level (1e-13) do not look like motion.
_ANGLE_SPAN_DEG = 0.2
_POSITION_SPAN_M = 2e-3
_TORQUE_SPAN_NM = 2e-3
# a run that moves the ball less than this gets no position panels in an overlay
_MOVED_M = 0.02


def _display(values: np.ndarray, unit: str) -> tuple[np.ndarray, str]:
    """Values and unit for display: radians become degrees."""
    if unit == "rad":
        return np.degrees(values), "deg"
    if unit == "rad/s":
        return np.degrees(values), "deg/s"
    return values, unit


def min_span(ax: Axes, span: float) -> None:
    """Widen the y range to at least ``span``, so round-off noise does not fill the axes."""
    lo, hi = ax.get_ylim()
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 0.5 * span, mid + 0.5 * span)


def _new_figure(nrows: int = 1, sharex: bool = True) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(_WIDTH, _HEIGHT if nrows == 1 else 2.6 * nrows))
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, 1, sharex=sharex, squeeze=False)[:, 0]
    return fig, list(axes)


def _fit_margins(fig: Figure) -> None:
    """Fixed margins in inches, the top one sized for the title's lines.

    The figures here have one column of axes and labels of a known size, so fixed margins hold
    them; a layout engine ("constrained") measures every text instead and doubled the time of a
    plot.
    """
    width, height = fig.get_size_inches()
    title = fig.axes[0].get_title()
    lines = title.count("\n") + 1 if title else 0
    top = 0.15 + 0.17 * lines
    fig.subplots_adjust(left=_MARGIN_LEFT / width, right=1.0 - _MARGIN_RIGHT / width,
                        bottom=_MARGIN_BOTTOM / height, top=1.0 - top / height,
                        hspace=_ROW_GAP / (height / len(fig.axes)))


def _save(fig: Figure, path: str | Path) -> Path:
    _fit_margins(fig)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI)
    return atomic_write_bytes(path, buf.getvalue())


def warm_up_figure() -> Figure:
    """A small figure with the kinds of artists the plots here draw (lines, labels, a title, a
    legend, a grid), for a process to draw once before the real plots (:mod:`ballbot.plotjob`)."""
    fig, (ax,) = _new_figure()
    t = np.linspace(0.0, 1.0, 50)
    ax.plot(t, np.sin(t), label="phi [deg]")
    ax.step(t, np.cos(t), where="post", linestyle=":", label="tau_1 [N m]")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("angle [deg]")
    ax.set_title("robot | model | controller\nstatus", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    _fit_margins(fig)
    return fig


def _title(result: SimResult, scenario: str | None) -> str:
    title = f"{result.robot_name} | {result.plant_name} | {result.controller_name}"
    if scenario:
        title = f"{scenario}: {title}"
    if not result.ok:
        title += f"\n{result.status} at t = {result.t_end:.3g} s"
    return title


def disturbance_intervals(result: SimResult) -> list[tuple[float, float]]:
    """``(start, end)`` of each disturbance the run applied [s], sorted, duplicates once."""
    spans = set()
    for d in result.disturbances:
        start, duration = d.get("start_s"), d.get("duration_s")
        if isinstance(start, (int, float)) and not isinstance(start, bool):
            width = float(duration) if isinstance(duration, (int, float)) else 0.0
            spans.add((float(start), float(start) + max(width, 0.0)))
    return sorted(spans)


def mark_disturbances(ax: Axes, result: SimResult) -> None:
    """Shade each disturbance's interval on a time axis, with a line at its start.

    A kick of 50 ms is two pixels wide on a 20 s axis: the line at the start keeps it visible.
    One legend entry, ``disturbance``, for all of them.
    """
    span = float(result.time[-1] - result.time[0]) or 1.0
    for j, (start, end) in enumerate(disturbance_intervals(result)):
        ax.axvspan(start, max(end, start + 2e-3 * span), color="tab:purple", alpha=0.2, lw=0,
                   label="disturbance" if j == 0 else None)
        ax.axvline(start, color="tab:purple", linewidth=0.8, alpha=0.7)


def draw_reference_path(ax: Axes, reference: np.ndarray) -> None:
    """The reference path on an x-y axes; a reference that holds one point is a marker.

    A dashed line through one point draws nothing, and its legend entry would point at
    nothing on the axes.
    """
    if np.all(reference == reference[0]):
        ax.plot(reference[0, 0], reference[0, 1], marker="+", markersize=12,
                markeredgewidth=1.5, linestyle="none", color="tab:orange",
                label="reference (held point)")
    else:
        ax.plot(reference[:, 0], reference[:, 1], linestyle="--", color="tab:orange",
                label="reference")


def _mark_end(ax: Axes, result: SimResult) -> None:
    """A vertical line where a run stopped early."""
    if not result.ok:
        ax.axvline(result.t_end, color="tab:red", linestyle=":", linewidth=1.0,
                   label=f"{result.status}")


def _finish_time_plot(ax: Axes, result: SimResult, span: float, ylabel: str,
                      title: str | None = None, *, xlabel: bool = True) -> None:
    """What every axes against time has: disturbances, the early end, a y range of at least
    ``span``, labels (``xlabel=False``: an upper panel of shared x), grid and legend."""
    mark_disturbances(ax, result)
    _mark_end(ax, result)
    min_span(ax, span)
    if xlabel:
        ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    if title is not None:
        ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)


def tilt_figure(result: SimResult, *, scenario: str | None = None) -> Figure:
    """Body angles phi and theta and the tilt, in degrees, against time.

    ``scenario`` (the scenario's name) leads the title; disturbances are shaded.
    """
    fig, (ax,) = _new_figure()
    t = result.time
    for name in ("phi", "theta"):
        values, unit = _display(result.state(name), result.unit(name))
        ax.plot(t, values, label=f"{name} [{unit}]")
    ax.plot(t, np.degrees(result.tilt()), color="0.5", linestyle="--", linewidth=1.0,
            label="tilt [deg]")
    fall = result.settings.get("fall_tilt_rad")
    if fall is not None and not result.ok and result.status == "fell":
        ax.axhline(math.degrees(fall), color="tab:red", linewidth=0.8, linestyle="-.",
                   label="fall limit [deg]")
    _finish_time_plot(ax, result, _ANGLE_SPAN_DEG, "angle [deg]", _title(result, scenario))
    return fig


def position_figure(result: SimResult, *, scenario: str | None = None) -> Figure:
    """Ball position x and y with their references against time [m]."""
    fig, axes = _new_figure(2)
    t = result.time
    for ax, name in zip(axes, ("x", "y"), strict=True):
        ax.plot(t, result.state(name), label=f"{name} [m]")
        ax.plot(t, result.reference(f"{name}_ref"), linestyle="--", drawstyle="steps-post",
                label=f"{name}_ref [m]")
        _finish_time_plot(ax, result, _POSITION_SPAN_M, f"{name} [m]", xlabel=ax is axes[-1])
    axes[0].set_title(_title(result, scenario), fontsize=9)
    return fig


def path_figure(result: SimResult, *, scenario: str | None = None) -> Figure:
    """Ball path in the x-y plane with the reference path, equal axes [m]."""
    fig, (ax,) = _new_figure()
    p, r = result.position(), result.reference_position()
    draw_reference_path(ax, r)
    ax.plot(p[:, 0], p[:, 1], color="tab:blue", label="ball")
    ax.plot(p[0, 0], p[0, 1], "o", color="tab:blue", label="start")
    ax.plot(p[-1, 0], p[-1, 1], "x", color="tab:red", label=f"end ({result.status})")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(_title(result, scenario), fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def torques_figure(result: SimResult, *, scenario: str | None = None) -> Figure:
    """Applied actuator torques against time [N m], with the commands where they differ."""
    fig, (ax,) = _new_figure()
    t = result.time
    for i, (name, unit) in enumerate(zip(result.input_names, result.input_units, strict=True)):
        (line,) = ax.step(t, result.inputs[:, i], where="post", label=f"{name} [{unit}]")
        cmd = result.commanded_inputs[:, i]
        if np.any(cmd != result.inputs[:, i]):
            ax.step(t, cmd, where="post", linestyle=":", color=line.get_color(),
                    label=f"{name}{COMMAND_SUFFIX} [{unit}]")
    limit = result.settings.get("torque_limit_Nm")
    if limit is not None:
        finite = sorted({abs(v) for v in np.atleast_1d(limit) if math.isfinite(v)})
        for j, lim in enumerate(finite):
            kw = {"label": "limit [N m]"} if j == 0 else {}
            ax.axhline(lim, color="0.4", linewidth=0.8, linestyle="-.", **kw)
            ax.axhline(-lim, color="0.4", linewidth=0.8, linestyle="-.")
    _finish_time_plot(ax, result, _TORQUE_SPAN_NM, "torque [N m]", _title(result, scenario))
    return fig


def yaw_figure(result: SimResult, *, scenario: str | None = None) -> Figure:
    """Yaw angle psi and its reference psi_ref against time, in degrees."""
    fig, (ax,) = _new_figure()
    t = result.time
    values, unit = _display(result.state("psi"), result.unit("psi"))
    ax.plot(t, values, label=f"psi [{unit}]")
    ref, ref_unit = _display(result.reference("psi_ref"), result.unit("psi_ref"))
    ax.plot(t, ref, linestyle="--", drawstyle="steps-post", color="tab:orange",
            label=f"psi_ref [{ref_unit}]")
    _finish_time_plot(ax, result, _ANGLE_SPAN_DEG, "yaw [deg]", _title(result, scenario))
    return fig


_ESTIMATE_PANELS = (("tilt", ("phi", "theta"), _ANGLE_SPAN_DEG),
                    ("rates", ("phi_dot", "theta_dot", "psi_dot"), _ANGLE_SPAN_DEG),
                    ("ball velocity", ("x_dot", "y_dot"), _POSITION_SPAN_M),
                    ("ball position", ("x", "y"), _POSITION_SPAN_M))


def has_estimate(result: SimResult) -> bool:
    """Whether a run had an estimator (raw sensors): its ``<state>_est_err`` signals exist."""
    return "phi_est_err" in result.signals


def estimate_figure(result: SimResult, *, scenario: str | None = None) -> Figure:
    """The estimator's estimate (dashed, ``<state>_meas``) against the truth (solid): tilt,
    rates, ball velocity and position against time, angles in degrees."""
    if not has_estimate(result):
        raise ValueError("the run has no estimator (no <state>_est_err signals): no estimate "
                         "plot")
    fig, axes = _new_figure(len(_ESTIMATE_PANELS))
    t = result.time
    for ax, (what, names, span) in zip(axes, _ESTIMATE_PANELS, strict=True):
        unit = ""
        for name in names:
            truth, unit = _display(result.state(name), result.unit(name))
            est, _ = _display(result.signals[f"{name}_meas"], result.unit(name))
            (line,) = ax.plot(t, truth, label=f"{name} [{unit}]")
            ax.plot(t, est, linestyle="--", color=line.get_color(),
                    label=f"{name} estimate [{unit}]")
        _finish_time_plot(ax, result, span, f"{what} [{unit}]", xlabel=ax is axes[-1])
    axes[0].set_title(_title(result, scenario) + "\nestimate (dashed) against truth",
                      fontsize=9)
    return fig


FIGURES = {"tilt": tilt_figure, "position": position_figure, "path": path_figure,
           "torques": torques_figure, "yaw": yaw_figure}
"""The figure of each plot of :func:`plot_result`, by name."""

PLOT_NAMES: tuple[str, ...] = tuple(FIGURES)
"""The plots of every run, each written as ``<name>.png``."""

ESTIMATE_PLOT = "estimate"
"""The plot added for a run with an estimator (:func:`estimate_figure`)."""

FIGURES[ESTIMATE_PLOT] = estimate_figure


def result_plot_names(result: SimResult) -> tuple[str, ...]:
    """The plots :func:`plot_result` writes by default: :data:`PLOT_NAMES`, and
    :data:`ESTIMATE_PLOT` for a run with an estimator."""
    return PLOT_NAMES + ((ESTIMATE_PLOT,) if has_estimate(result) else ())


def plot_tilt(result: SimResult, path: str | Path, *, scenario: str | None = None) -> Path:
    """Write :func:`tilt_figure` as a PNG; returns the path written."""
    return _save(tilt_figure(result, scenario=scenario), path)


def plot_position(result: SimResult, path: str | Path, *, scenario: str | None = None) -> Path:
    """Write :func:`position_figure` as a PNG; returns the path written."""
    return _save(position_figure(result, scenario=scenario), path)


def plot_path(result: SimResult, path: str | Path, *, scenario: str | None = None) -> Path:
    """Write :func:`path_figure` as a PNG; returns the path written."""
    return _save(path_figure(result, scenario=scenario), path)


def plot_torques(result: SimResult, path: str | Path, *, scenario: str | None = None) -> Path:
    """Write :func:`torques_figure` as a PNG; returns the path written."""
    return _save(torques_figure(result, scenario=scenario), path)


def plot_yaw(result: SimResult, path: str | Path, *, scenario: str | None = None) -> Path:
    """Write :func:`yaw_figure` as a PNG; returns the path written."""
    return _save(yaw_figure(result, scenario=scenario), path)


def replay_commands_figure(result: SimResult, *, scenario: str | None = None) -> Figure:
    """A replay's torques (dashed) against the logged ones (solid) per motor, and their
    difference [N m] (``ballbot replay``: signals ``<input>_recorded``, ``<input>_difference``)."""
    n = len(result.input_names)
    fig, axes = _new_figure(n + 1)
    t = result.time
    for i, (ax, name) in enumerate(zip(axes, result.input_names, strict=False)):
        rec = result.signals[f"{name}_recorded"]
        ax.step(t, rec, where="post", label=f"{name} logged [N m]")
        ax.step(t, result.inputs[:, i], where="post", linestyle="--", color="k", linewidth=0.8,
                label=f"{name} replayed [N m]")
        _finish_time_plot(ax, result, _TORQUE_SPAN_NM, f"{name} [N m]", xlabel=False)
    for name in result.input_names:
        axes[-1].step(t, result.signals[f"{name}_difference"], where="post",
                      label=f"{name} replayed - logged")
    _finish_time_plot(axes[-1], result, 1e-12, "difference [N m]")
    axes[0].set_title(_title(result, scenario) + "\nreplayed (dashed) against logged torques",
                      fontsize=9)
    return fig


def plot_replay_commands(result: SimResult, path: str | Path, *,
                         scenario: str | None = None) -> Path:
    """Write :func:`replay_commands_figure` as a PNG; returns the path written."""
    return _save(replay_commands_figure(result, scenario=scenario), path)


def result_figure(name: str, result: SimResult, *, scenario: str | None = None) -> Figure:
    """The figure of one of :data:`PLOT_NAMES` or :data:`ESTIMATE_PLOT` (what
    :func:`plot_result` saves as PNG)."""
    if name not in FIGURES:
        raise ValueError(f"unknown plots {[name]} (plots: {', '.join(FIGURES)})")
    return FIGURES[name](result, scenario=scenario)


def plot_result(result: SimResult, out_dir: str | Path,
                names: Sequence[str] | None = None, *,
                scenario: str | None = None) -> dict[str, Path]:
    """Write ``tilt.png``, ``position.png``, ``path.png``, ``torques.png`` and ``yaw.png``, and
    for a run with an estimator ``estimate.png``.

    Parameters
    ----------
    result : SimResult
    out_dir : str or Path
    names : sequence of str, optional
        Which of :data:`PLOT_NAMES` (and :data:`ESTIMATE_PLOT`) to write (default:
        :func:`result_plot_names`).
    scenario : str, optional
        The scenario's name, at the head of every title.

    Returns
    -------
    dict of str to Path
        ``{"tilt": ..., "position": ..., ...}``, the ones written.
    """
    names = result_plot_names(result) if names is None else names
    unknown = [n for n in names if n not in FIGURES]
    if unknown:
        raise ValueError(f"unknown plots {unknown} (plots: {', '.join(FIGURES)})")
    out = Path(out_dir)
    return {name: _save(FIGURES[name](result, scenario=scenario), out / f"{name}.png")
            for name in names}


def _check_labels(results: Sequence[SimResult], labels: Sequence[str]) -> None:
    if len(results) != len(labels):
        raise ValueError(f"got {len(results)} results but {len(labels)} labels")
    if not results:
        raise ValueError("nothing to plot: no results")


def overlay_signal(
    results: Sequence[SimResult], labels: Sequence[str], path: str | Path, name: str, *,
    title: str | None = None,
) -> Path:
    """One signal (any name of :meth:`SimResult.signal`) of several runs on one axes.

    Angles are shown in degrees. ``title`` defaults to the signal and the labels.
    """
    _check_labels(results, labels)
    fig, (ax,) = _new_figure()
    unit = ""
    for result, label in zip(results, labels, strict=True):
        values, unit = _display(result.signal(name), result.unit(name))
        ax.plot(result.time, values, label=label)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{name} [{unit or '-'}]")
    ax.set_title(f"{name}: " + " vs ".join(labels) if title is None else title, fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def overlay_tilt(results: Sequence[SimResult], labels: Sequence[str], path: str | Path, *,
                 title: str | None = None) -> Path:
    """phi and theta of several runs (e.g. step against ramp reference), in degrees.

    Parameters
    ----------
    results : sequence of SimResult
        The runs.
    labels : sequence of str
        One legend entry per run.
    path : str or Path
        PNG to write.
    title : str, optional
        Title; default: the labels joined by "vs", with the first run's robot, plant and
        controller.
    """
    _check_labels(results, labels)
    return _save(overlay_tilt_figure(results, labels, title=title), path)


def overlay_tilt_figure(results: Sequence[SimResult], labels: Sequence[str], *,
                        title: str | None = None) -> Figure:
    """The figure :func:`overlay_tilt` saves."""
    return overlay_figure(results, labels, ("phi", "theta"), title=title)


def overlay_signals(results: Sequence[SimResult]) -> tuple[str, ...]:
    """Roll and pitch, and x and y where a run moves the ball by more than 2 cm: the signals
    an overlay of ``results`` shows."""
    moved = any(float(np.ptp(r.position(), axis=0).max()) > _MOVED_M for r in results)
    return ("phi", "theta", "x", "y") if moved else ("phi", "theta")


def draw_overlay(ax: Axes, results: Sequence[SimResult], labels: Sequence[str],
                 name: str) -> str:
    """Signal ``name`` of several runs on one axes (angles in degrees, one line style per run,
    a cross where a run stopped early); returns the unit shown."""
    unit = ""
    for j, (result, label) in enumerate(zip(results, labels, strict=True)):
        values, unit = _display(result.signal(name), result.unit(name))
        line = ax.plot(result.time, values, label=label,
                       linestyle=("-", "--", ":", "-.")[j % 4])[0]
        if not result.ok:
            ax.plot(result.time[-1], values[-1], "x", color=line.get_color())
    min_span(ax, _ANGLE_SPAN_DEG if unit.startswith("deg") else _POSITION_SPAN_M)
    return unit


def overlay_figure(results: Sequence[SimResult], labels: Sequence[str],
                   names: Sequence[str], *, title: str | None = None) -> Figure:
    """Signals of several runs, one panel per signal (:func:`draw_overlay`).

    ``title`` defaults to the labels joined by "vs", with the first run's robot, plant and
    controller.
    """
    _check_labels(results, labels)
    fig, axes = _new_figure(len(names))
    for ax, name in zip(axes, names, strict=True):
        unit = draw_overlay(ax, results, labels, name)
        ax.set_ylabel(f"{name} [{unit or '-'}]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    if title is None:
        first = results[0]
        title = (" vs ".join(labels) + f"\n{first.robot_name} | {first.plant_name} | "
                 f"{first.controller_name}")
    axes[0].set_title(title, fontsize=9)
    axes[-1].set_xlabel("time [s]")
    return fig


def overlay_runs(results: Sequence[SimResult], labels: Sequence[str], path: str | Path, *,
                 title: str | None = None) -> Path:
    """Roll and pitch [deg] of several runs, and the ball's position [m] where a run moves it.

    What ``ballbot compare`` draws (``comparison.png``).
    """
    _check_labels(results, labels)
    return _save(overlay_figure(results, labels, overlay_signals(results), title=title), path)
