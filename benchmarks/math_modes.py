"""What the compiled loop's fast math mode changes in whole rollouts (issue 15). Not a test.

``python benchmarks/math_modes.py [--json] [--sweep NAME] [--max-runs N]``

Runs every built-in scenario that the compiled loop runs (``fast_plan``; on its 3D model: the
scenarios' own, or ``with_model("3d")`` for the planar ones, which then run the 3D robot), and
the runs of a built-in sweep through the compiled sweep backend, once in ``exact`` mode (libm)
and once in ``fast`` mode (``ballbot.fastsim.vecmath``), and reports per scenario the status of
both and the largest difference of the recorded states (positions [m], angles [rad], rates) over
the run, and over the sweep the largest difference and the runs whose status differs. The first
call of each mode and law compiles a kernel module (tens of seconds each).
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    ap.add_argument("--sweep", default="pham-robustness", help="built-in sweep to compare")
    ap.add_argument("--max-runs", type=int, default=200, help="first runs of the sweep")
    args = ap.parse_args(argv)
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
