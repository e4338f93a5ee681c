"""Paper-style figures of results, as PNG bytes (matplotlib without pyplot, Agg canvas).

Each function draws the signals a paper's figure shows, with its axes and units: angles in
degrees against time in seconds, positions in metres, the ball's path on the floor with equal
axes. Results stay SI; only the display converts radians to degrees.
:func:`scenario_figures` picks the figures of one scenario from what it does (see its
docstring); :func:`overlay_figure` sets runs side by side (Pham Fig. 10: step vs ramp).
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ballbot.plotting import draw_overlay, draw_reference_path, mark_disturbances, min_span
from ballbot.simulation.result import SimResult

DPI = 100
WIDTH = 6.4  # in
_ANGLE_SPAN_DEG = 0.2
_POSITION_SPAN_M = 2e-3
_TORQUE_SPAN_NM = 2e-3
_LABELS = {"phi": "roll phi", "theta": "pitch theta", "psi": "yaw psi"}
_ESTIMATE_SUFFIXES = ("_meas", "_measured", "_est", "_hat", "_filtered")


@dataclass(frozen=True)
class PaperFigure:
    """A figure of a report: a file stem, a caption and the PNG."""

    key: str
    caption: str
    png: bytes


def _figure(nrows: int = 1, height: float | None = None) -> tuple[Figure, list[Axes]]:
    h = height if height is not None else (3.6 if nrows == 1 else 1.9 * nrows + 0.6)
    fig = Figure(figsize=(WIDTH, h), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, list(axes)


def png_bytes(fig: Figure) -> bytes:
    """The PNG of a figure."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()


def _finish(ax: Axes, ylabel: str, legend: bool = True) -> None:
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="best")


def _mark_end(ax: Axes, result: SimResult) -> None:
    if not result.ok:
        ax.axvline(result.t_end, color="tab:red", linestyle=":", linewidth=1.0,
                   label=result.status)


def angles_figure(result: SimResult, names: Sequence[str] = ("phi", "theta"),
                  title: str = "") -> Figure:
    """Body angles [deg] against time [s], one panel each (Pham Fig. 8-9, Lotfiani)."""
    fig, axes = _figure(len(names))
    t = result.time
    for ax, name in zip(axes, names, strict=True):
        ax.plot(t, np.degrees(result.state(name)), label=_LABELS.get(name, name))
        ref = f"{name}_ref"
        if name == "psi":
            ax.plot(t, np.degrees(result.reference("psi_ref")), "--", color="tab:orange",
                    label="psi_ref")
        elif ref in result.names():
            ax.plot(t, np.degrees(result.signal(ref)), "--", label=ref)
        mark_disturbances(ax, result)
        _mark_end(ax, result)
        min_span(ax, _ANGLE_SPAN_DEG)
        _finish(ax, f"{name} [deg]")
    axes[0].set_title(title, fontsize=9)
    axes[-1].set_xlabel("time [s]")
    return fig


def path_figure(result: SimResult, title: str = "") -> Figure:
    """The ball's path on the floor, x-y [m], equal axes, with the reference path."""
    fig, (ax,) = _figure(1, height=4.4)
    p, r = result.position(), result.reference_position()
    draw_reference_path(ax, r)
    ext = np.nanmax(p, axis=0) - np.nanmin(p, axis=0)
    size = (f"{ext[0]:.3g} x {ext[1]:.3g} m" if np.max(ext) >= 1.0
            else f"{100 * ext[0]:.3g} x {100 * ext[1]:.3g} cm")
    ax.plot(p[:, 0], p[:, 1], color="tab:blue", label=f"ball (extent {size})")
    ax.plot(p[0, 0], p[0, 1], "o", color="tab:blue", label="start")
    ax.plot(p[-1, 0], p[-1, 1], "x", color="tab:red", label=f"end ({result.status})")
    lo, hi = np.nanmin(np.vstack([p, r]), axis=0), np.nanmax(np.vstack([p, r]), axis=0)
    if np.all(hi - lo < _POSITION_SPAN_M):  # round-off motion: show at least 4 mm
        mid = 0.5 * (lo + hi)
        ax.plot(mid[0] + np.array([-2, 2]) * _POSITION_SPAN_M,
                mid[1] + np.array([-2, 2]) * _POSITION_SPAN_M, alpha=0.0)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_title(title, fontsize=9)
    _finish(ax, "y [m]")
    return fig


def position_figure(result: SimResult, title: str = "") -> Figure:
    """Ball position x and y [m] against time [s] with the reference (Zhou Fig. 5)."""
    fig, axes = _figure(2)
    t = result.time
    for ax, name in zip(axes, ("x", "y"), strict=True):
        ax.plot(t, result.state(name), label=name)
        ax.plot(t, result.reference(f"{name}_ref"), "--", drawstyle="steps-post",
                label=f"{name}_ref")
        mark_disturbances(ax, result)
        _mark_end(ax, result)
        min_span(ax, _POSITION_SPAN_M)
        _finish(ax, f"{name} [m]")
    axes[0].set_title(title, fontsize=9)
    axes[-1].set_xlabel("time [s]")
    return fig


def velocity_figure(result: SimResult, title: str = "") -> Figure:
    """Ball velocity [m/s] against time [s] with the commanded velocity."""
    fig, axes = _figure(2)
    t = result.time
    for ax, name, ref in zip(axes, ("x_dot", "y_dot"), ("vx_ref", "vy_ref"), strict=True):
        ax.plot(t, result.state(name), label=name)
        ax.plot(t, result.reference(ref), "--", drawstyle="steps-post", label=ref)
        mark_disturbances(ax, result)
        _mark_end(ax, result)
        min_span(ax, _POSITION_SPAN_M)
        _finish(ax, f"{name} [m/s]")
    axes[0].set_title(title, fontsize=9)
    axes[-1].set_xlabel("time [s]")
    return fig


def torque_figure(result: SimResult, title: str = "") -> Figure:
    """Applied actuator torques [N m] against time [s], with commands where they saturate."""
    fig, (ax,) = _figure(1)
    t = result.time
    for i, name in enumerate(result.input_names):
        (line,) = ax.step(t, result.inputs[:, i], where="post", label=name)
        cmd = result.commanded_inputs[:, i]
        if np.any(cmd != result.inputs[:, i]):
            ax.step(t, cmd, where="post", linestyle=":", color=line.get_color(),
                    label=f"{name}_cmd")
    limit = result.settings.get("torque_limit_Nm")
    if limit is not None:
        finite = sorted({abs(v) for v in np.atleast_1d(limit) if v is not None
                         and math.isfinite(v)})
        for j, lim in enumerate(finite):
            ax.axhline(lim, color="0.4", lw=0.8, ls="-.", label="limit" if j == 0 else None)
            ax.axhline(-lim, color="0.4", lw=0.8, ls="-.")
    mark_disturbances(ax, result)
    _mark_end(ax, result)
    min_span(ax, _TORQUE_SPAN_NM)
    ax.set_xlabel("time [s]")
    ax.set_title(title, fontsize=9)
    _finish(ax, "torque [N m]")
    return fig


def estimate_pairs(result: SimResult) -> list[tuple[str, str]]:
    """(state, signal) pairs where the controller records a measurement or estimate of a state.

    Signals named ``<state>_meas``, ``_measured``, ``_est``, ``_hat`` or ``_filtered``.
    """
    pairs = []
    for sig in result.signals:
        for suffix in _ESTIMATE_SUFFIXES:
            base = sig.removesuffix(suffix)
            if sig.endswith(suffix) and base in result.state_names:
                pairs.append((base, sig))
                break
    return pairs


def estimate_figure(result: SimResult, pairs: Sequence[tuple[str, str]],
                    title: str = "") -> Figure:
    """What the controller measured (grey) against the true state (blue), one panel each.

    Angles and rates are shown in degrees (deg/s). Pham Fig. 12-17 (a), (b) plot the
    measured angles and rates.
    """
    pairs = list(pairs)[:4]
    fig, axes = _figure(len(pairs))
    t = result.time
    for ax, (state, sig) in zip(axes, pairs, strict=True):
        unit = result.unit(state)
        scale = 180.0 / math.pi if unit.startswith("rad") else 1.0
        shown = unit.replace("rad", "deg") if scale != 1.0 else unit
        ax.plot(t, scale * result.signal(sig), color="0.5", lw=0.8, label=f"{sig} (measured)")
        ax.plot(t, scale * result.state(state), color="tab:blue", lw=1.0,
                label=f"{state} (true)")
        mark_disturbances(ax, result)
        _mark_end(ax, result)
        min_span(ax, _ANGLE_SPAN_DEG if scale != 1.0 else _POSITION_SPAN_M)
        _finish(ax, f"{state} [{shown or '-'}]")
    axes[0].set_title(title, fontsize=9)
    axes[-1].set_xlabel("time [s]")
    return fig


def odometry_figure(result: SimResult, measured: tuple[str, str] = ("x_meas", "y_meas"),
                    title: str = "") -> Figure:
    """The ball's path as measured (odometry) and as it was, on the floor [m], equal axes.

    With the ellipse holding 95 % of the measured positions (covariance ellipse, as
    :func:`ballbot.metrics.position_ellipse`); Pham Fig. 12(c) reports such an ellipse.
    """
    fig, (ax,) = _figure(1, height=4.4)
    p = result.position()
    m = np.column_stack([result.signal(measured[0]), result.signal(measured[1])])
    ax.plot(m[:, 0], m[:, 1], color="0.5", lw=0.8, label="measured (encoder odometry)")
    ax.plot(p[:, 0], p[:, 1], color="tab:blue", lw=1.0, label="true")
    draw_reference_path(ax, result.reference_position())
    finite = m[np.all(np.isfinite(m), axis=1)]
    if finite.shape[0] >= 3:
        k = -2.0 * math.log(1.0 - 0.95)
        vals, vecs = np.linalg.eigh(np.cov(finite.T))
        vals = np.clip(vals, 0.0, None)
        s = np.linspace(0, 2 * math.pi, 200)
        circle = np.column_stack([np.cos(s), np.sin(s)]) * np.sqrt(k * vals)
        ell = finite.mean(axis=0) + circle @ vecs.T
        major, minor = 2 * np.sqrt(k * vals[::-1])
        ax.plot(ell[:, 0], ell[:, 1], color="tab:green",
                label=f"95 % ellipse of the measured positions, {100 * major:.3g} x "
                      f"{100 * minor:.3g} cm")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_title(title, fontsize=9)
    _finish(ax, "y [m]")
    return fig


def _numbered(result: SimResult, stem: str) -> list[str]:
    return [n for n in result.signals if re.fullmatch(rf"{stem}_\d+", n)]


def motor_figure(result: SimResult, title: str = "") -> Figure:
    """Motor voltages [V] and currents [A] against time [s] (the actuator model's signals)."""
    volts, amps = _numbered(result, "voltage"), _numbered(result, "current")
    panels = [(names, label) for names, label in ((volts, "voltage [V]"), (amps, "current [A]"))
              if names]
    fig, axes = _figure(len(panels))
    t = result.time
    for ax, (names, label) in zip(axes, panels, strict=True):
        for name in names:
            ax.step(t, result.signal(name), where="post", lw=0.9, label=name)
        mark_disturbances(ax, result)
        _mark_end(ax, result)
        _finish(ax, label)
    axes[0].set_title(title, fontsize=9)
    axes[-1].set_xlabel("time [s]")
    return fig


def overlay_figure(results: Sequence[SimResult], labels: Sequence[str],
                   names: Sequence[str] = ("phi", "theta"), title: str = "") -> Figure:
    """Several runs on the same axes, one panel per signal (Pham Fig. 10: step vs ramp), in
    the report's layout; each panel is :func:`ballbot.plotting.draw_overlay`'s."""
    if len(results) != len(labels) or not results:
        raise ValueError("need one label per result, and at least one result")
    fig, axes = _figure(len(names))
    for ax, name in zip(axes, names, strict=True):
        unit = draw_overlay(ax, results, labels, name)
        _finish(ax, f"{name} [{unit or '-'}]")
    axes[0].set_title(title, fontsize=9)
    axes[-1].set_xlabel("time [s]")
    return fig


# --------------------------------------------------------------------------- selection
def figure_label(source: str) -> str:
    """``"Fig. 8"`` (or ``"Fig. 8(a)"``, ``"Figs. 8-9"``) from a scenario's source, else ''."""
    m = re.search(r"\bFigs?\.\s*\d+[a-z]?(?:\([a-z]\))?(?:\s*[-,]\s*\d+)?", source)
    return m.group(0) if m else ""


def _moves(values: np.ndarray, span: float) -> bool:
    v = values[np.isfinite(values)]
    return v.size > 0 and float(np.max(v) - np.min(v)) > span


def scenario_figures(result: SimResult, *, paper: str = "", source: str = "",
                     name: str = "") -> list[PaperFigure]:
    """The figures of one scenario, laid out like the paper's.

    Always: roll and pitch [deg] against time (Lotfiani: with yaw, his body angles), the ball's
    path on the floor [m] and the motor torques [N m]. Also: x and y against time with the
    reference when the reference moves or the ball wanders more than 2 cm; yaw against its
    reference when either moves by more than 0.5 deg (Pham Fig. 17); the velocity against the
    command for a velocity (line or joystick) reference; when the controller records
    measurements (``<state>_meas``, sensor effects): the measured tilt angles and rates against
    the true ones and the odometry path with its 95 % ellipse (Pham Fig. 12); motor voltages and
    currents when the actuator model records them.

    Parameters
    ----------
    result : SimResult
    paper : str
        Paper key (``pham``, ``zhou-hong``, ``bonci``, ``lotfiani``).
    source : str
        The scenario's citation; its figure number goes into the captions.
    name : str
        Scenario name (for the captions).
    """
    fig_no = figure_label(source)
    like = f" (as {fig_no})" if fig_no else ""
    title = f"{name}: {result.robot_name} | {result.plant_name} | {result.controller_name}"
    if not result.ok:
        title += f" | {result.status} at t = {result.t_end:.3g} s"
    out: list[PaperFigure] = []

    def add(key: str, caption: str, fig: Figure) -> None:
        out.append(PaperFigure(key, caption, png_bytes(fig)))

    psi_moves = (_moves(result.state("psi"), math.radians(0.5))
                 or _moves(result.reference("psi_ref"), math.radians(0.5)))
    if paper == "lotfiani":
        add("angles", f"Body angles phi, theta, psi [deg] against time [s]{like}",
            angles_figure(result, ("phi", "theta", "psi"), title))
    else:
        add("angles", f"Tilt angles: roll phi and pitch theta [deg] against time [s]{like}",
            angles_figure(result, ("phi", "theta"), title))
    add("path", f"Ball trajectory on the floor, y [m] against x [m], with the reference{like}",
        path_figure(result, title))
    ref_moves = _moves(result.reference("x_ref"), 1e-9) or _moves(result.reference("y_ref"),
                                                                   1e-9)
    if ref_moves or _moves(result.state("x"), 0.02) or _moves(result.state("y"), 0.02):
        add("position", f"Ball position x, y [m] against time [s] with the reference{like}",
            position_figure(result, title))
    if psi_moves and paper != "lotfiani":
        add("yaw", f"Yaw psi [deg] against time [s] with its reference{like}",
            angles_figure(result, ("psi",), title))
    commanded = np.concatenate([result.reference("vx_ref"), result.reference("vy_ref")])
    if ((result.reference_name in ("line", "velocity", "joystick") or "joystick" in name)
            and np.any(np.abs(commanded[np.isfinite(commanded)]) > 1e-9)):
        add("velocity", f"Ball velocity [m/s] against time [s] with the command{like}",
            velocity_figure(result, title))
    pairs = dict(estimate_pairs(result))
    for key, states, what in (("measured-angles", ("phi", "theta"), "tilt angles [deg]"),
                              ("measured-rates", ("phi_dot", "theta_dot"),
                               "tilt rates [deg/s]")):
        chosen = [(s, pairs[s]) for s in states if s in pairs]
        if chosen:
            add(key, f"Measured {what} (IMU, grey) and true (blue) against time [s]{like}",
                estimate_figure(result, chosen, title))
    if "x" in pairs and "y" in pairs:
        add("measured-path", f"Ball position on the floor from the encoder odometry and the "
            f"true one, y [m] against x [m]{like}",
            odometry_figure(result, (pairs["x"], pairs["y"]), title))
    if _numbered(result, "voltage") or _numbered(result, "current"):
        add("motors", "Motor voltages [V] and currents [A] against time [s]",
            motor_figure(result, title))
    if result.input_names:
        add("torques", "Motor torques [N m] against time [s]", torque_figure(result, title))
    return out
