"""Time one ``step`` of each built-in controller's C export beside its Python step. Not a test.

``python benchmarks/c_step.py [--json] [--samples N]`` (also a section of ``benchmarks/run.py``)

For each exportable built-in controller, the library ``ballbot export-c`` writes is compiled with
a small C harness (``-O2``, the export's flags) that calls ``step`` N times on measurements that
change every call (a fixed pseudo-random walk around upright) and times every call with
``clock_gettime(CLOCK_MONOTONIC)``; it reports the median and the worst call in ns and the
timer's own cost (an empty pair of clock reads), which the numbers include. Beside it: the
Python step of the same law (``LawController.step``, µs, median of the same number of calls),
and the ratio of the C median and worst to the robot's sample period. Needs a C compiler.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

CASES = (
    ("pham-double-loop", "pham-ball-segway", {}),
    ("lqr", "pham-ball-segway", {}),
    ("zhou-multiloop", "zhou-hong-ballbot", {}),
    ("lotfiani-ctm", "lotfiani-cmu-ballbot", {}),
    ("lotfiani-smc", "lotfiani-cmu-ballbot", {}),
)

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "ballbot_controller.h"

#define N_MAX 1000000
static double times[N_MAX];

static double now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    long n = argc > 1 ? atol(argv[1]) : 100000, k, i;
    unsigned long s = 12345UL;
    ballbot_controller_measurement m;
    ballbot_controller_reference r;
    ballbot_controller_command c;
    typedef ballbot_controller_real real;
    real *mv = (real *)&m, *rv = (real *)&r;
    double sink = 0.0, overhead;
    if (n > N_MAX) n = N_MAX;
    for (i = 0; i < BALLBOT_CONTROLLER_N_MEASUREMENT; ++i) mv[i] = 0;
    for (i = 0; i < BALLBOT_CONTROLLER_N_REFERENCE; ++i) rv[i] = 0;
    ballbot_controller_init();
    for (k = 0; k < n; ++k) {
        for (i = 0; i < BALLBOT_CONTROLLER_N_MEASUREMENT; ++i) {
            s = s * 6364136223846793005UL + 1442695040888963407UL;
            mv[i] = (real)(0.999 * mv[i]
                           + 1e-3 * ((double)(s >> 11) / 9007199254740992.0 - 0.5));
        }
        {
            double t0 = now_ns();
            ballbot_controller_step(&m, &r, &c);
            times[k] = now_ns() - t0;
        }
        sink += *(real *)&c;
    }
    qsort(times, (size_t)n, sizeof(double), cmp);
    {
        double t0 = now_ns(), t1 = now_ns();
        overhead = t1 - t0;
    }
    printf("%.1f %.1f %.1f %g\n", times[n / 2], times[n - 1], overhead, sink);
    return 0;
}
"""


def time_c_step(controller: Any, samples: int, build: Path) -> dict[str, float]:
    """Median and worst ns of the controller's C ``step`` (compiled with the harness)."""
    from ballbot.targets.c import C_FLAGS
    from ballbot.targets.sil import export_c, find_compiler

    export_c(controller, build)
    (build / "harness.c").write_text(HARNESS)
    exe = build / "harness"
    cc = find_compiler()
    flags = [f for f in C_FLAGS if f != "-pedantic"]  # the harness, not the export, uses POSIX
    subprocess.run([*cc.split(), *flags, "-O2", "-o", str(exe), str(build / "harness.c"),
                    str(build / "ballbot_controller.c"), "-lm"], check=True,
                   capture_output=True, text=True)
    out = subprocess.run([str(exe), str(samples)], check=True, capture_output=True,
                         text=True).stdout.split()
    return {"c_median_ns": float(out[0]), "c_worst_ns": float(out[1]),
            "timer_overhead_ns": float(out[2])}


def time_python_step(controller: Any, samples: int) -> float:
    """Median µs of the Python ``step`` (the law's Python target)."""
    from ballbot.controllers.base import ReferenceSample

    rng = np.random.default_rng(0)
    y = np.zeros(controller.definition.n_y)
    ref = ReferenceSample()
    controller.reset()
    times = np.empty(samples)
    for k in range(samples):
        y = 0.999 * y + 1e-3 * rng.uniform(-0.5, 0.5, size=y.shape)
        t0 = time.perf_counter()
        controller.step(0.0, y, ref)
        times[k] = time.perf_counter() - t0
    return float(np.median(times)) * 1e6


def rows(samples: int = 100_000, python_samples: int = 2_000,
         progress: Any = None) -> list[dict[str, Any]]:
    """One row per exportable built-in controller (skips the ones that do not export)."""
    import ballbot as bb
    from ballbot.targets.sil import NotExportable

    out = []
    for kind, robot, params in CASES:
        if progress:
            progress(f"C step of {kind} ({robot})")
        ctrl = bb.make_controller(robot, kind, params=params or None)
        with tempfile.TemporaryDirectory() as tmp:
            try:
                c = time_c_step(ctrl, samples, Path(tmp))
            except NotExportable as exc:
                out.append({"controller": kind, "robot": robot, "skipped": str(exc)})
                continue
        py = time_python_step(ctrl, python_samples)
        period_ns = ctrl.dt * 1e9
        out.append({"controller": kind, "robot": robot, "sample_time_s": ctrl.dt, **c,
                    "python_median_us": py,
                    "python_over_c": py * 1e3 / c["c_median_ns"],
                    "c_median_over_period": c["c_median_ns"] / period_ns,
                    "c_worst_over_period": c["c_worst_ns"] / period_ns})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    ap.add_argument("--samples", type=int, default=100_000, help="C steps timed per controller")
    args = ap.parse_args(argv)
    table = rows(args.samples, progress=lambda m: print(f"benchmark: {m}", file=sys.stderr))
    if args.json:
        print(json.dumps(table, indent=2))
        return 0
    for r in table:
        if "skipped" in r:
            print(f"{r['controller']:<18} skipped: {r['skipped']}")
            continue
        print(f"{r['controller']:<18} C median {r['c_median_ns']:8.0f} ns, worst "
              f"{r['c_worst_ns']:9.0f} ns (timer {r['timer_overhead_ns']:.0f} ns); Python "
              f"{r['python_median_us']:7.1f} us ({r['python_over_c']:.0f}x); C median / "
              f"sample period {r['c_median_over_period']:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
