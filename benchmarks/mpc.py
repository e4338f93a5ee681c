"""Solve time per sample of the MPC controllers against the sample period, per horizon. Not a test.

``python benchmarks/mpc.py [--json] [--horizons 10 25 50 75 100] [--quick]``

For each horizon N the closed-loop run of the ``mpc-speed-limit`` scenario's move (Pham's ball
segway on the 3D model, 1 m step at 0.5 s, 0.3 m/s soft speed limit, 10 ms sampling unless the
row says otherwise) is simulated with the linear MPC, with each QP solver (DAQP on the condensed
QP, OSQP on the sparse one), and the nonlinear MPC (real-time iteration and converged SQP, 20 ms,
from a 15 deg pitch). Each row gives the median, the 99th percentile and the worst of the
solver's time per sample (``mpc_solve_time``) and of the whole controller step
(``mpc_step_time``: preview, frames, the model's linearisation for the NMPC, the QP), in ms, and
the worst step as a fraction of the sample period. Wall-clock times on this machine, one process,
other work on the machine included; the first sample (cold start) is in the worst case.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np


def _row(label: str, result: Any, dt: float) -> dict[str, Any]:
    s = result.signals
    out: dict[str, Any] = {"case": label, "sample_time_ms": dt * 1e3, "status": result.status,
                           "samples": int(len(result.time) - 1),
                           "fallbacks": int(np.sum(s["mpc_fallback"][:-1]))}
    for key in ("solve", "step"):
        t = s[f"mpc_{key}_time"][:-1] * 1e3
        out[f"{key}_median_ms"] = float(np.median(t))
        out[f"{key}_p99_ms"] = float(np.percentile(t, 99))
        out[f"{key}_worst_ms"] = float(np.max(t))
    out["worst_step_over_period"] = out["step_worst_ms"] / (dt * 1e3)
    return out


def run(horizons: list[int], quick: bool) -> list[dict[str, Any]]:
    """The rows of the table."""
    import ballbot as bb

    robot = bb.load_robot("pham-ball-segway")
    plant = bb.make_plant(robot, "3d")
    ref = bb.Step(target=(1.0, 0.0), time=0.5)
    t_final = 2.0 if quick else 4.0
    rows = []
    for solver in ("daqp", "osqp"):
        for n in horizons:
            dt = 0.01
            ctrl = bb.make_controller(robot, "mpc", dt=dt, params={
                "horizon": n, "speed_max": 0.3, "solver": {"name": solver}})
            ctrl.attach_reference(ref)
            r = bb.simulate(plant, ctrl, x0=np.zeros(10), t_final=t_final, reference=ref)
            rows.append(_row(f"mpc {solver} N={n}", r, dt))
    x0 = np.zeros(10)
    x0[3] = np.radians(15.0)
    for variant in ("rti", "converged"):
        for n in ((10, 25) if quick else (10, 25, 50)):
            dt = 0.02
            ctrl = bb.make_controller(robot, "nmpc", dt=dt,
                                      params={"horizon": n, "variant": variant})
            r = bb.simulate(plant, ctrl, x0=x0, t_final=1.0 if quick else 2.0)
            rows.append(_row(f"nmpc {variant} N={n}", r, dt))
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", action="store_true", help="one JSON document")
    p.add_argument("--horizons", type=int, nargs="+", default=[10, 25, 50, 75, 100])
    p.add_argument("--quick", action="store_true", help="shorter runs, fewer NMPC horizons")
    args = p.parse_args(argv)
    rows = run(args.horizons, args.quick)
    if args.json:
        json.dump(rows, sys.stdout, indent=2)
        print()
        return 0
    print(f"{'case':<22} {'dt ms':>5} {'solve med':>9} {'p99':>7} {'worst':>7} "
          f"{'step med':>8} {'p99':>7} {'worst':>7} {'worst/dt':>8} {'fallb':>5}")
    for r in rows:
        print(f"{r['case']:<22} {r['sample_time_ms']:5.0f} {r['solve_median_ms']:9.3f} "
              f"{r['solve_p99_ms']:7.3f} {r['solve_worst_ms']:7.2f} {r['step_median_ms']:8.3f} "
              f"{r['step_p99_ms']:7.3f} {r['step_worst_ms']:7.2f} "
              f"{r['worst_step_over_period']:8.2f} {r['fallbacks']:5d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
