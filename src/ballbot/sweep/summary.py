"""Summaries of a sweep: success rate with a confidence interval, metric distributions and the
region of attraction, as ``summary.json``, ``summary.md`` and PNG plots.

Success
-------
A run succeeds when its status is ``ok`` (it neither fell, diverged nor failed before the end)
and every bound of the spec's ``success`` section holds (``metric <= bound``; an undefined
metric fails). Invalid runs (a sample that breaks an input rule, e.g. a negative mass drawn
from a normal distribution) are counted apart and left out of the rate; runs whose design or
simulation raised (status ``error``) count as failures. The rate's 95 % interval is Wilson's
score interval (:func:`wilson_interval`), which keeps its coverage near 95 % for small samples
and rates near 0 or 1 where the normal approximation does not; the exact (conservative)
Clopper-Pearson interval is given beside it.

Region of attraction
--------------------
From a grid over the initial tilt (``initial_state.tilt_deg``) and, optionally, its direction
(``initial_state.tilt_direction_deg``): for each direction, the largest grid tilt such that this
tilt and every smaller grid tilt are recovered (all runs at those points succeed). The true
boundary lies between that value and the next grid tilt (``first_failure_deg``); where no grid
tilt failed the region extends at least to the grid's end (``bounded`` false). The smallest
radius over the directions is the largest tilt recoverable in every direction.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ballbot.resultfiles import atomic_write_bytes, atomic_write_text
from ballbot.sweep.spec import Grid, SweepSpec

QUANTILES: tuple[tuple[str, float], ...] = (
    ("min", 0.0), ("q05", 0.05), ("q25", 0.25), ("median", 0.5), ("q75", 0.75),
    ("q95", 0.95), ("max", 1.0),
)
FAILED_RUNS_LISTED = 20
TILT_PATH = "initial_state.tilt_deg"
DIRECTION_PATH = "initial_state.tilt_direction_deg"


# --------------------------------------------------------------------------- statistics
def _z(confidence: float) -> float:
    from scipy.stats import norm

    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    return float(norm.ppf(0.5 + 0.5 * confidence))


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    Parameters
    ----------
    successes : int
        Number of successes k, 0 <= k <= n.
    n : int
        Number of trials.
    confidence : float
        Coverage, in (0, 1).

    Returns
    -------
    low, high : float
        ``(p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)`` with ``p = k/n`` and
        ``z`` the normal quantile; ``(0, 1)`` for ``n = 0``.
    """
    if n < 0 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n, got {successes}, {n}")
    if n == 0:
        return 0.0, 1.0
    z = _z(confidence)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def clopper_pearson_interval(successes: int, n: int,
                             confidence: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper-Pearson) interval of a binomial proportion, from beta quantiles."""
    from scipy.stats import beta

    if n < 0 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n, got {successes}, {n}")
    if n == 0:
        return 0.0, 1.0
    alpha = 1.0 - confidence
    low = 0.0 if successes == 0 else float(beta.ppf(alpha / 2, successes, n - successes + 1))
    high = 1.0 if successes == n else float(beta.ppf(1 - alpha / 2, successes + 1,
                                                     n - successes))
    return low, high


def distribution(values: Sequence[float] | np.ndarray) -> dict[str, Any]:
    """Count, mean, standard deviation and quantiles of the finite values.

    Returns
    -------
    dict
        ``count`` (finite values), ``undefined`` (nan values), ``mean``, ``std`` (ddof 1),
        and ``min``, ``q05``, ``q25``, ``median``, ``q75``, ``q95``, ``max`` (linear
        interpolation); None where there is no finite value.
    """
    arr = np.asarray(values, dtype=float)
    finite = arr[np.isfinite(arr)]
    out: dict[str, Any] = {"count": int(finite.size), "undefined": int(arr.size - finite.size)}
    if finite.size == 0:
        out.update(mean=None, std=None, **dict.fromkeys((k for k, _ in QUANTILES), None))
        return out
    out["mean"] = float(np.mean(finite))
    out["std"] = float(np.std(finite, ddof=1)) if finite.size > 1 else 0.0
    qs = np.quantile(finite, [q for _, q in QUANTILES])
    out.update({k: float(v) for (k, _), v in zip(QUANTILES, qs, strict=True)})
    return out


def region_of_attraction(magnitude: Sequence[float] | np.ndarray,
                         direction: Sequence[float] | np.ndarray,
                         success: Sequence[bool] | np.ndarray) -> dict[str, Any]:
    """Largest recoverable initial tilt per direction, from runs on a tilt x direction grid.

    Parameters
    ----------
    magnitude : array_like, shape (N,)
        Initial tilt of each run [deg].
    direction : array_like, shape (N,)
        Direction of each run's tilt [deg]; taken modulo 360.
    success : array_like of bool, shape (N,)
        Whether each run recovered.

    Returns
    -------
    dict
        ``directions_deg`` (sorted), and per direction ``radius_deg`` (largest grid tilt with
        it and every smaller grid tilt recovered; 0 if the smallest fails),
        ``first_failure_deg`` (the next grid tilt, None if none failed) and ``bounded``; plus
        ``min_radius_deg`` over directions, ``magnitudes_deg`` (the grid tilts) and
        ``points``: ``[direction, tilt, recovered]`` for each grid point.
    """
    mag = np.asarray(magnitude, dtype=float)
    dirs = np.mod(np.asarray(direction, dtype=float), 360.0)
    ok = np.asarray(success, dtype=bool)
    if not (mag.shape == dirs.shape == ok.shape) or mag.ndim != 1:
        raise ValueError("magnitude, direction and success must have the same shape (N,)")
    dirs = np.round(dirs, 9)
    mag = np.round(mag, 12)
    out: dict[str, Any] = {"directions_deg": [], "radius_deg": [], "first_failure_deg": [],
                           "bounded": [], "magnitudes_deg": sorted({float(m) for m in mag}),
                           "points": []}
    for d in sorted({float(v) for v in dirs}):
        here = dirs == d
        radius, failure = 0.0, None
        for m in sorted({float(v) for v in mag[here]}):
            recovered = bool(np.all(ok[here & (mag == m)]))
            out["points"].append([d, m, recovered])
            if failure is None:
                if recovered:
                    radius = m
                else:
                    failure = m
        out["directions_deg"].append(d)
        out["radius_deg"].append(radius)
        out["first_failure_deg"].append(failure)
        out["bounded"].append(failure is not None)
    out["min_radius_deg"] = min(out["radius_deg"]) if out["radius_deg"] else None
    return out


# --------------------------------------------------------------------------- summaries
def success_mask(columns: dict[str, np.ndarray], bounds: dict[str, float]) -> np.ndarray:
    """Which runs succeed: status ``ok`` and every ``metric <= bound`` (nan fails)."""
    ok = columns["status"] == "ok"
    for key, bound in bounds.items():
        values = np.asarray(columns[key], dtype=float)
        with np.errstate(invalid="ignore"):
            ok &= np.isfinite(values) & (values <= bound)
    return ok


def _columns(table: Any) -> dict[str, np.ndarray]:
    """A table's columns as numpy arrays (strings as objects, nulls as '' or nan)."""
    import pyarrow as pa

    out = {}
    for name in table.column_names:
        kind = table.schema.field(name).type
        values = table.column(name).to_pylist()
        if pa.types.is_string(kind):
            out[name] = np.array(["" if v is None else v for v in values], dtype=object)
        elif pa.types.is_integer(kind):
            out[name] = np.array(values, dtype=np.int64)
        else:
            out[name] = np.array([math.nan if v is None else v for v in values], dtype=float)
    return out


def roa_paths(spec: SweepSpec) -> tuple[str, str | None] | None:
    """The (tilt, direction) columns of a region-of-attraction grid, or None."""
    grids = {p.target.path for p in spec.parameters if isinstance(p.distribution, Grid)}
    if TILT_PATH not in grids:
        return None
    return TILT_PATH, DIRECTION_PATH if DIRECTION_PATH in grids else None


def _group(spec: SweepSpec, cols: dict[str, np.ndarray], mask: np.ndarray,
           ok: np.ndarray) -> dict[str, Any]:
    status = cols["status"][mask]
    counts = {s: int(np.sum(status == s)) for s in sorted(set(status.tolist()))}
    invalid = counts.get("invalid", 0)
    valid = int(mask.sum()) - invalid
    k = int(np.sum(ok[mask]))
    wl, wh = wilson_interval(k, valid)
    cl, ch = clopper_pearson_interval(k, valid)
    valid_mask = mask & (cols["status"] != "invalid")
    failed = cols["run"][valid_mask & ~ok]
    out: dict[str, Any] = {
        "runs": int(mask.sum()), "valid": valid, "invalid": invalid, "successes": k,
        "success_rate": (k / valid) if valid else None,
        "ci95_wilson": [wl, wh], "ci95_clopper_pearson": [cl, ch],
        "status_counts": counts,
        "failed_runs": [int(r) for r in failed[:FAILED_RUNS_LISTED]],
        "failed_runs_total": int(failed.size),
        "metrics": {m: distribution(cols[m][valid_mask]) for m in spec.metrics},
    }
    if invalid:
        reasons = cols["reason"][mask & (cols["status"] == "invalid")]
        out["invalid_example"] = str(reasons[0])
    errors = cols["reason"][mask & (cols["status"] == "error")]
    if errors.size:
        out["error_example"] = str(errors[0])
    paths = roa_paths(spec)
    if paths is not None:
        tilt = cols[paths[0]][mask]
        direction = (cols[paths[1]][mask] if paths[1] else
                     np.full(tilt.shape, _nominal_direction(spec)))
        out["region_of_attraction"] = region_of_attraction(tilt, direction, ok[mask])
    return out


def _nominal_direction(spec: SweepSpec) -> float:
    from ballbot.sweep.spec import _tilt_of

    return _tilt_of(spec.base.x0)[1]


def summarize(table: Any, spec: SweepSpec, *, backend: str = "reference") -> dict[str, Any]:
    """The summary of a sweep's results (what ``summary.json`` holds).

    Parameters
    ----------
    table : pyarrow.Table
        Result rows (see :func:`ballbot.sweep.store.read_results`).
    spec : SweepSpec
    backend : str
        The simulation backend, recorded.
    """
    cols = _columns(table)
    ok = success_mask(cols, spec.success) if table.num_rows else np.zeros(0, bool)
    per = {}
    for c in spec.controllers:
        per[c.label] = _group(spec, cols, cols["controller"] == c.label, ok)
    wall = cols["wall_s"][np.isfinite(cols["wall_s"])] if table.num_rows else np.zeros(0)
    summary: dict[str, Any] = {
        "sweep": spec.to_dict(), "backend": backend, "runs_total": spec.n_runs,
        "runs_done": int(table.num_rows), "complete": int(table.num_rows) >= spec.n_runs,
        "success_criterion": {"status": "ok", "max": dict(spec.success)},
        "controllers": per,
        "cpu_seconds_per_run": float(np.mean(wall)) if wall.size else None,
    }
    if len(spec.controllers) > 1:
        summary["overall"] = _group(spec, cols, np.ones(table.num_rows, bool), ok)
        summary["overall"].pop("region_of_attraction", None)
    return summary


def write_summary(out_dir: str | Path, spec: SweepSpec, table: Any, *, plots: bool = True,
                  backend: str = "reference",
                  extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Write ``summary.json``, ``summary.md`` and (with ``plots``) the PNG plots.

    Plots: ``success.png`` (rate and Wilson interval per controller), ``metrics.png``
    (histogram of each metric per controller), ``roa.png`` (polar region of attraction per
    controller, for a tilt grid).

    ``extra`` keys are added to the summary (e.g. ``code_changed``).

    Returns
    -------
    dict
        The summary, with ``files`` naming what was written.
    """
    out = Path(out_dir)
    summary = summarize(table, spec, backend=backend)
    summary.update(extra or {})
    files = {"results": "results.parquet" if summary["complete"] else "parts/",
             "manifest": "manifest.json", "summary": "summary.json", "report": "summary.md"}
    if plots and table.num_rows:
        cols = _columns(table)
        files["success_plot"] = plot_success(summary, out / "success.png").name
        files["metrics_plot"] = plot_metrics(spec, cols, out / "metrics.png").name
        if roa_paths(spec) is not None:
            files["roa_plot"] = plot_region_of_attraction(summary, out / "roa.png").name
    summary["files"] = files
    atomic_write_text(out / "summary.json",
                      json.dumps(_jsonable(summary), indent=2, allow_nan=False) + "\n")
    atomic_write_text(out / "summary.md", summary_markdown(summary))
    return summary


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return obj


# --------------------------------------------------------------------------- markdown
def _f(value: Any, fmt: str = "{:.4g}") -> str:
    return "n/a" if value is None else fmt.format(value)


def summary_markdown(summary: dict[str, Any]) -> str:
    """The text of ``summary.md``."""
    sw = summary["sweep"]
    crit = "status ok" + "".join(f", {k} <= {v:g}" for k, v in sw["success"]["max"].items())
    lines = [f"# Sweep {sw['name']}", ""]
    if sw.get("description"):
        lines += [sw["description"], ""]
    lines += [
        f"- scenario `{sw['scenario']}`, robot `{sw['robot']}`, {sw['model']} plant, "
        f"integrator {sw['integrator']}, {sw['duration_s']:g} s",
        f"- {summary['runs_done']} of {summary['runs_total']} runs "
        f"({sw['runs_per_controller']} per controller, seed {sw['seed']}); controllers "
        f"designed on the {'nominal' if sw['design'] == 'nominal' else 'sampled'} robot; "
        f"backend `{summary['backend']}`",
        "- varied: " + (", ".join(f"`{p}` {json.dumps(d)}" for p, d in sw["vary"].items())
                        or "nothing"),
        f"- success: {crit}",
    ]
    if summary.get("code_changed"):
        lines.append("- **warning**: the runs were computed by more than one version of the "
                     "package's code (the sweep was resumed after a change)")
    lines += [
        "",
        "## Success rate (95 % confidence interval)",
        "",
        "| controller | valid runs | successes | rate | Wilson 95 % | Clopper-Pearson 95 % | "
        "outcomes |",
        "|---|---|---|---|---|---|---|",
    ]
    groups = dict(summary["controllers"])
    if "overall" in summary:
        groups["all"] = summary["overall"]
    for label, g in groups.items():
        outcomes = ", ".join(f"{s} {n}" for s, n in g["status_counts"].items())
        lines.append(
            f"| {label} | {g['valid']} | {g['successes']} | {_f(g['success_rate'], '{:.3f}')}"
            f" | [{g['ci95_wilson'][0]:.3f}, {g['ci95_wilson'][1]:.3f}] | "
            f"[{g['ci95_clopper_pearson'][0]:.3f}, {g['ci95_clopper_pearson'][1]:.3f}] | "
            f"{outcomes} |")
    lines += ["", "## Metrics over valid runs (5 %, median, 95 %, max)", "",
              "| metric | " + " | ".join(summary["controllers"]) + " |",
              "|---|" + "---|" * len(summary["controllers"])]
    for m in sw["metrics"]:
        cells = []
        for g in summary["controllers"].values():
            d = g["metrics"][m]
            cells.append("n/a" if d["count"] == 0 else
                         f"{d['q05']:.4g} / {d['median']:.4g} / {d['q95']:.4g} / "
                         f"{d['max']:.4g}")
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    roa = {k: g["region_of_attraction"] for k, g in summary["controllers"].items()
           if "region_of_attraction" in g}
    if roa:
        lines += ["", "## Region of attraction: largest recovered initial tilt [deg]", "",
                  "Largest grid tilt recovered together with every smaller one; `>=` where no "
                  "grid tilt failed in that direction.", "",
                  "| direction [deg] | " + " | ".join(roa) + " |",
                  "|---|" + "---|" * len(roa)]
        first = next(iter(roa.values()))
        for i, d in enumerate(first["directions_deg"]):
            cells = []
            for r in roa.values():
                bounded = r["bounded"][i]
                cells.append(("" if bounded else ">= ") + f"{r['radius_deg'][i]:.3g}")
            lines.append(f"| {d:.4g} | " + " | ".join(cells) + " |")
        lines.append("| **all directions** | " + " | ".join(
            _f(r["min_radius_deg"], "{:.3g}") for r in roa.values()) + " |")
    failed = {k: g for k, g in summary["controllers"].items() if g["failed_runs_total"]}
    if failed:
        lines += ["", "## Failed runs", "",
                  "Replay one with `ballbot sweep SPEC --replay K --out DIR`.", ""]
        for label, g in failed.items():
            more = g["failed_runs_total"] - len(g["failed_runs"])
            lines.append(f"- {label}: runs " + ", ".join(str(r) for r in g["failed_runs"])
                         + (f" and {more} more" if more > 0 else ""))
    for label, g in summary["controllers"].items():
        if g.get("invalid_example"):
            lines.append(f"- {label}: {g['invalid']} invalid sample(s), e.g. "
                         f"{g['invalid_example']}")
        if g.get("error_example"):
            lines.append(f"- {label}: errors, e.g. {g['error_example']}")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- plots
def _figure(width: float, height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return atomic_write_bytes(path, buf.getvalue())


def plot_success(summary: dict[str, Any], path: str | Path) -> Path:
    """Success rate per controller with its Wilson 95 % interval."""
    groups = summary["controllers"]
    fig = _figure(max(4.0, 1.4 * len(groups) + 2), 3.6)
    ax = fig.add_subplot()
    labels = list(groups)
    rates = [g["success_rate"] if g["success_rate"] is not None else 0.0
             for g in groups.values()]
    lo = [r - g["ci95_wilson"][0] for r, g in zip(rates, groups.values(), strict=True)]
    hi = [g["ci95_wilson"][1] - r for r, g in zip(rates, groups.values(), strict=True)]
    x = np.arange(len(labels))
    ax.bar(x, rates, color="tab:blue", alpha=0.7)
    ax.errorbar(x, rates, yerr=[lo, hi], fmt="none", ecolor="k", capsize=6)
    ax.set_xticks(x, labels)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate [-]")
    ax.set_title(f"{summary['sweep']['name']}: success rate, Wilson 95 % interval")
    return _save(fig, Path(path))


def plot_metrics(spec: SweepSpec, cols: dict[str, np.ndarray], path: str | Path) -> Path:
    """Histogram of each kept metric over the valid runs, one colour per controller."""
    metrics = list(spec.metrics)
    ncols = min(3, len(metrics))
    nrows = math.ceil(len(metrics) / ncols)
    fig = _figure(4.0 * ncols, 2.7 * nrows)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    valid = cols["status"] != "invalid"
    for ax, m in zip(axes, metrics, strict=False):
        every = cols[m][valid]
        every = every[np.isfinite(every)]
        if every.size:
            n_bins = int(min(30, max(5, math.sqrt(every.size / len(spec.controllers)))))
            lo, hi = float(every.min()), float(every.max())
            edges = np.linspace(lo, hi, n_bins + 1) if hi > lo else np.array([lo - 0.5,
                                                                              lo + 0.5])
        for c in spec.controllers:
            values = cols[m][valid & (cols["controller"] == c.label)]
            values = values[np.isfinite(values)]
            if values.size:
                ax.hist(values, bins=edges, alpha=0.55, label=c.label)
        ax.set_xlabel(m)
        ax.set_ylabel("runs")
        if len(spec.controllers) > 1 and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize="small")
    for ax in axes[len(metrics):]:
        ax.set_visible(False)
    fig.suptitle(f"{spec.name}: metric distributions")
    return _save(fig, Path(path))


def plot_region_of_attraction(summary: dict[str, Any], path: str | Path) -> Path:
    """Polar plot per controller: recovered (o) and lost (x) grid points, and the boundary."""
    groups = {k: g["region_of_attraction"] for k, g in summary["controllers"].items()
              if "region_of_attraction" in g}
    n = len(groups)
    fig = _figure(max(4.2 * n, 6.0), 4.8)
    for i, (label, roa) in enumerate(groups.items()):
        ax = fig.add_subplot(1, n, i + 1, projection="polar")
        pts = np.array([[d, m, r] for d, m, r in roa["points"]], dtype=float).reshape(-1, 3)
        good = pts[:, 2] > 0.5
        ax.scatter(np.radians(pts[good, 0]), pts[good, 1], s=12, color="tab:green",
                   label="recovered")
        ax.scatter(np.radians(pts[~good, 0]), pts[~good, 1], s=18, color="tab:red",
                   marker="x", label="fell / failed")
        th = np.radians(roa["directions_deg"])
        r = np.asarray(roa["radius_deg"], dtype=float)
        if th.size > 1:
            th, r = np.append(th, th[0]), np.append(r, r[0])
        ax.plot(th, r, color="k", linewidth=1.4, label="largest recovered tilt")
        ax.set_rmax(max(roa["magnitudes_deg"]) * 1.05 if roa["magnitudes_deg"] else 1.0)
        ax.set_title(f"{label}\nall directions: {_f(roa['min_radius_deg'], '{:.3g}')} deg",
                     fontsize="medium", pad=16)
        if i == 0:
            fig.legend(loc="outside lower center", ncols=3, fontsize="small")
    fig.suptitle(f"{summary['sweep']['name']}: initial tilt [deg] by lean direction "
                 "(0 deg = towards +x)")
    return _save(fig, Path(path))
