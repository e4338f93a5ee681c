"""What an identification gives back: the report as text, the plots, the robot file."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError, short_path
from ballbot.identification.fit import SENSOR_GROUPS, Z95, Identification, group_slices
from ballbot.identification.parameters import (
    FreeParameter,
    get_field,
    get_value,
    with_values,
)

# --------------------------------------------------------------------------- report
_GROUP_UNITS = {"gyro": "rad/s", "accelerometer": "m/s^2", "encoders": "rad"}


def report_text(report: dict[str, Any]) -> str:
    """The report of :func:`identify` as text for a terminal."""
    fit = report["fit"]
    lines = [f"identified {fit['parameters']} parameter(s) of {report['robot']} "
             f"({report['model']} model, {report['inputs']} inputs) from "
             f"{len(report['logs'])} log(s)",
             f"method: {report['method']}", ""]
    rows = [("parameter", "base", "fitted", "95 % interval", "change")]
    for p in report["parameters"]:
        change = "" if p["change_percent"] is None else f"{p['change_percent']:+.2f} %"
        rows.append((f"{p['path']} [{p['unit']}]", f"{p['base']:.6g}", f"{p['value']:.6g}",
                     f"[{p['ci95'][0]:.5g}, {p['ci95'][1]:.5g}]", change))
    widths = [max(len(r[c]) for r in rows) for c in range(5)]
    lines += ["  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip()
              for r in rows]
    names, matrix = report["correlation"]["names"], report["correlation"]["matrix"]
    pairs = [f"{names[i]} ~ {names[j]} {matrix[i][j]:+.3f}" for i in range(len(names))
             for j in range(i + 1, len(names)) if abs(matrix[i][j]) >= 0.5]
    lines += ["", "correlations |r| >= 0.5: " + ("; ".join(pairs) if pairs else "none")]
    lines.append("residual RMS per sensor (noise assumed -> fitted):")
    for entry in report["logs"]:
        parts = [f"{g} {entry['residual_rms'][g]:.3g} {_GROUP_UNITS[g]} "
                 f"({entry['noise_assumed'][g]:.3g} -> {entry['noise_fitted'][g]:.3g})"
                 for g in SENSOR_GROUPS]
        lines.append(f"  {short_path(entry['file'], 60)} ({entry['rows']} rows, "
                     f"{entry['windows']} windows): " + ", ".join(parts))
    lines.append(f"fit: {fit['residuals']} residuals, {fit['unknowns']} unknowns, reduced "
                 f"chi-square {fit['reduced_chi2']:.3f}, {fit['evaluations']} evaluations, "
                 f"{fit['passes']} pass(es): {fit['status']}")
    lines += [f"warning: {w}" for w in report["warnings"]]
    return "\n".join(lines)


def plot_identification(ident: Identification, path: str | Path) -> list[Path]:
    """Fitted against logged readings and the residuals over their noise, one PNG per log
    (``path``, or ``<stem>-<k><suffix>`` for the k-th of several logs)."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ballbot.resultfiles import atomic_write_bytes

    problem, u = ident.problem, ident.solution
    path = Path(path)
    predicted = problem.predicted(u)
    written = []
    for i, d in enumerate(problem.data):
        log = d.log
        n = log.n_wheels
        fig = Figure(figsize=(8.0, 9.0))
        FigureCanvasAgg(fig)
        axes = fig.subplots(4, 1, sharex=True)
        groups = [("gyro", "rate [deg/s]", 180.0 / math.pi, range(0, 3)),
                  ("accelerometer", "specific force [m/s^2]", 1.0, range(3, 6)),
                  ("encoders", "wheel angle [rad]", 1.0, range(6, 6 + n))]
        names = ["gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z - g"] + [
            f"enc_{e + 1}" for e in range(n)]
        offset = np.zeros(6 + n)
        offset[5] = ident.robot.gravity  # acc_z reads about +g: its motion shown about 0
        for ax, (_, label, factor, channels) in zip(axes[:3], groups, strict=True):
            for c, color in zip(channels, ("C0", "C1", "C2", "C3", "C4", "C5"),
                                strict=False):
                for w, (a, b) in enumerate(d.windows):
                    t = log.time[a:b]
                    ax.plot(t, factor * (log.readings[a:b, c] - offset[c]), ".", ms=1.5,
                            color=color, alpha=0.35,
                            label=f"{names[c]} logged" if w == 0 else None)
                    ax.plot(t, factor * (predicted[i][w][:, c] - offset[c]), "-", lw=0.9,
                            color=color, label=f"{names[c]} fitted" if w == 0 else None)
            ax.set_ylabel(label)
            ax.legend(fontsize=6, ncol=3, loc="upper right")
            ax.grid(alpha=0.3)
        ax = axes[3]
        weights = d.weights
        for group, sl in group_slices(n).items():
            t = np.concatenate([log.time[a:b] for a, b in d.windows])
            res = np.vstack([(log.readings[a:b] - predicted[i][w]) * weights
                             for w, (a, b) in enumerate(d.windows)])[:, sl]
            ax.plot(np.repeat(t, res.shape[1]), res.ravel(), ".", ms=1.5, label=group)
        ax.set_ylabel("residual / noise [1]")
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=6, ncol=3, loc="upper right")
        ax.grid(alpha=0.3)
        for a, _ in d.windows:
            for axis in axes:
                axis.axvline(log.time[a], color="0.85", lw=0.5, zorder=0)
        fit = ident.report["fit"]
        axes[0].set_title(f"{short_path(log.name, 60)}: {ident.base.name}, "
                          f"{len(d.windows)} windows, reduced chi-square "
                          f"{fit['reduced_chi2']:.3f}", fontsize=9)
        fig.subplots_adjust(left=0.1, right=0.97, top=0.96, bottom=0.06, hspace=0.12)
        target = path if len(problem.data) == 1 else path.with_name(
            f"{path.stem}-{i + 1}{path.suffix}")
        target.parent.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        written.append(atomic_write_bytes(target, buf.getvalue()))
    return written


# --------------------------------------------------------------------------- robot file
def _rounded(value: float, std: float) -> float:
    """``value`` to three significant digits of its standard deviation (what it knows)."""
    if not (math.isfinite(std) and std > 0.0) or value == 0.0:
        return float(value)
    decimals = 2 - int(math.floor(math.log10(std)))
    return float(round(value, decimals))


def _yaml_number(value: float) -> str:
    return repr(float(value))


def write_robot_file(ident: Identification, out: str | Path, *, base: str | Path,
                     name: str | None = None, log_names: Sequence[str] = (),
                     force: bool = False, made_by: str = "ballbot identify") -> Path:
    """Write the identified robot as a robot file: a copy of ``base``'s text (its comments and
    source kept, :func:`ballbot.newfiles.write_new_file`) with the fitted values, each with a
    provenance note naming the logs, its interval and its old value.

    Values are rounded to three significant digits of their standard deviation. Where the copy
    cannot be edited in place (a flow mapping holding a field), the robot is written out in
    full (comments lost, said in the header).

    Parameters
    ----------
    ident : Identification
    out : str or Path
        A ``.yaml`` file (not overwritten without ``force``).
    base : str or Path
        The built-in name or file of the base robot (the one identified).
    name : str, optional
        The new ``name:`` (default: the base's with ``-identified``).
    log_names : sequence of str
        The logs, for the provenance notes (default: the logs' names).
    force : bool
    made_by : str
        What made it, for the header comment.

    Returns
    -------
    Path
    """
    import yaml

    from ballbot.newfiles import set_field_text, write_new_file, yaml_scalar
    from ballbot.robotfile import parse_robot, robot_to_dict
    from ballbot.yamlfields import load_yaml_text

    name = name or f"{ident.base.name}-identified"
    logs = list(log_names) or [str(e["file"]) for e in ident.report["logs"]]
    rounded = {f.path: _rounded(v, s)
               for f, v, s in zip(ident.free, ident.values, ident.std, strict=True)}
    robot = with_values(ident.base, rounded)
    fields: dict[str, list[FreeParameter]] = {}
    for f in ident.free:
        fields.setdefault(f.field, []).append(f)
    std = dict(zip([f.path for f in ident.free], ident.std, strict=True))
    notes = {}
    for fld, params in fields.items():
        parts = [f"{p.path} = {rounded[p.path]:.6g} +- {Z95 * std[p.path]:.2g} {p.unit} (95 %), "
                 f"was {p.base:.6g}" for p in params]
        notes[fld] = (f"identified by ballbot identify from {', '.join(logs)}: "
                      + "; ".join(parts))
    old_notes = ident.base.provenance

    def edit(text: str) -> str:
        new = text
        for fld in fields:
            keys = tuple(fld.split("."))
            value = get_field(robot, fld)
            shown = (f"[{', '.join(_yaml_number(v) for v in value)}]"
                     if isinstance(value, tuple) else _yaml_number(value))
            new = set_field_text(new, keys, shown)
            note = notes[fld] + (f" (before: {old_notes[fld]})" if fld in old_notes else "")
            new = set_field_text(new, ("provenance", fld), yaml_scalar(note))
        try:
            loaded = parse_robot(load_yaml_text(new, str(out)), source=str(out))
            same = all(get_value(loaded, p) == v for p, v in rounded.items())
        except BallbotInputError:
            same = False
        if same:
            return new
        data = robot_to_dict(replace(robot, name=name, provenance={
            **old_notes, **{fld: notes[fld] for fld in fields}}))
        if data.get("motor") is None:
            data.pop("motor", None)  # a robot file has no motor: section rather than a null
        head = "".join(line + "\n" for line in text.splitlines() if line.startswith("# Made by"))
        return (head + "# The base robot's file could not be edited in place: written out in "
                "full (its comments are lost).\n"
                + yaml.safe_dump(data, sort_keys=False, allow_unicode=True))

    return write_new_file("robot", name, str(base), out, force=force, made_by=made_by,
                          edit=edit)
