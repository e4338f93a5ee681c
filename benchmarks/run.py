"""Benchmarks of the simulation paths on one scenario (issue 6, section 2). Not a test.

``python benchmarks/run.py [--json] [--quick] [--scaling | --scaling-only]``

One process times, on the same closed loop (3D model of Pham et al.'s ball segway with wheel
inertia and friction, the double-loop controller of the ``pham-balance`` scenario, 2 deg roll and
pitch, 10 s, 1 ms integration steps, 15 ms control):

* ``reference``: the baseline of the issue, built as a user would without this package's code
  generation: ``sympy.lambdify`` (with ``cse=True``) of the 3D model's M(q) and F(q, u, T) from
  :func:`ballbot.models.threed.derive`, ``numpy.linalg.solve`` per evaluation and
  ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-7, atol 1e-9, max_step 1 ms) once per control
  sample, the Python controller between samples;
* ``simulate-rk45``, ``simulate-rk4``: the package's reference simulator;
* ``fast-rk4`` (``simulate_fast``: the whole call and the compiled loop alone), ``fast-rk45``;
* ``batch-N``: ``simulate_batch`` with N rollouts (random initial tilts and yaw) on all cores,
  and on one thread;
* ``[math fast]`` rows: the compiled loop and the batches again in the ``fast`` math mode
  (``math_mode="fast"``: vectorised sin, cos, tanh; ``ballbot.fastsim.vecmath``), timed
  alternately with the exact rows, each with ``speedup_vs_exact`` (the ratio of the two in this
  process) and the largest final-state difference from exact mode;
* ``mujoco RK4``, ``mujoco Euler``: MuJoCo stepped from Python (1 ms; RK4, and MuJoCo's default
  semi-implicit Euler) under the compiled controller, on the equivalent MuJoCo model of
  :mod:`ballbot.crosscheck`, when ``mujoco`` is importable (``pip install
  "ballbot[crosscheck]"``). That model has no friction laws, so these rows run in the
  frictionless block (Pham's robot as published), with the largest state difference from the
  fast path's trajectory over the run.

For each: the real-time factor (simulated time / wall time, per rollout), rollout-steps per second
(a rollout-step is 1 ms of one rollout, whatever the integrator does inside) and the ratio to the
reference path. Then the JIT compile time (a fresh process and model cache) and the time of a
cold and a warm ``ballbot simulate pham-balance --out DIR`` process (with ``--model 3d`` it runs
the compiled loop, so its cold time includes the compile). Wall times are the best of a few
repeats (the machine may be shared); nothing here asserts a time. Progress lines (what is being
timed) go to stderr. Without numba (``pip install "ballbot[fast]"``) the compiled rows are
skipped, with a line saying so. ``--scaling`` adds how cost grows with batch size, horizon,
threads and Dask sweep workers (:mod:`scaling`, beside this script); ``--scaling-only`` runs that
section alone.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from functools import partial
from typing import Any

import numpy as np

STEP = 1e-3
T_FINAL = 10.0
TILT_DEG = 2.0

#: Friction of the benchmark robot: Pham et al. give none (their robot file has zeros), so the
#: friction terms of the full model would vanish; these modest values make them count.
FRICTION = dict(ball_ground_viscous=0.5, ball_ground_coulomb=1.0, ball_body_viscous=0.1,
                ball_body_coulomb=0.05, smoothing_velocity=0.01)


def progress(message: str) -> None:
    """One line on stderr saying what is being timed (the whole run takes minutes)."""
    print(f"benchmark: {message}", file=sys.stderr, flush=True)


def fast_path_missing() -> str | None:
    """Why the compiled rows cannot run here (numba missing), or None."""
    from ballbot.fastsim import FastPathUnavailable, require_numba

    try:
        require_numba()
    except FastPathUnavailable as exc:
        return str(exc)
    return None


def _best(fn: Any, repeats: int) -> tuple[float, Any]:
    best, out = math.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _best_modes(run: Any, repeats: int) -> dict[str, tuple[float, Any]]:
    """Best compiled-loop time (``BatchResult.wall_s``) and last result of ``run(mode)`` per
    math mode, the modes alternating (the machine may be shared: a load change hits both)."""
    best: dict[str, tuple[float, Any]] = {}
    for _ in range(repeats):
        for mode in ("exact", "fast"):
            res = run(mode)
            if mode not in best or res.wall_s < best[mode][0]:
                best[mode] = (res.wall_s, res)
    return best


def _loop(simulate_batch: Any, plant: Any, ctrl: Any, x0: np.ndarray, mode: str,
          **kw: Any) -> Any:
    """The benchmark's rollouts from ``x0`` in math mode ``mode``."""
    return simulate_batch(plant, ctrl, x0=x0, t_final=T_FINAL, math_mode=mode, **kw)


def setup(friction: bool = True) -> dict[str, Any]:
    """Robot, plant, controller and initial state of the benchmark."""
    from ballbot.models.factory import make_plant
    from ballbot.params import Friction
    from ballbot.scenarios import load_scenario, scenario_controller

    scenario = load_scenario("pham-balance").with_model("3d")
    robot = scenario.robot
    if friction:
        robot = dataclasses.replace(robot, friction=Friction(**FRICTION))
        scenario = dataclasses.replace(scenario, robot=robot)
    plant = make_plant(robot, "3d")
    controller = scenario_controller(scenario)  # designed as the scenario says (planar design)
    x0 = np.zeros(10)
    x0[2] = x0[3] = math.radians(TILT_DEG)
    return {"robot": robot, "plant": plant, "controller": controller, "x0": x0,
            "dt": controller.dt, "scenario": scenario}


# --------------------------------------------------------------------------- reference path
def reference_path(s: dict[str, Any], t_final: float) -> dict[str, Any]:
    """solve_ivp (RK45) per control sample on lambdified SymPy M and F."""
    import sympy as sp
    from scipy.integrate import solve_ivp

    from ballbot.controllers.base import ReferenceSample
    from ballbot.models import threed

    plant = s["plant"]
    t0 = time.perf_counter()
    d = threed.derive(plant.options)
    args = (list(d.state), list(d.torque), list(d.params))
    f_m = sp.lambdify(args, d.mass_matrix, modules="numpy", cse=True)
    f_f = sp.lambdify(args, d.forcing, modules="numpy", cse=True)
    build_s = time.perf_counter() - t0
    p = plant.parameters.tolist()
    wt = plant.wheel_speed_matrix.T
    ctrl = s["controller"]
    dt = s["dt"]
    nfev = [0]

    rows: list[np.ndarray] = []

    def run() -> np.ndarray:
        ctrl.reset()
        rows.clear()
        x = s["x0"].copy()
        n = max(1, math.ceil(t_final / dt - 1e-9))
        for k in range(n):
            rows.append(x.copy())
            t_k = k * dt
            t_next = t_final if k == n - 1 else (k + 1) * dt
            u = ctrl.step(t_k, x.copy(), ReferenceSample())
            torque = (wt @ u).tolist()

            def rhs(t: float, xx: np.ndarray, torque: list[float] = torque) -> np.ndarray:
                m = np.asarray(f_m(xx, torque, p), dtype=float)
                f = np.asarray(f_f(xx, torque, p), dtype=float).ravel()
                return np.concatenate([xx[5:], np.linalg.solve(m, f)])

            sol = solve_ivp(rhs, (t_k, t_next), x, method="RK45", rtol=1e-7, atol=1e-9,
                            max_step=STEP)
            nfev[0] += sol.nfev
            x = sol.y[:, -1].copy()
        rows.append(x.copy())
        return x

    wall, _ = _best(run, 1)
    return {"wall_s": wall, "states": np.array(rows), "build_s": build_s,
            "rhs_evaluations": nfev[0]}


# --------------------------------------------------------------------------- MuJoCo
MUJOCO_INTEGRATORS = ("RK4", "Euler")
"""RK4: the integrator of the fast path; Euler (semi-implicit): MuJoCo's default, its fastest."""


def mujoco_path(s: dict[str, Any], t_final: float, repeats: int) -> dict[str, Any]:
    """MuJoCo stepped from Python under the compiled controller (``ballbot.crosscheck``).

    One result per integrator of :data:`MUJOCO_INTEGRATORS`, each the best of ``repeats``
    timings of the stepping loop alone (the model compiles outside it), or why it is skipped.
    """
    from ballbot.crosscheck import MujocoBallbot, simulate_mujoco
    from ballbot.errors import BallbotInputError

    try:
        out: dict[str, Any] = {}
        for integrator in MUJOCO_INTEGRATORS:
            sim = MujocoBallbot(s["robot"], timestep=STEP, integrator=integrator)
            best: Any = None
            for _ in range(repeats):
                res = simulate_mujoco(s["robot"], s["controller"], x0=s["x0"], t_final=t_final,
                                      compiled=True, sim=sim)
                if best is None or res.settings["wall_s"] < best.settings["wall_s"]:
                    best = res
            out[integrator] = best
        return out
    except (ImportError, BallbotInputError) as exc:  # no mujoco, no numba, or friction
        return {"skipped": str(exc)}


# --------------------------------------------------------------------------- processes
def jit_times() -> dict[str, Any]:
    """Model derivation and JIT compile time in a fresh process with a fresh cache, then warm."""
    code = (
        "import runpy, time\n"
        "t0 = time.perf_counter()\n"
        f"setup = runpy.run_path({os.path.abspath(__file__)!r})['setup']\n"
        "from ballbot.fastsim import simulate_fast\n"
        "s = setup(True)\n"
        "t1 = time.perf_counter()\n"
        "simulate_fast(s['plant'], s['controller'], x0=s['x0'], t_final=0.1)\n"
        "t2 = time.perf_counter()\n"
        "simulate_fast(s['plant'], s['controller'], x0=s['x0'], t_final=0.1, integrator='rk45')\n"
        "t3 = time.perf_counter()\n"
        "print(t1 - t0, t2 - t1, t3 - t2)\n"
    )
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, BALLBOT_CACHE_DIR=cache)
        for label in ("cold", "warm"):
            progress(f"timing the JIT compile in a fresh process, {label} cache")
            res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                 text=True, check=True)
            setup_s, rk4_s, rk45_s = (float(v) for v in res.stdout.split())
            out[label] = {"setup_and_model_s": setup_s, "first_rk4_call_s": rk4_s,
                          "first_rk45_call_s": rk45_s}
    return out


def cli_times() -> dict[str, Any]:
    """Whole ``ballbot simulate pham-balance --out DIR`` processes: cold and warm caches."""
    out: dict[str, Any] = {}
    exe = [sys.executable, "-m", "ballbot.cli"]
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, BALLBOT_CACHE_DIR=os.path.join(tmp, "cache"))
        for label, extra in (("cold", []), ("warm", []), ("warm --no-plots", ["--no-plots"]),
                             ("cold --model 3d", ["--model", "3d"]),
                             ("warm --model 3d", ["--model", "3d"])):
            if label == "cold --model 3d":
                env = dict(os.environ, BALLBOT_CACHE_DIR=os.path.join(tmp, "cache3d"))
            progress(f"timing a 'ballbot simulate pham-balance' process ({label})")
            t0 = time.perf_counter()
            subprocess.run(exe + ["simulate", "pham-balance", "--out", os.path.join(tmp, "o"),
                                  *extra], env=env, capture_output=True, check=False)
            out[label + "_s"] = time.perf_counter() - t0
    return out


# --------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    ap.add_argument("--quick", action="store_true",
                    help="skip the slow parts: reference path on 2 s, no JIT/CLI processes")
    ap.add_argument("--sizes", type=int, nargs="*", default=[256, 1024],
                    help="batch sizes (default: 256 1024)")
    ap.add_argument("--repeats", type=int, default=7, help="repeats of the fast timings")
    ap.add_argument("--scaling", action="store_true",
                    help="also how cost grows: batch size, horizon, threads, Dask sweep workers "
                         "(benchmarks/scaling.py; a few minutes more)")
    ap.add_argument("--scaling-only", action="store_true",
                    help="only the --scaling section (with the machine's description)")
    ap.add_argument("--envs", action="store_true",
                    help="add the learning environments' env-steps/s (benchmarks/envs.py)")
    ap.add_argument("--envs-only", action="store_true",
                    help="time only the learning environments")
    ap.add_argument("--mpc", action="store_true",
                    help="add the MPC controllers' solve time per sample against the sample "
                         "period, per horizon (benchmarks/mpc.py; needs the mpc extra)")
    ap.add_argument("--c-step", action="store_true",
                    help="add the exported C controllers' step time (benchmarks/c_step.py; "
                         "needs a C compiler)")
    args = ap.parse_args(argv)
    if args.scaling_only:
        return _scaling_only(args)
    if args.envs_only:
        report = {"environments": _env_section()}
        print(json.dumps(report, indent=2, default=float) if args.json
              else _env_lines(report["environments"]))
        return 0

    from ballbot.fastsim import simulate_batch, simulate_fast
    from ballbot.fastsim.batch import default_threads
    from ballbot.simulation import simulate

    rows: list[dict[str, Any]] = []
    ref_t = 2.0 if args.quick else T_FINAL
    missing = fast_path_missing()
    if missing:
        progress(f"skipping the compiled rows (fast, batch, MuJoCo under the compiled "
                 f"controller, JIT): {missing}")

    def add(path: str, wall: float, sim_s: float, rollouts: int = 1, **extra: Any) -> None:
        steps = rollouts * round(sim_s / STEP)
        rows.append({"path": path, "wall_s": wall, "simulated_s_per_rollout": sim_s,
                     "rollouts": rollouts, "rollout_steps": steps,
                     "real_time_factor": sim_s * rollouts / wall,
                     "rollout_steps_per_s": steps / wall, **extra})

    for friction in (True, False):
        s = setup(friction)
        tag = "" if friction else " [Pham as published: no friction terms]"
        plant, ctrl, x0 = s["plant"], s["controller"], s["x0"]
        if friction:
            progress(f"timing reference (lambdify + solve_ivp per sample), {ref_t:g} s "
                     "simulated")
            ref = reference_path(s, ref_t)
            add("reference (lambdify + solve_ivp per sample)", ref["wall_s"], ref_t,
                build_s=ref["build_s"], rhs_evaluations=ref["rhs_evaluations"])
            progress(f"timing simulate rk45 (the package's Python loop), {T_FINAL:g} s")
            wall, _ = _best(partial(simulate, plant, ctrl, x0=x0, t_final=T_FINAL,
                                    integrator="rk45"), 1)
            add("simulate rk45 (package, rtol 1e-7)", wall, T_FINAL)
            progress(f"timing simulate rk4 (the package's Python loop), {T_FINAL:g} s")
            wall, res_rk4 = _best(partial(simulate, plant, ctrl, x0=x0, t_final=T_FINAL,
                                          integrator="rk4", rk4_substeps=15), 1)
            add("simulate rk4 (package, 1 ms)", wall, T_FINAL)
        if missing:
            rows.append({"path": "fast, batch and MuJoCo rows" + tag, "skipped": missing})
            continue
        progress("compiling or loading the fast loop" + tag)
        simulate_fast(plant, ctrl, x0=x0, t_final=0.1)  # compile or load the kernel
        progress(f"timing fast rk4 (simulate_fast, {args.repeats} repeats)" + tag)
        wall, fast = _best(partial(simulate_fast, plant, ctrl, x0=x0, t_final=T_FINAL),
                           args.repeats)
        add("fast rk4, simulate_fast call" + tag, wall, T_FINAL)
        simulate_fast(plant, ctrl, x0=x0, t_final=0.1, math_mode="fast")
        walls = _best_modes(partial(_loop, simulate_batch, plant, ctrl, x0, parallel=False),
                            args.repeats)
        add("fast rk4, compiled loop only" + tag, walls["exact"][0], T_FINAL)
        exact_row = rows[-1]
        add("fast rk4, compiled loop only [math fast]" + tag, walls["fast"][0], T_FINAL,
            speedup_vs_exact=walls["exact"][0] / walls["fast"][0],
            max_abs_x_end_diff_vs_exact=float(np.max(np.abs(walls["fast"][1].x_end
                                                            - walls["exact"][1].x_end))))
        rows.append(rows.pop(-2))  # the exact row last, as the rows below expect
        assert rows[-1] is exact_row
        if friction:
            # the trajectories at the control samples: RK4 vs RK4 (rounding) and vs the
            # error-controlled reference path (the integration error of RK4 at 1 ms)
            rows[-1]["max_abs_state_diff_vs_simulate_rk4"] = float(
                np.max(np.abs(fast.states - res_rk4.states)))
            m = ref["states"].shape[0] - 1  # the samples (the last row is the end time)
            rows[-1]["max_abs_state_diff_vs_reference_path"] = float(
                np.max(np.abs(fast.states[:m] - ref["states"][:m])))
            progress("timing fast rk45 (compiling or loading it first)")
            simulate_fast(plant, ctrl, x0=x0, t_final=0.1, integrator="rk45")
            wall, _ = _best(partial(simulate_fast, plant, ctrl, x0=x0, t_final=T_FINAL,
                                    integrator="rk45"), args.repeats)
            add("fast rk45 (rtol 1e-7), simulate_fast call", wall, T_FINAL)
        rng = np.random.default_rng(0)
        for n in args.sizes:
            xs = np.zeros((n, 10))
            xs[:, 2:4] = np.radians(rng.uniform(-3.0, 3.0, (n, 2)))
            xs[:, 4] = rng.uniform(-math.pi, math.pi, n)
            simulate_batch(plant, ctrl, x0=xs[:32], t_final=0.1)
            simulate_batch(plant, ctrl, x0=xs[:32], t_final=0.1, math_mode="fast")
            for threads in (default_threads(), 1):
                progress(f"timing batch N={n} on {threads} thread(s), exact and fast math"
                         + tag)
                walls = _best_modes(partial(_loop, simulate_batch, plant, ctrl, xs,
                                            threads=threads), max(1, args.repeats // 2))
                label = f"batch N={n}, {threads} thread{'s' if threads > 1 else ''}"
                add(label + tag, walls["exact"][0], T_FINAL, rollouts=n)
                add(label + " [math fast]" + tag, walls["fast"][0], T_FINAL, rollouts=n,
                    speedup_vs_exact=walls["exact"][0] / walls["fast"][0],
                    max_abs_x_end_diff_vs_exact=float(np.max(np.abs(
                        walls["fast"][1].x_end - walls["exact"][1].x_end))))
        if not friction:  # the MuJoCo model is the frictionless robot (ballbot.crosscheck)
            progress("timing MuJoCo (RK4 and Euler), when it is installed" + tag)
            mj = mujoco_path(s, T_FINAL, max(2, args.repeats // 2))
            if "skipped" in mj:
                rows.append({"path": "mujoco (Python stepping, compiled controller)" + tag,
                             "skipped": mj["skipped"]})
            for integrator, res in mj.items():
                if integrator == "skipped":
                    continue
                m = min(res.states.shape[0], fast.states.shape[0])  # shorter if it fell
                diff = np.abs(res.states[:m] - fast.states[:m])
                add(f"mujoco {integrator}, Python stepping, compiled controller" + tag,
                    res.settings["wall_s"], T_FINAL, status=res.status,
                    mujoco_version=res.settings["mujoco_version"],
                    max_abs_state_diff_vs_fast=float(diff.max()),
                    max_abs_diff_vs_fast_position_m=float(diff[:, 0:2].max()),
                    max_abs_diff_vs_fast_angles_rad=float(diff[:, 2:5].max()),
                    max_abs_diff_vs_fast_rates=float(diff[:, 5:].max()))

    ref_rate = rows[0]["rollout_steps_per_s"]
    for r in rows:
        if "rollout_steps_per_s" in r:
            r["ratio_to_reference"] = r["rollout_steps_per_s"] / ref_rate
    report: dict[str, Any] = {
        "machine": {"python": platform.python_version(), "platform": platform.platform(),
                    "processor": platform.processor(), "cores": default_threads(),
                    "load_average": os.getloadavg()},
        "scenario": {"robot": "pham-ball-segway (+ friction, see FRICTION)", "model": "3d",
                     "controller": "pham-double-loop (pham-balance)", "tilt_deg": TILT_DEG,
                     "t_final_s": T_FINAL, "step_s": STEP, "control_dt_s": 0.015,
                     "friction": FRICTION},
        "results": rows,
    }
    report["single_rollout_vs_mujoco"] = _vs_mujoco(rows)
    if not args.quick:
        report["jit"] = {"skipped": missing} if missing else jit_times()
        report["cli"] = cli_times()
    if args.scaling:
        report["scaling"] = _scaling(missing, args.repeats)
    if args.envs:
        report["environments"] = {"skipped": missing} if missing else _env_section()
    if args.mpc:
        report["mpc"] = _beside("mpc", lambda m: m.run([10, 25, 50, 75, 100], args.quick))
    if args.c_step:
        report["c_step"] = _beside("c_step", lambda m: m.rows(progress=progress))
    if args.json:
        print(json.dumps(report, indent=2, default=float))
    else:
        _print(report)
    return 0


def _scaling(missing: str | None, repeats: int) -> dict[str, Any]:
    """The --scaling section (benchmarks/scaling.py), or why it is skipped."""
    if missing:
        return {"skipped": missing}
    from scaling import scaling  # benchmarks/scaling.py, beside this script

    return scaling(setup(True), max(1, repeats // 2), progress)


def _scaling_only(args: argparse.Namespace) -> int:
    from ballbot.fastsim.batch import default_threads

    load_start = os.getloadavg()
    report = {"machine": {"python": platform.python_version(), "platform": platform.platform(),
                          "processor": platform.processor(), "cores": default_threads(),
                          "load_average_start": load_start},
              "scaling": _scaling(fast_path_missing(), args.repeats)}
    report["machine"]["load_average_end"] = os.getloadavg()
    if args.json:
        print(json.dumps(report, indent=2, default=float))
    else:
        print(f"machine: {report['machine']}")
        _print_scaling(report["scaling"])
    return 0


def _print_scaling(sc: dict[str, Any]) -> None:
    if "skipped" in sc:
        print(f"scaling: skipped: {sc['skipped']}")
        return
    from scaling import print_scaling

    print_scaling(sc)


def _print(report: dict[str, Any]) -> None:
    print(f"machine: {report['machine']}")
    print(f"{'path':<62} {'RTF':>10} {'steps/s':>12} {'x ref':>9}")
    for r in report["results"]:
        if "skipped" in r:
            print(f"{r['path']:<62} skipped: {r['skipped']}")
            continue
        print(f"{r['path']:<62} {r['real_time_factor']:>10.1f} "
              f"{r['rollout_steps_per_s']:>12.3g} {r['ratio_to_reference']:>9.1f}")
        if "max_abs_state_diff_vs_fast" in r:
            print(f"{'':<4}vs fast rk4: max |dx| {r['max_abs_diff_vs_fast_position_m']:.1e} m, "
                  f"{r['max_abs_diff_vs_fast_angles_rad']:.1e} rad, "
                  f"{r['max_abs_diff_vs_fast_rates']:.1e} rad/s or m/s; status {r['status']}")
    if "environments" in report:
        print("environments (env-steps/s):")
        print(_env_lines(report["environments"]))
    for key in ("mpc", "c_step"):
        section = report.get(key)
        for row in [section] if isinstance(section, dict) else section or []:
            print(f"{key}: {json.dumps(row, default=float)}")
    for key in ("single_rollout_vs_mujoco", "jit", "cli"):
        if report.get(key):
            print(f"{key}: {json.dumps(report[key])}")
    if "scaling" in report:
        _print_scaling(report["scaling"])


def _env_section() -> dict[str, Any]:
    """The learning environments' env-steps per second (benchmarks/envs.py)."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from envs import env_throughput

    progress("timing the learning environments (single, vector 16/256/4096, MuJoCo env)")
    return env_throughput()


def _beside(module: str, measure: Any) -> Any:
    """``measure(module)`` for a benchmark script beside this one, or why it is skipped."""
    import importlib

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    progress(f"benchmarks/{module}.py")
    from ballbot.errors import BallbotInputError

    try:
        return measure(importlib.import_module(module))
    except (ImportError, BallbotInputError) as exc:  # an extra or a compiler missing: go on
        return {"skipped": f"{module}: {exc}"}


def _env_lines(section: dict[str, Any]) -> str:
    lines = []
    for k, v in section.items():
        if isinstance(v, dict):  # the ratios
            lines += [f"{rk:<60} {rv:.1f}" for rk, rv in v.items()]
        else:
            lines.append(f"{k:<60} {v:,.0f}" if isinstance(v, float) else f"{k:<60} {v}")
    return "\n".join(lines)


def _vs_mujoco(rows: list[dict[str, Any]]) -> dict[str, float]:
    """Single-rollout fast-path rates over the fastest MuJoCo row of the run (the issue's
    target: >= 10); empty when MuJoCo did not run."""
    mj = [r["rollout_steps_per_s"] for r in rows
          if r["path"].startswith("mujoco") and "rollout_steps_per_s" in r]
    if not mj:
        return {}
    return {r["path"]: r["rollout_steps_per_s"] / max(mj) for r in rows
            if r["path"].startswith("fast ") and r.get("rollouts") == 1}


if __name__ == "__main__":
    sys.exit(main())
