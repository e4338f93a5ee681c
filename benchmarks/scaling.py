"""How cost grows (issue 15, part 4): ``python benchmarks/run.py --scaling``. Not a test.

On the benchmark's closed loop with friction (``run.setup(True)``: the full 3D model of Pham's
robot, the double-loop controller, random tilts within 3 deg and random yaw), rollout-steps per
second (one rollout-step = 1 ms of one rollout) of :func:`ballbot.fastsim.simulate_batch`

* against the batch size N (1 to 4,096) at a 1 s horizon, on 1 and 2 threads;
* against the horizon (1 s to 1,000 s) at an N chosen so that one point takes a few seconds
  at most (:data:`HORIZONS`), on 1 and 2 threads;

each as the compiled loop's own time (``wall_s`` of the result) and as the whole call (the
batch's preparation and the result arrays included), best of ``repeats``. Then the sweep
throughput, runs/s and rollout-steps/s, of a Monte Carlo sweep (``pham-robustness``: 10 s
runs, both controllers, the ``fast`` backend) run by :func:`ballbot.sweep.run_sweep` through a
Dask ``LocalCluster`` of 1 and 2 worker processes (one thread each), timed from submission to
the summary written, after a warm-up sweep on the same cluster (numba's cache loaded in each
worker); the cluster's start is not timed.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
import time
from typing import Any

import numpy as np

SIZES = (1, 4, 16, 64, 256, 1024, 4096)
"""Batch sizes of the N sweep."""

SIZE_HORIZON_S = 1.0
"""Horizon of the N sweep [s]."""

HORIZONS = ((1.0, 1024), (10.0, 256), (100.0, 32), (1000.0, 4))
"""(horizon [s], N) of the horizon sweep: about 1e6 to 4e6 rollout-steps a point."""

THREADS = (1, 2)

SWEEP = "pham-robustness"
SWEEP_RUNS = 60
"""Samples per controller of the timed sweep (x 2 controllers, 10 s each)."""

SWEEP_WORKERS = (1, 2)


def _batch_point(s: dict[str, Any], n: int, horizon: float, threads: int, repeats: int,
                 rng: np.random.Generator) -> dict[str, Any]:
    from ballbot.fastsim import simulate_batch

    xs = np.zeros((n, 10))
    xs[:, 2:4] = np.radians(rng.uniform(-3.0, 3.0, (n, 2)))
    xs[:, 4] = rng.uniform(-math.pi, math.pi, n)
    steps = n * round(horizon / 1e-3)
    loop, call = math.inf, math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = simulate_batch(s["plant"], s["controller"], x0=xs, t_final=horizon,
                             threads=threads)
        call = min(call, time.perf_counter() - t0)
        loop = min(loop, res.wall_s)
    return {"n": n, "horizon_s": horizon, "threads": threads, "rollout_steps": steps,
            "loop_wall_s": loop, "call_wall_s": call, "rollout_steps_per_s": steps / loop,
            "call_rollout_steps_per_s": steps / call}


def batch_scaling(s: dict[str, Any], repeats: int, progress: Any) -> dict[str, list]:
    """The N sweep and the horizon sweep of :func:`ballbot.fastsim.simulate_batch`."""
    from ballbot.fastsim import simulate_batch

    simulate_batch(s["plant"], s["controller"], x0=s["x0"][None, :], t_final=0.1)  # compile
    rng = np.random.default_rng(15)
    sizes, horizons = [], []
    for threads in THREADS:
        for n in SIZES:
            progress(f"scaling: batch N={n}, {SIZE_HORIZON_S:g} s, {threads} thread(s)")
            sizes.append(_batch_point(s, n, SIZE_HORIZON_S, threads, repeats, rng))
        for horizon, n in HORIZONS:
            progress(f"scaling: batch N={n}, {horizon:g} s, {threads} thread(s)")
            horizons.append(_batch_point(s, n, horizon, threads,
                                         repeats if horizon < 1000.0 else min(repeats, 2),
                                         rng))
    return {"batch_size": sizes, "horizon": horizons}


def sweep_scaling(progress: Any) -> list[dict[str, Any]] | dict[str, str]:
    """Runs/s of a sweep through Dask with 1 and 2 local workers, or why it is skipped."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:
        return {"skipped": f"needs dask.distributed (pip install 'ballbot[sweep]'): {exc}"}
    from ballbot.sweep import load_sweep, run_sweep

    spec = load_sweep(SWEEP)
    spec = dataclasses.replace(spec, runs=SWEEP_RUNS, spec_hash=spec.spec_hash + "-scaling")
    duration = float(spec.base.duration)
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for workers in SWEEP_WORKERS:
            progress(f"scaling: sweep {SWEEP}, {spec.n_runs} runs, Dask, {workers} worker(s)")
            with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster, Client(cluster) as client:
                # warm-up: each worker loads the compiled kernel from numba's cache
                run_sweep(spec, os.path.join(tmp, f"warm-{workers}"), client=client,
                          backend="fast", progress=False, plots=False, max_runs=4 * workers)
                t0 = time.perf_counter()
                summary = run_sweep(spec, os.path.join(tmp, f"timed-{workers}"), client=client,
                                    backend="fast", progress=False, plots=False)
                wall = time.perf_counter() - t0
            runs = int(summary["runs_new"])
            steps = runs * round(duration / 1e-3)
            out.append({"workers": workers, "runs": runs, "run_duration_s": duration,
                        "wall_s": wall, "runs_per_s": runs / wall,
                        "rollout_steps_per_s": steps / wall, "backend": summary.get("backend")})
    return out


def scaling(s: dict[str, Any], repeats: int, progress: Any) -> dict[str, Any]:
    """The whole scaling section of the benchmark report."""
    return {"model": "3d with friction (run.FRICTION), pham-balance controller",
            **batch_scaling(s, repeats, progress), "sweep": sweep_scaling(progress)}


def print_scaling(sc: dict[str, Any]) -> None:
    """The scaling section as text tables."""
    print(f"scaling ({sc['model']}): rollout-steps/s, compiled loop (whole call)")
    for key, label in (("batch_size", "N"), ("horizon", "horizon")):
        rows = sc[key]
        print(f"  {'N':>5} {'horizon s':>9} " + " ".join(
            f"{f'{t} thread(s)':>24}" for t in THREADS))
        points = sorted({(r["n"], r["horizon_s"]) for r in rows},
                        key=lambda p: (p[1], p[0]) if label == "horizon" else p)
        for n, h in points:
            cells = []
            for t in THREADS:
                r = next(r for r in rows if (r["n"], r["horizon_s"], r["threads"]) == (n, h, t))
                loop, call = r["rollout_steps_per_s"], r["call_rollout_steps_per_s"]
                cells.append(f"{loop:>11.3g} ({call:>9.3g})")
            print(f"  {n:>5} {h:>9g} " + " ".join(f"{c:>24}" for c in cells))
    sw = sc["sweep"]
    if isinstance(sw, dict):
        print(f"  sweep: skipped: {sw['skipped']}")
        return
    for r in sw:
        print(f"  sweep {SWEEP}, Dask, {r['workers']} worker(s): {r['runs']} runs of "
              f"{r['run_duration_s']:g} s in {r['wall_s']:.2f} s: {r['runs_per_s']:.1f} runs/s, "
              f"{r['rollout_steps_per_s']:.3g} rollout-steps/s")
