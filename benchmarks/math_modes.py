"""What the compiled loop's fast math mode changes in whole rollouts (issue 15). Not a test.

``python benchmarks/math_modes.py [--json] [--sweep NAME] [--max-runs N]``
``python benchmarks/math_modes.py --kernels [--yaw R] [--repeats N]``

Runs every built-in scenario that the compiled loop runs (``fast_plan``; on its 3D model: the
scenarios' own, or ``with_model("3d")`` for the planar ones, which then run the 3D robot), and
the runs of a built-in sweep through the compiled sweep backend, once in ``exact`` mode (libm)
and once in ``fast`` mode (``ballbot.fastsim.vecmath``), and reports per scenario the status of
both and the largest difference of the recorded states (positions [m], angles [rad], rates) over
the run, and over the sweep the largest difference and the runs whose status differs. The first
call of each mode and law compiles a kernel module (tens of seconds each).

``--kernels`` times instead the model functions of both modes in one process, alternating
(docs/performance.md, the second pass of fast mode): ``rhs_lanes`` per lane-evaluation (500
calls per repeat, a block of 16 lanes of the benchmark's robot with friction: tilts within
0.05 rad, the yaw within ``--yaw`` rad, small rates) and ``rk4_step_one`` per step (2 000 steps
per repeat from a compiled driver), best of ``--repeats``; each mode's model block is printed
into a module of its own in a temporary folder (compiled there, about 15 s each), and the lanes
are checked bitwise against ``rhs_one``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from typing import Any

import numpy as np


def _diff(a: Any, b: Any) -> dict[str, Any]:
    m = min(a.states.shape[0], b.states.shape[0])
    d = np.abs(a.states[:m] - b.states[:m])
    return {"status": [a.status, b.status], "max_abs_state_diff": float(np.nanmax(d)),
            "max_pos_m": float(np.nanmax(d[:, 0:2])), "max_angle_rad": float(np.nanmax(d[:, 2:5])),
            "max_rate": float(np.nanmax(d[:, 5:])), "samples": int(m)}


def scenarios() -> list[dict[str, Any]]:
    """Each compiled built-in scenario, exact against fast."""
    from ballbot.fastsim.batch import NotCompiled, fast_plan, simulate_planned
    from ballbot.scenarios import builtin_scenario_names, load_scenario

    rows = []
    for name in builtin_scenario_names():
        s = load_scenario(name)
        if s.model != "3d":
            s = s.with_model("3d")
        try:
            plan = fast_plan(s)
        except (NotCompiled, Exception) as exc:  # not for the compiled loop: skipped
            rows.append({"scenario": name, "skipped": " ".join(str(exc).split())[:120]})
            continue
        res = {}
        for mode in ("exact", "fast"):
            t0 = time.perf_counter()
            res[mode] = simulate_planned([plan], [s], math_mode=mode).result(0)
            print(f"math_modes: {name} {mode} {time.perf_counter() - t0:.1f} s", file=sys.stderr,
                  flush=True)
        rows.append({"scenario": name, "t_final_s": s.duration, **_diff(res["exact"],
                                                                         res["fast"])})
    return rows


def sweep(name: str, max_runs: int) -> dict[str, Any]:
    """The runs of a built-in sweep through the compiled backend, exact against fast."""
    from ballbot.fastsim.batch import sweep_backend
    from ballbot.sweep import load_sweep
    from ballbot.sweep.executor import simulate_case

    spec = load_sweep(name)
    n = min(spec.n_runs, max_runs)
    cases = [spec.case(i) for i in range(n)]
    out = {}
    for mode in ("exact", "fast"):
        t0 = time.perf_counter()
        out[mode] = sweep_backend(cases, simulate_case, math_mode=mode)
        print(f"math_modes: sweep {name} {mode} {time.perf_counter() - t0:.1f} s",
              file=sys.stderr, flush=True)
    worst, differ, ran = 0.0, [], 0
    for i, (a, b) in enumerate(zip(out["exact"], out["fast"], strict=True)):
        if isinstance(a, BaseException) or isinstance(b, BaseException):
            continue
        ran += 1
        d = _diff(a, b)
        worst = max(worst, d["max_abs_state_diff"])
        if a.status != b.status:
            differ.append(i)
    return {"sweep": name, "runs": n, "compared": ran, "max_abs_state_diff": worst,
            "runs_with_other_status": differ}


_DRIVERS = '''
@njit(cache=True, error_model="numpy", nogil=True)
def bench_lanes(x, T, Q, p, dx, W, n):
    for i in range(n):
        rhs_lanes(x, T, Q, p, dx, W)
    return dx[0]


@njit(cache=True, error_model="numpy", nogil=True)
def bench_step(x, T, Q, p, h, n, xn):
    y = x.copy()
    for i in range(n):
        rk4_step_one(y, T, Q, p, h, 0.5 * h, h / 6.0, xn)
        for k in range(y.shape[0]):
            y[k] = xn[k]
    return y[0]
'''


def kernels(yaw: float, repeats: int) -> dict[str, Any]:
    """ns per lane-evaluation of rhs_lanes and per step of rk4_step_one, exact and fast."""
    import dataclasses
    import importlib
    import shutil
    import tempfile

    from ballbot.fastsim import model_source as ms
    from ballbot.fastsim.compiled import LANES
    from ballbot.models.threed import Ballbot3D
    from ballbot.params import Friction
    from ballbot.robotfile import load_robot

    friction = Friction(ball_ground_viscous=0.5, ball_ground_coulomb=1.0, ball_body_viscous=0.1,
                        ball_body_coulomb=0.05, smoothing_velocity=0.01)  # benchmarks/run.py's
    plant = Ballbot3D(dataclasses.replace(load_robot("pham-ball-segway"), friction=friction))
    opts, n_x, n_l = plant.options, plant.options.n_x, LANES
    folder = tempfile.mkdtemp(prefix="ballbot_math_modes_")
    sys.path.insert(0, folder)
    rng = np.random.default_rng(3)
    x = np.zeros((n_l, n_x))
    x[:, 2:4] = rng.uniform(-0.05, 0.05, (n_l, 2))
    x[:, 4] = rng.uniform(-yaw, yaw, n_l)
    x[:, 5:] = rng.normal(size=(n_l, n_x - 5)) * 0.02
    xl = np.ascontiguousarray(x.T.ravel())
    t1, q1 = np.array([0.01, -0.02, 0.03]), np.zeros(opts.n_q)
    mods, data = {}, {}
    for mode in ("exact", "fast"):
        head = ("from math import cos, sin, sqrt, tan, tanh\nfrom numba import njit\n"
                "from ballbot.fastsim.irprint import straight_line\n")  # exact mode's IR
        head += (ms.FAST_IMPORT + "\n") if mode == "fast" else ""
        src = ms.model_block(opts, n_l, ms.model_module_text(opts), mode)
        with open(os.path.join(folder, f"block_{mode}.py"), "w", encoding="utf-8") as fh:
            fh.write(head + src + _DRIVERS)
        m = mods[mode] = importlib.import_module(f"block_{mode}")
        px = np.empty(m.N_PX)
        m.prepare_parameters(np.ascontiguousarray(plant.parameters, dtype=float), px)
        d = data[mode] = {"px": px, "pl": np.repeat(px, n_l), "dx": np.empty(n_x * n_l),
                          "W": np.zeros(m.W_ROWS * n_l), "xn": np.empty(n_x)}
        t0 = time.perf_counter()
        m.bench_lanes(xl, np.zeros(3 * n_l), np.zeros(opts.n_q * n_l), d["pl"], d["dx"], d["W"], 1)
        m.bench_step(x[0].copy(), t1, q1, px, 1e-3, 1, d["xn"])
        print(f"math_modes: {mode} model block compiled in {time.perf_counter() - t0:.1f} s",
              file=sys.stderr, flush=True)
    best = {(mode, what): float("inf") for mode in mods for what in ("lanes", "step")}
    zeros_t, zeros_q = np.zeros(3 * n_l), np.zeros(opts.n_q * n_l)
    for _ in range(repeats):
        for mode, m in mods.items():
            d = data[mode]
            t0 = time.perf_counter()
            m.bench_lanes(xl, zeros_t, zeros_q, d["pl"], d["dx"], d["W"], 500)
            best[mode, "lanes"] = min(best[mode, "lanes"], (time.perf_counter() - t0) / 500 / n_l)
            t0 = time.perf_counter()
            m.bench_step(x[0].copy(), t1, q1, d["px"], 1e-3, 2000, d["xn"])
            best[mode, "step"] = min(best[mode, "step"], (time.perf_counter() - t0) / 2000)
    bitwise = {}
    for mode, m in mods.items():
        d = data[mode]
        m.rhs_lanes(xl, zeros_t, zeros_q, d["pl"], d["dx"], d["W"])
        one = np.empty(n_x)
        ok = True
        for j in range(n_l):
            m.rhs_one(np.ascontiguousarray(x[j]), np.zeros(3), q1, d["px"], one)
            ok = ok and bool(np.array_equal(one, d["dx"].reshape(n_x, n_l)[:, j]))
        bitwise[mode] = ok
    sys.path.remove(folder)
    shutil.rmtree(folder, ignore_errors=True)
    return {"yaw_rad": yaw, "repeats": repeats, "load_average_end": os.getloadavg(),
            "lane_evaluation_ns": {mode: best[mode, "lanes"] * 1e9 for mode in mods},
            "rk4_step_ns": {mode: best[mode, "step"] * 1e9 for mode in mods},
            "lanes_equal_rhs_one": bitwise}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    ap.add_argument("--sweep", default="pham-robustness", help="built-in sweep to compare")
    ap.add_argument("--max-runs", type=int, default=200, help="first runs of the sweep")
    ap.add_argument("--kernels", action="store_true",
                    help="only time rhs_lanes and rk4_step_one of both modes (one process)")
    ap.add_argument("--yaw", type=float, default=0.3, help="--kernels: yaw range [rad]")
    ap.add_argument("--repeats", type=int, default=150, help="--kernels: repeats")
    args = ap.parse_args(argv)
    if args.kernels:
        k = kernels(args.yaw, args.repeats)
        print(json.dumps(k, indent=2, default=float))
        return 0
    report = {"machine": {"platform": platform.platform(), "processor": platform.processor(),
                          "load_average": os.getloadavg()},
              "scenarios": scenarios(), "sweep": sweep(args.sweep, args.max_runs)}
    if args.json:
        print(json.dumps(report, indent=2, default=float))
    else:
        for r in report["scenarios"]:
            if "skipped" in r:
                print(f"{r['scenario']:40s} skipped: {r['skipped']}")
            else:
                print(f"{r['scenario']:40s} {r['status'][0]:>8s} {r['status'][1]:>8s} "
                      f"max |dx| {r['max_abs_state_diff']:.2e} (pos {r['max_pos_m']:.1e} m, "
                      f"angles {r['max_angle_rad']:.1e} rad, rates {r['max_rate']:.1e})")
        print(json.dumps(report["sweep"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
