"""Many rollouts of the compiled closed loop at once: batch Monte Carlo for sweeps.

:func:`simulate_batch` runs N rollouts of the 3D model under linear controllers or Lotfiani's
CTM and SMC controllers (one kind per batch), each with its own initial state, robot parameters,
controller and disturbances, and returns arrays
(:class:`BatchResult`): status, end time, final state, peak tilt, peak torque and, optionally,
the full trajectories at the control rate.

How it runs. Rollouts that share a time grid (the same disturbance start and end times) are
integrated in lock-step in blocks of :data:`~ballbot.fastsim.compiled.LANES`, with the model's
arithmetic vectorised across the block (see :mod:`ballbot.fastsim.compiled`); the blocks run in
parallel on all cores, on a thread pool that hands out one block at a time (the compiled
functions release the GIL; a numba ``prange`` driver would add 11 s of cold compilation and a
threading-layer dependency for the same scaling). A group too small for a block runs its
rollouts one by one. RK45 rollouts (adaptive steps, no common grid) run one per task, in
parallel. Every rollout gives bit for bit the numbers it gives alone
(:func:`~ballbot.fastsim.compiled.simulate_fast`): the block is arithmetic on independent lanes,
in the same order as the single-rollout code (tested).

Shared across the batch: the sample period, the end time, the reference, the fall limit and the
model structure (``ball_spin``, friction on or off). Per rollout: ``x0``, robot parameters
(``robots`` or ``parameters``), controllers (``controllers``), disturbances, torque limits,
sensor models, computation delays and noise seeds (:mod:`ballbot.fastsim.sensors`).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ballbot.controllers.base import reference_vector
from ballbot.errors import BallbotInputError
from ballbot.fastsim.compiled import (
    LANES,
    STATUS_NAMES,
    check_plant,
    load_kernel,
    require_numba,
    rk4_substeps_for,
)
from ballbot.fastsim.linear_controller import (
    N_R,
    LinearController,
    kernel_arrays,
    to_linear_controller,
)
from ballbot.fastsim.lotfiani import FIELDS as LOTFIANI_FIELDS
from ballbot.fastsim.lotfiani import LotfianiForm, is_lotfiani, to_lotfiani_form
from ballbot.fastsim.sensors import prepare_hardware
from ballbot.models.states import N_X, STATE_NAMES
from ballbot.simulation.disturbances import breakpoints
from ballbot.simulation.grid import time_grid

INTEGRATORS = ("rk4", "rk45")
"""Integrators of the compiled loop."""

_SINGLE_COST = 3.0
"""Cost of a lone rollout relative to one lane of a vectorised block (measured, rounded)."""


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Outcome of N rollouts (arrays over runs; SI units).

    Attributes
    ----------
    status : ndarray of int, shape (N,)
        Index into :data:`~ballbot.fastsim.compiled.STATUS_NAMES` (0 ok, 1 fell, 2 diverged,
        3 failed).
    t_end : ndarray, shape (N,)
        Time each run ended [s].
    x_end : ndarray, shape (N, n_x)
        State at ``t_end``.
    peak_tilt : ndarray, shape (N,)
        Largest tilt ``arccos(cos(phi) cos(theta))`` over the integration steps [rad].
    max_torque : ndarray, shape (N,)
        Largest |applied actuator torque| [N m].
    n_steps : ndarray of int, shape (N,)
        Integration steps taken (accepted steps for RK45).
    time, states, inputs, commanded_inputs : ndarray or None
        With ``record``: shapes (N, R), (N, R, n_x), (N, R, n_u), (N, R, n_u): rows at every
        controller sample and at ``t_end``, as :class:`~ballbot.simulation.SimResult`; rows
        past ``n_rows`` are NaN.
    signals : ndarray or None
        With ``record`` and sensors or a delay: shape (N, R, 10 + 4 n_u + 1), per row what the
        controller received (10), the wheel angles, wheel speeds, estimated wheel speeds and
        encoder readings (n_u each) and the limit flag; :meth:`result` names them as the
        reference does (``<state>_meas``, ``wheel_angle_i``, ...). NaN for runs without them.
    n_rows : ndarray of int, shape (N,)
        Recorded rows of each run.
    wall_s : float
        Time spent in the compiled loop [s] (excluding preparation).
    settings : dict
        Sample period, integrator and its settings, limits.
    """

    status: np.ndarray
    t_end: np.ndarray
    x_end: np.ndarray
    peak_tilt: np.ndarray
    max_torque: np.ndarray
    n_steps: np.ndarray
    n_rows: np.ndarray
    time: np.ndarray | None = None
    states: np.ndarray | None = None
    inputs: np.ndarray | None = None
    commanded_inputs: np.ndarray | None = None
    signals: np.ndarray | None = None
    wall_s: float = 0.0
    settings: dict[str, Any] = field(default_factory=dict)
    _context: dict[str, Any] = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return int(self.status.shape[0])

    @property
    def status_names(self) -> np.ndarray:
        """Status of each run as a string (``ok``, ``fell``, ``diverged``, ``failed``)."""
        return np.array(STATUS_NAMES, dtype=object)[self.status]

    @property
    def rollout_steps(self) -> int:
        """Total integration steps of all runs."""
        return int(np.sum(self.n_steps))

    def columns(self) -> dict[str, np.ndarray]:
        """One array per result column, for tables and sweeps (angles in degrees)."""
        x = self.x_end
        from ballbot.models.states import IX

        return {
            "status": self.status_names,
            "t_end_s": self.t_end,
            "peak_tilt_deg": np.degrees(self.peak_tilt),
            "max_motor_torque_Nm": self.max_torque,
            "final_tilt_deg": np.degrees(np.arccos(np.clip(
                np.cos(x[:, IX["phi"]]) * np.cos(x[:, IX["theta"]]), -1.0, 1.0))),
            "final_x_m": x[:, IX["x"]],
            "final_y_m": x[:, IX["y"]],
            "n_steps": self.n_steps,
        }

    def result(self, i: int) -> Any:
        """Run ``i`` as a :class:`~ballbot.simulation.SimResult` (needs ``record``)."""
        from ballbot.simulation.disturbances import describe
        from ballbot.simulation.result import SimResult, tilt_angle

        if self.time is None or self.states is None:
            raise BallbotInputError("run the batch with record=True to get full results")
        c = self._context
        n = int(self.n_rows[i])
        t = self.time[i, :n]
        states = self.states[i, :n]
        u = self.inputs[i, :n]
        uc = self.commanded_inputs[i, :n]
        ref = c["reference"]
        # rows at the controller samples reuse the samples taken for the run; others (the end)
        # sample the reference now
        a, b = c["interval_range"][i]
        k = np.arange(n)
        grid = c["interval_t0"]
        at_sample = (k < b - a) & (t == grid[np.minimum(a + k, b - 1)])
        refs = np.empty((n, 6))
        refs[at_sample] = c["refs"][a + k[at_sample]]
        for j in np.flatnonzero(~at_sample):
            refs[j] = reference_vector(ref.sample(float(t[j])))
        status = STATUS_NAMES[int(self.status[i])]
        t_end = float(self.t_end[i])
        if status == "ok":
            reason = f"reached t_final = {c['t_final']:.6g} s"
        elif status == "fell":
            x = states[-1]
            tilt = math.degrees(float(tilt_angle(x[2], x[3])))
            limit = math.degrees(c["fall_tilt"]) if c["fall_tilt"] is not None else math.nan
            where = "initial state: " if t_end == 0.0 and n == 1 else ""
            reason = (f"{where}tilt {tilt:.2f} deg exceeded the fall limit {limit:.2f} deg at "
                      f"t = {t_end:.6g} s")
        elif status == "diverged":
            reason = ("state or its derivative became non-finite; the data end at the last "
                      f"finite state, t = {t_end:.9g} s")
        elif not np.all(np.isfinite(uc[-1])):
            reason = (f"controller returned non-finite torques {uc[-1].tolist()} at "
                      f"t = {t_end:.6g} s")
        else:
            reason = (f"integrator {self.settings['integrator']} failed at t = {t_end:.9g} s: "
                      "required step size is less than spacing between numbers")
        plant = c["plant"]
        hw = c["hardware"]
        signals, units = ({}, {}) if self.signals is None else hw.signals(i, self.signals[i, :n])
        return SimResult(
            time=t, states=states, inputs=u, commanded_inputs=uc, references=refs,
            signals=signals, signal_units=units,
            status=status, t_end=t_end, reason=reason, plant_name=str(plant.name),
            robot_name=str(c["robot_names"][i]), controller_name=str(c["controller_names"][i]),
            reference_name=str(getattr(ref, "name", type(ref).__name__)),
            input_names=tuple(s.name for s in plant.inputs),
            input_units=tuple(s.unit for s in plant.inputs),
            state_names=tuple(s.name for s in plant.state),
            state_units=tuple(s.unit for s in plant.state),
            settings=dict(self.settings) | _run_limits(c, i) | hw.settings(i),
            disturbances=tuple(describe(d) for d in c["disturbances"][i]),
        )


def _run_limits(context: dict[str, Any], i: int) -> dict[str, Any]:
    """Run ``i``'s torque limits for its result's settings, as the reference records them."""
    from ballbot.simulation.loop import limit_list

    n_u = context["torque_limits"].shape[1]
    return {"torque_limit_Nm": limit_list(context["torque_limits"][i], n_u),
            "controller_torque_limit_Nm": limit_list(context["controller_limits"][i], n_u)}


def _own_limit(ctrl: LinearController | LotfianiForm) -> Any:
    """The limit a controller form clips its outputs to [N m] (inf: none)."""
    if isinstance(ctrl, LotfianiForm):
        return ctrl.real[LOTFIANI_FIELDS.index("torque_limit")]
    return ctrl.u_max


# --------------------------------------------------------------------------- preparation
def _n_runs(x0: np.ndarray, robots: Any, controllers: Any, parameters: Any, disturbances: Any,
            torque_limit: Any, *listed: Any) -> int:
    """Number of runs: the length of whichever argument is given per run (1 if none is).

    ``listed``: further arguments that are per run when they are a list or tuple.
    """
    sizes = []
    if x0.ndim == 2:
        sizes.append(x0.shape[0])
    for per_run in (robots, controllers):
        if per_run is not None:
            sizes.append(len(per_run))
    sizes += [len(v) for v in listed if isinstance(v, (list, tuple))]
    if parameters is not None and np.ndim(parameters) == 2:
        sizes.append(np.shape(parameters)[0])
    items = list(disturbances) if disturbances is not None else []
    if items and all(isinstance(d, (list, tuple)) for d in items):
        sizes.append(len(items))
    if torque_limit is not None and np.ndim(torque_limit) == 2:
        sizes.append(np.shape(torque_limit)[0])
    if len(set(sizes)) > 1:
        raise BallbotInputError(f"per-run arguments disagree on the number of runs: {sizes}")
    return sizes[0] if sizes else 1


def _per_run(value: Any, n: int, what: str) -> list[Any]:
    if isinstance(value, (list, tuple)) and len(value) == n:
        return list(value)
    raise BallbotInputError(f"{what} must be a sequence of {n} entries (one per run)")


def _disturbance_lists(disturbances: Any, n: int) -> list[tuple[Any, ...]]:
    """Shared (a sequence of disturbances) or per run (a sequence of N sequences)."""
    items = list(disturbances) if disturbances is not None else []
    if items and all(isinstance(d, (list, tuple)) for d in items):
        return [tuple(d) for d in _per_run(items, n, "per-run disturbances")]
    return [tuple(items)] * n


def _limits(value: Any, n: int, n_u: int) -> np.ndarray:
    if value is None:
        return np.full((n, n_u), np.inf)
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full((n, n_u), float(arr))
    elif arr.shape == (n_u,):
        arr = np.broadcast_to(arr, (n, n_u))
    if arr.shape != (n, n_u) or np.any(np.isnan(arr)) or np.any(arr < 0.0):
        raise BallbotInputError(
            f"torque_limit must be a number, {n_u} numbers or an ({n}, {n_u}) array, each >= 0 "
            f"[N m], got {value!r}")
    return np.ascontiguousarray(arr, dtype=float)


def _cos_fall(fall_tilt: float | None) -> float:
    if fall_tilt is None:
        return -2.0
    v = float(fall_tilt)
    if not (0.0 < v <= math.pi):
        raise BallbotInputError(f"fall_tilt must be in (0, pi] rad or None, got {fall_tilt!r}")
    return -2.0 if v == math.pi else math.cos(v)


def _robot_arrays(plant: Any, robots: Sequence[Any] | None, parameters: Any,
                  n: int) -> tuple[np.ndarray, np.ndarray, list[str]]:
    from ballbot.drives import wheel_speed_matrix
    from ballbot.models.threed import parameter_vector

    n_u = len(plant.inputs)
    if robots is not None and parameters is not None:
        raise BallbotInputError("give robots or parameters, not both")
    if robots is not None:
        robots = _per_run(list(robots), n, "robots")
        pr = np.empty((n, plant.parameters.shape[0]))
        wt = np.empty((n, 3, n_u))
        for i, rob in enumerate(robots):
            if rob.drive.n_actuators != n_u:
                raise BallbotInputError(f"robot {i} ('{rob.name}') has {rob.drive.n_actuators} "
                                        f"actuators, the plant {n_u}")
            if not plant.options.friction and not rob.friction.is_frictionless:
                raise BallbotInputError(
                    f"robot {i} ('{rob.name}') has friction but the plant's model is built "
                    "without friction terms: build the plant from a robot with friction")
            pr[i] = parameter_vector(rob)
            wt[i] = wheel_speed_matrix(rob.drive, rob.ball.radius).T
        return pr, wt, [r.name for r in robots]
    wt = np.broadcast_to(plant.wheel_speed_matrix.T, (n, 3, n_u)).copy()
    if parameters is None:
        pr = np.broadcast_to(plant.parameters, (n, plant.parameters.shape[0])).copy()
    else:
        pr = np.asarray(parameters, dtype=float)
        if pr.ndim == 1:
            pr = np.broadcast_to(pr, (n, pr.shape[0])).copy()
        if pr.shape != (n, plant.parameters.shape[0]) or not np.all(np.isfinite(pr)):
            raise BallbotInputError(
                f"parameters must be finite with shape ({plant.parameters.shape[0]},) or "
                f"({n}, {plant.parameters.shape[0]}) (threed.PARAMETER_NAMES), got {pr.shape}")
    return np.ascontiguousarray(pr), wt, [plant.robot.name] * n


def fast_controller(controller: Any, robot: Any = None) -> LinearController | LotfianiForm:
    """The compiled loop's form of a controller: its LTI form, or a Lotfiani controller's data.

    Raises
    ------
    NotLinearError
        For a controller that is neither (it runs in ``ballbot.simulation.simulate``).
    """
    if is_lotfiani(controller):
        return (controller if isinstance(controller, LotfianiForm)
                else to_lotfiani_form(controller, robot))
    return to_linear_controller(controller, robot)


def _lotfiani_arrays(ctrls: list[LotfianiForm], n_u: int) -> tuple[dict[str, np.ndarray], Any]:
    """(LTI arrays of size zero, lf, lfp) for a batch of Lotfiani controllers, and their model.

    The kernel variant never reads the LTI arrays (its branch is compiled out), but they keep
    the one argument list of both variants.
    """
    first = ctrls[0]
    for c in ctrls:
        if c.dt != first.dt:
            raise BallbotInputError(f"all controllers of a batch must share one sample period "
                                    f"(got {c.dt} s and {first.dt} s)")
        if c.nominal_options != first.nominal_options:
            raise BallbotInputError(
                "all Lotfiani controllers of a batch must have internal models of one structure "
                "(friction in all or in none)")
    if first.n_u != n_u:
        raise BallbotInputError(f"controller gives {first.n_u} torques but the plant has {n_u} "
                                "inputs")
    n = len(ctrls)
    n_y = len(STATE_NAMES)
    n_w = n_y + N_R  # [y; r], as LinearController
    i8 = np.int64
    arr = {"c_ad": np.zeros((n, 0, 0)), "c_b": np.zeros((n, 0, n_w)),
           "c_c": np.zeros((n, n_u, 0)), "c_d": np.zeros((n, n_u, n_w)),
           "c_u0": np.zeros((n, n_u)), "c_umax": np.full((n, n_u), np.inf),
           "c_aw": np.zeros((n, n_u, 0)), "c_xc0": np.zeros((n, 0)),
           "c_x0": np.zeros((n, 0, n_y)), "c_flags": np.zeros((n, 3), i8),
           "c_pair": np.zeros((n, 0, 2), i8),
           "lf": np.ascontiguousarray(np.stack([c.real for c in ctrls])),
           "lfp": np.ascontiguousarray(np.stack([c.nominal for c in ctrls]))}
    return arr, first.nominal_options


def _controller_arrays(ctrls: list[LinearController], n_u: int) -> dict[str, np.ndarray]:
    first = ctrls[0]
    for c in ctrls:
        if (c.n_c, c.n_u, c.n_y) != (first.n_c, first.n_u, first.n_y):
            raise BallbotInputError("all controllers of a batch must have the same numbers of "
                                    "states, outputs and inputs")
        if c.dt != first.dt:
            raise BallbotInputError(f"all controllers of a batch must share one sample period "
                                    f"(got {c.dt} s and {first.dt} s)")
    if first.n_u != n_u:
        raise BallbotInputError(f"controller gives {first.n_u} torques but the plant has {n_u} "
                                "inputs")
    parts = [kernel_arrays(c) for c in ctrls]
    out = {k: np.ascontiguousarray(np.stack([p[k] for p in parts])) for k in parts[0]}
    out["lf"] = np.zeros((len(ctrls), 0))
    out["lfp"] = np.zeros((len(ctrls), 0))
    return out


def _disturbance_arrays(dists: list[tuple[Any, ...]]) -> dict[str, np.ndarray]:
    from ballbot.simulation.disturbances import ForceImpulse, TorquePulse

    n = len(dists)
    nd = max(1, max(len(d) for d in dists))
    out = {"d_n": np.zeros(n, np.int64), "d_start": np.zeros((n, nd)),
           "d_end": np.zeros((n, nd)), "d_force": np.zeros((n, nd, 3)),
           "d_height": np.zeros((n, nd)), "d_torque": np.zeros((n, nd, 3))}
    for i, ds in enumerate(dists):
        out["d_n"][i] = len(ds)
        for k, d in enumerate(ds):
            out["d_start"][i, k] = float(d.start)
            out["d_end"][i, k] = float(d.end)
            if isinstance(d, ForceImpulse):
                out["d_force"][i, k] = d.force
                out["d_height"][i, k] = d.height
            elif isinstance(d, TorquePulse):
                out["d_torque"][i, k] = d.torque
            else:
                raise BallbotInputError(f"the compiled loop knows ForceImpulse and TorquePulse, "
                                        f"not {type(d).__name__}")
    return out


def _reference_samples(reference: Any, times: np.ndarray) -> np.ndarray:
    """``r`` at each time, shape (len(times), 6) (a constant Hold is sampled once)."""
    from ballbot.simulation.references import Hold

    if type(reference) is Hold and reference.yaw_rate == 0.0:
        return np.tile(reference_vector(reference.sample(0.0)), (times.shape[0], 1))
    return np.array([reference_vector(reference.sample(float(t))) for t in times])


def default_threads() -> int:
    """Worker threads of a parallel batch: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def run_tasks(fn: Callable[[int], None], tasks: Sequence[int], *, parallel: bool = True,
              threads: int | None = None) -> None:
    """Run ``fn(task)`` for every task, on a pool of threads when ``parallel``.

    The compiled functions release the GIL (``nogil``), so threads run them on all cores; the
    pool hands out one task at a time (dynamic scheduling). The first task runs alone in this
    thread, so that any JIT compilation happens once, before the pool starts.
    """
    tasks = list(tasks)
    if not tasks:
        return
    fn(tasks[0])
    n = default_threads() if threads is None else int(threads)
    if not parallel or n <= 1 or len(tasks) == 1:
        for t in tasks[1:]:
            fn(t)
        return
    with ThreadPoolExecutor(max_workers=min(n, len(tasks) - 1)) as pool:
        for _ in pool.map(fn, tasks[1:]):
            pass


def simulate_batch(
    plant: Any,
    controller: Any = None,
    *,
    x0: np.ndarray | Sequence[float],
    t_final: float,
    robots: Sequence[Any] | None = None,
    parameters: np.ndarray | None = None,
    controllers: Sequence[Any] | None = None,
    reference: Any = None,
    disturbances: Any = (),
    torque_limit: Any = None,
    fall_tilt: float | None = math.radians(30),
    integrator: str = "rk4",
    step: float = 1e-3,
    rk4_substeps: int | None = None,
    rtol: float = 1e-7,
    atol: float = 1e-9,
    max_step: float | None = None,
    sensors: Any = None,
    delay_steps: Any = 0,
    seed: Any = None,
    record: bool = False,
    parallel: bool = True,
    threads: int | None = None,
) -> BatchResult:
    """Simulate N rollouts of the 3D plant in the compiled loop, in parallel.

    Parameters
    ----------
    plant : Ballbot3D
        Gives the model structure, and the default parameters and drive.
    controller : controller, design, LinearController or LotfianiForm, optional
        One controller for all runs (see ``controllers``; :func:`fast_controller`).
    x0 : array_like, shape (n_x,) or (N, n_x)
        Initial states; N is the number of runs (1 if a single state is given and nothing else
        is per run).
    t_final : float
        End time [s], shared.
    robots : sequence of RobotParams, optional
        One robot per run (parameters and drive matrix); default: the plant's.
    parameters : ndarray, shape (24,) or (N, 24), optional
        Raw parameter vectors (:data:`ballbot.models.threed.PARAMETER_NAMES`) instead of robots.
    controllers : sequence, optional
        One controller per run (same sample period and sizes; all linear, or all Lotfiani with
        internal models of one structure), instead of ``controller``.
    reference : Reference, optional
        Shared reference (default: hold the origin).
    disturbances : sequence of disturbances, or sequence of N sequences
        Shared, or one list per run.
    torque_limit : float, array_like (n_u,) or (N, n_u), optional
        Actuator saturation [N m].
    fall_tilt : float or None
        Fall limit [rad].
    integrator : {"rk4", "rk45"}
    step, rk4_substeps, rtol, atol, max_step
        As :func:`~ballbot.fastsim.compiled.simulate_fast`.
    sensors : SensorModel or sequence of N (SensorModel or None), optional
        Sensor model of every run, or of each (see :func:`~ballbot.fastsim.compiled.
        simulate_fast`).
    delay_steps : int or sequence of N ints
        Computation delay [samples].
    seed : int, numpy Generator, None, or sequence of N of them
        Seed of the sensor noise: one value seeds every run with it (N reference runs with
        that seed); give one per run for independent noise. A Generator serves one run only.
    record : bool
        Keep the trajectories at the control rate (memory: N x (t_final / dt) rows).
    parallel : bool
        Run on all cores (a thread pool over the GIL-free compiled blocks); False runs the
        blocks one after the other in this thread.
    threads : int, optional
        Number of threads (default: the cores this process may use).

    Returns
    -------
    BatchResult
    """
    require_numba()
    check_plant(plant)
    from ballbot.simulation.references import Hold

    method = str(integrator).lower()
    if method not in INTEGRATORS:
        raise BallbotInputError(f"integrator '{integrator}' is not known to the compiled loop "
                                f"(use one of: {', '.join(INTEGRATORS)})")
    n_x = len(plant.state)
    n_u = len(plant.inputs)
    x0a = np.asarray(x0, dtype=float)
    n = _n_runs(x0a, robots, controllers, parameters, disturbances, torque_limit, sensors,
                delay_steps, seed)
    if x0a.ndim == 1:
        x0a = np.broadcast_to(x0a, (n, x0a.shape[0]))
    if x0a.shape != (n, n_x) or not np.all(np.isfinite(x0a)):
        raise BallbotInputError(f"x0 must be finite with shape ({n_x},) or (N, {n_x}), got "
                                f"{np.shape(x0)}")
    t_final = float(t_final)
    if not (math.isfinite(t_final) and t_final > 0.0):
        raise BallbotInputError(f"t_final [s] must be finite and > 0, got {t_final!r}")
    if controllers is not None:
        if controller is not None:
            raise BallbotInputError("give controller or controllers, not both")
        ctrls = [fast_controller(c, plant.robot) for c in _per_run(list(controllers), n,
                                                                   "controllers")]
    elif controller is not None:
        ctrls = [fast_controller(controller, plant.robot)] * n
    else:
        raise BallbotInputError("a controller is required")
    dt = ctrls[0].dt
    pr, wt, robot_names = _robot_arrays(plant, robots, parameters, n)
    n_lotfiani = sum(isinstance(c, LotfianiForm) for c in ctrls)
    nominal = None
    if n_lotfiani == 0:
        carr = _controller_arrays(ctrls, n_u)
    elif n_lotfiani == n:
        if n_x != N_X:
            # as the Python controller, which reads the 10 states of the model without spin
            raise BallbotInputError(f"{ctrls[0].name} controls a plant with the {N_X} states "
                                    f"{', '.join(STATE_NAMES)}; this plant has {n_x} "
                                    f"({', '.join(sig.name for sig in plant.state)})")
        carr, nominal = _lotfiani_arrays(ctrls, n_u)
    else:
        raise BallbotInputError("a batch runs linear controllers or Lotfiani controllers, not "
                                "both (one kernel variant per batch)")
    dists = _disturbance_lists(disturbances, n)
    darr = _disturbance_arrays(dists)
    lim = _limits(torque_limit, n, n_u)
    cos_fall = np.full(n, _cos_fall(fall_tilt))
    reference = Hold() if reference is None else reference
    substeps = rk4_substeps_for(dt, step, rk4_substeps) if method == "rk4" else 1
    if method == "rk45":
        for what, v in (("rtol", rtol), ("atol", atol)):
            if not (math.isfinite(v) and v > 0.0):
                raise BallbotInputError(f"{what} must be finite and > 0, got {v!r}")
    max_step_v = math.inf if max_step is None else float(max_step)

    # Groups of runs on one time grid, their intervals and segments concatenated.
    groups: dict[tuple[float, ...], list[int]] = {}
    for i, ds in enumerate(dists):
        key = tuple(sorted({float(d.start) for d in ds} | {float(d.end) for d in ds}))
        groups.setdefault(key, []).append(i)
    grid_parts: dict[str, list[np.ndarray]] = {k: [] for k in
                                               ("it0", "it1", "iseg0", "iseg1", "st0", "st1",
                                                "sn")}
    refs_parts: list[np.ndarray] = []
    group_range: list[tuple[int, int]] = []
    n_int_total = 0
    n_seg_total = 0
    for members in groups.values():
        grid = time_grid(dt, t_final, breakpoints(dists[members[0]]), substeps)
        n_int = grid.n_intervals
        for k in ("it0", "it1", "st0", "st1", "sn"):
            grid_parts[k].append(getattr(grid, k))
        grid_parts["iseg0"].append(grid.iseg0 + n_seg_total)
        grid_parts["iseg1"].append(grid.iseg1 + n_seg_total)
        refs_parts.append(_reference_samples(reference, grid.it0))
        group_range.append((n_int_total, n_int_total + n_int))
        n_int_total += n_int
        n_seg_total += grid.st0.shape[0]
    gridc = {k: np.ascontiguousarray(np.concatenate(v)) for k, v in grid_parts.items()}
    refs = np.ascontiguousarray(np.concatenate(refs_parts))
    n_rec_rows = max(b - a for a, b in group_range) + 1
    hw = prepare_hardware(plant, robots, sensors, delay_steps, seed, n, n_rec_rows - 1, dt)

    # Tasks: blocks of LANES runs (padded with a repeat of the group's last run), lone runs.
    task_l: list[int] = []
    task_runs: list[list[int]] = []
    task_i: list[tuple[int, int]] = []
    for (a, b), members in zip(group_range, groups.values(), strict=True):
        if method == "rk45":
            for r in members:
                task_runs.append([r])
                task_i.append((a, b))
            continue
        full = len(members) // LANES
        for q in range(full):
            task_l.append(LANES)
            task_runs.append(members[q * LANES:(q + 1) * LANES])
            task_i.append((a, b))
        rest = members[full * LANES:]
        if len(rest) * _SINGLE_COST >= LANES:
            task_l.append(LANES)
            task_runs.append(rest + [rest[-1]] * (LANES - len(rest)))
            task_i.append((a, b))
        else:
            for r in rest:
                task_l.append(1)
                task_runs.append([r] + [r] * (LANES - 1))
                task_i.append((a, b))
    runs_arr = np.ascontiguousarray(np.array(task_runs, dtype=np.int64))
    i0 = np.array([a for a, _ in task_i], dtype=np.int64)
    i1 = np.array([b for _, b in task_i], dtype=np.int64)

    out = {"o_status": np.zeros(n, np.int64), "o_tend": np.zeros(n), "o_xend": np.zeros((n, n_x)),
           "o_cmin": np.zeros(n), "o_umax": np.zeros(n), "o_nsteps": np.zeros(n, np.int64),
           "o_nrows": np.zeros(n, np.int64)}
    if record:
        rec_off = np.arange(n, dtype=np.int64)
        o_t = np.full((n, n_rec_rows), np.nan)
        o_x = np.full((n, n_rec_rows, n_x), np.nan)
        o_u = np.full((n, n_rec_rows, n_u), np.nan)
        o_uc = np.full((n, n_rec_rows, n_u), np.nan)
        o_sig = np.full((n if hw.on else 0, n_rec_rows, hw.n_signals), np.nan)
    else:
        rec_off = np.full(n, -1, dtype=np.int64)
        o_t = np.zeros((0, 0))
        o_x = np.zeros((0, 0, n_x))
        o_u = np.zeros((0, 0, n_u))
        o_uc = np.zeros((0, 0, n_u))
        o_sig = np.zeros((0, 0, hw.n_signals))
    o_nsamp = np.zeros(n, np.int64)
    kernel = load_kernel(plant.options, nominal=nominal)
    common = (x0a.copy(), pr, wt, lim, cos_fall,
              carr["c_ad"], carr["c_b"], carr["c_c"], carr["c_d"], carr["c_u0"], carr["c_umax"],
              carr["c_aw"], carr["c_xc0"], carr["c_x0"], carr["c_flags"], carr["c_pair"],
              carr["lf"], carr["lfp"],
              darr["d_n"], darr["d_start"], darr["d_end"], darr["d_force"], darr["d_height"],
              darr["d_torque"],
              out["o_status"], out["o_tend"], out["o_xend"], out["o_cmin"], out["o_umax"],
              out["o_nsteps"], out["o_nrows"], bool(record), o_t, o_x, o_u, o_uc,
              hw.on, hw.kernel_tables(o_sig, o_nsamp))
    g = gridc
    if method == "rk4":
        tl = np.array(task_l, dtype=np.int64)
        order = np.argsort(-tl, kind="stable")  # big blocks first: the pool balances the rest

        def run_task(b: int) -> None:
            kernel.run_block_rk4(int(tl[b]), runs_arr[b], int(i0[b]), int(i1[b]), g["it0"],
                                 g["it1"], g["iseg0"], g["iseg1"], g["st0"], g["st1"], g["sn"],
                                 refs, rec_off, *common)
    else:
        order = np.arange(runs_arr.shape[0])

        def run_task(b: int) -> None:
            kernel.run_one_rk45(int(runs_arr[b, 0]), int(i0[b]), int(i1[b]), g["it0"], g["it1"],
                                g["iseg0"], g["iseg1"], g["st0"], g["st1"], refs, rec_off,
                                float(rtol), float(atol), max_step_v, *common)

    t0 = time.perf_counter()
    run_tasks(run_task, [int(b) for b in order], parallel=parallel, threads=threads)
    wall = time.perf_counter() - t0
    hw.finish(o_nsamp)

    settings: dict[str, Any] = {
        "engine": "ballbot.fastsim (numba)", "dt_s": dt, "t_final_s": t_final,
        "integrator": method, "fall_tilt_rad": None if fall_tilt is None else float(fall_tilt),
        "torque_limit_Nm": None if torque_limit is None else np.asarray(torque_limit).tolist(),
    }
    if method == "rk4":
        settings.update(rk4_substeps=substeps, step_s=dt / substeps)
    else:
        settings.update(rtol=float(rtol), atol=float(atol),
                        max_step_s=None if math.isinf(max_step_v) else max_step_v)
    run_range = np.zeros((n, 2), dtype=np.int64)
    for (a, b), members in zip(group_range, groups.values(), strict=True):
        run_range[members] = (a, b)
    context = {"plant": plant, "reference": reference, "disturbances": dists,
               "refs": refs, "interval_t0": gridc["it0"], "interval_range": run_range,
               "t_final": t_final, "fall_tilt": fall_tilt, "robot_names": robot_names,
               "controller_names": [c.name for c in ctrls], "hardware": hw,
               "torque_limits": lim, "controller_limits": [_own_limit(c) for c in ctrls]}
    return BatchResult(
        status=out["o_status"], t_end=out["o_tend"], x_end=out["o_xend"],
        peak_tilt=np.arccos(np.clip(out["o_cmin"], -1.0, 1.0)), max_torque=out["o_umax"],
        n_steps=out["o_nsteps"], n_rows=out["o_nrows"],
        time=o_t if record else None, states=o_x if record else None,
        inputs=o_u if record else None, commanded_inputs=o_uc if record else None,
        signals=o_sig if record and hw.on else None, wall_s=wall, settings=settings,
        _context=context,
    )


# --------------------------------------------------------------------------- scenarios
class NotCompiled(BallbotInputError):
    """The compiled loop cannot run a scenario; the message says why, in one line."""


@dataclass(frozen=True, eq=False)
class FastPlan:
    """How the compiled loop runs one scenario (see :func:`fast_plan`).

    Attributes
    ----------
    plant : Ballbot3D
        The plant of the scenario's robot.
    controller : LinearController or LotfianiForm
        The compiled form of the controller designed for the design scenario.
    key : tuple
        What the scenarios of one batch share: model structure, sample period, duration,
        reference, fall limit, torque limit, integrator and controller sizes (or, for
        Lotfiani's controllers, the internal model's structure).
    """

    plant: Any
    controller: LinearController | LotfianiForm
    key: tuple[Any, ...]

    @property
    def integrator(self) -> str:
        """The scenario's integrator (``rk4`` or ``rk45``)."""
        return str(self.key[6])

    def kernel_ready(self) -> bool:
        """Whether the compiled loop of this plan is compiled already (in this process or in
        numba's disk cache); False: the first run compiles it (tens of seconds)."""
        from ballbot.fastsim.compiled import kernel_compiled

        nominal = (self.controller.nominal_options if isinstance(self.controller, LotfianiForm)
                   else None)
        return kernel_compiled(self.plant.options, self.integrator, nominal=nominal)


def fast_plan(scenario: Any, design: Any = None) -> FastPlan:
    """The compiled loop's plan for a scenario, or :class:`NotCompiled` saying why there is none.

    The one decision of which runs the compiled loop does: the sweep backend
    (:func:`sweep_backend`) and ``ballbot simulate`` (:mod:`ballbot.backends`) both ask it.
    It runs scenarios on the 3D model whose controller has a linear form or is Lotfiani's CTM
    or SMC, whose integrator is ``rk4`` or ``rk45`` and which have no actuator model (sensor
    models and delays are in the compiled loop).

    Parameters
    ----------
    scenario : Scenario
        The plant side.
    design : Scenario, optional
        The scenario whose robot the controller is designed for (default: ``scenario``).

    Raises
    ------
    NotCompiled
        If the compiled loop cannot run it.
    BallbotInputError
        If the controller design itself fails (it would fail in the Python loop too).
    """
    from ballbot.models.factory import make_plant
    from ballbot.scenarios import effective_torque_limit, scenario_controller

    design = scenario if design is None else design
    if scenario.model != "3d":
        raise NotCompiled(f"the compiled loop simulates the 3d model, not the {scenario.model} "
                          "one")
    if scenario.integrator not in INTEGRATORS:
        raise NotCompiled(f"the compiled loop integrates with {' or '.join(INTEGRATORS)}, not "
                          f"{scenario.integrator}")
    if getattr(scenario, "actuators", None) is not None:
        # motor drivers (electrical dynamics, voltage and current limits, backlash) are only
        # in the reference simulator
        raise NotCompiled("motor drivers (the actuators: section) run only in the Python loop")
    controller = scenario_controller(design)
    try:
        lti = fast_controller(controller)
    except (BallbotInputError, TypeError) as exc:
        raise NotCompiled(" ".join(str(exc).split())) from None
    plant = make_plant(scenario.robot, scenario.model)
    sizes = (("lotfiani", lti.nominal_options) if isinstance(lti, LotfianiForm)
             else (lti.n_c, lti.n_u, lti.n_y))
    key = (plant.options, lti.dt, scenario.duration, repr(scenario.reference),
           scenario.fall_tilt, effective_torque_limit(scenario), scenario.integrator, *sizes)
    return FastPlan(plant=plant, controller=lti, key=key)


def simulate_planned(plans: Sequence[FastPlan], scenarios: Sequence[Any]) -> BatchResult:
    """Simulate scenarios that share a plan key (:attr:`FastPlan.key`) as one recorded batch.

    Each scenario keeps its own initial state, robot, controller, disturbances, sensors, delay
    and seed; the rest is the key's. RK4 takes 15 steps per sample, as the reference simulator.
    """
    first, s0 = plans[0], scenarios[0]
    key = first.key
    return simulate_batch(
        first.plant, x0=np.array([s.x0 for s in scenarios]), t_final=key[2],
        robots=[s.robot for s in scenarios], controllers=[p.controller for p in plans],
        reference=s0.reference, disturbances=[tuple(s.disturbances) for s in scenarios],
        torque_limit=key[5], fall_tilt=key[4], integrator=key[6],
        rk4_substeps=15 if key[6] == "rk4" else None,
        sensors=[s.sensors for s in scenarios], delay_steps=[s.delay_steps for s in scenarios],
        seed=[s.seed for s in scenarios], record=True, parallel=len(scenarios) > 1)


def simulate_scenario_fast(scenario: Any, design: Any = None,
                           plan: FastPlan | None = None) -> Any:
    """One scenario in the compiled loop: the counterpart of
    :func:`ballbot.scenarios.run_scenario` (``design``: the scenario the controller is designed
    for; ``plan``: from :func:`fast_plan`, made here if not given). Returns a ``SimResult``."""
    plan = fast_plan(scenario, design) if plan is None else plan
    return simulate_planned([plan], [scenario]).result(0)


# --------------------------------------------------------------------------- sweeps
def sweep_backend(cases: Sequence[Any]) -> list[Any]:
    """A simulation backend for :mod:`ballbot.sweep` (``--backend fast``).

    The cases the compiled loop runs (:func:`fast_plan`) are grouped by their plan's key and
    run as batches; every other case runs in the reference simulator
    (:func:`ballbot.sweep.executor.simulate_case`). Returns one ``SimResult`` (or
    the exception raised for it) per case, in order.
    """
    from ballbot.sweep.executor import simulate_case

    out: list[Any] = [None] * len(cases)
    batches: dict[tuple[Any, ...], list[tuple[int, FastPlan]]] = {}
    for i, case in enumerate(cases):
        try:
            scenario, design = case.scenario, case.design_scenario
            if scenario is None or design is None:
                raise NotCompiled("invalid run")
            plan = fast_plan(scenario, design)
            batches.setdefault(plan.key, []).append((i, plan))
        except Exception:  # not for the fast path: the reference simulator runs it
            try:
                out[i] = simulate_case(case)
            except Exception as exc:  # recorded per run
                out[i] = exc
    for items in batches.values():
        try:
            res = simulate_planned([p for _, p in items], [cases[i].scenario for i, _ in items])
            for j, (i, _) in enumerate(items):
                out[i] = res.result(j)
        except Exception as exc:  # the whole batch failed: each case records it
            for i, _ in items:
                out[i] = exc
    return out
