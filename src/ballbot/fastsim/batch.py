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
(:func:`simulate_fast`): the block is arithmetic on independent lanes,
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
from ballbot.controllers.lti import lti_law
from ballbot.errors import BallbotInputError
from ballbot.fastsim.compiled import (
    LANES,
    STATUS_NAMES,
    KernelLaw,
    check_math_mode,
    check_plant,
    kernel_law,
    law_records,
    load_kernel,
    require_numba,
    rk4_substeps_for,
)
from ballbot.fastsim.layouts import (
    Disturbances,
    Grid,
    Outcome,
    Record,
    Rk45,
    Runs,
    block_work,
    falls,
    lane_memory,
    raw_work,
    rk45_arrays,
)
from ballbot.fastsim.linear_controller import LinearController, to_linear_controller
from ballbot.fastsim.lotfiani import LotfianiForm, is_lotfiani, to_lotfiani_form
from ballbot.fastsim.rawpath import prepare_raw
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
    law_signals : ndarray or None
        With ``record``: shape (N, R, n_s), per row the controller law's signal record after
        the sample of the row (the last row repeats the last sample's), its entries in order
        (:func:`ballbot.law.definition.record_values`); :meth:`result` names them as the
        reference does.
    raw_signals, imu_rows : ndarray or None
        With ``record`` and raw sensors: per row the latest raw reading, estimate and estimator
        signals, shape (N, R, 6 + n_u + 10 + n_e), and every IMU sample (time, reading, torque
        held from it on, truth), shape (N, K, 1 + 6 + 2 n_u + 10)
        (:mod:`ballbot.fastsim.rawpath`); :meth:`result` names them as the reference does.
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
    law_signals: np.ndarray | None = None
    raw_signals: np.ndarray | None = None
    imu_rows: np.ndarray | None = None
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
        hw_signals, hw_units = (({}, {}) if self.signals is None
                                else hw.signals(i, self.signals[i, :n]))
        raw = c["raw"]
        imu_samples: dict[str, np.ndarray] = {}
        if raw is not None and self.raw_signals is not None and self.imu_rows is not None:
            # the reference's order: ..., the raw path's signals, then the limit flag
            limited = hw_signals.pop("actuator_limited")
            raw_signals, raw_units = raw.signals(i, self.raw_signals[i, :n], states)
            hw_signals |= raw_signals
            hw_units |= raw_units
            hw_signals["actuator_limited"] = limited
            imu_samples = raw.samples(i, self.imu_rows[i])
        signals, units = self._law_signals(i, n, plant, set(hw_signals))
        signals |= hw_signals
        units |= hw_units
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
            settings=(dict(self.settings) | _run_limits(c, i) | hw.settings(i)
                      | ({} if raw is None else raw.settings(i))),
            disturbances=tuple(describe(d) for d in c["disturbances"][i]),
            imu_samples=imu_samples,
        )


    def _law_signals(self, i: int, n: int, plant: Any,
                     taken: set[str]) -> tuple[dict[str, np.ndarray], dict[str, str]]:
        """Run ``i``'s controller signals named as the reference loop names them."""
        from ballbot.simulation.loop import controller_signal_names, reserved_names

        definition = self._context["definitions"][i]
        if self.law_signals is None or definition is None:
            return {}, {}
        # as LawController.signals(): one entry per name, in order (a repeated name: the last)
        column: dict[str, int] = {}
        unit: dict[str, str] = {}
        k = 0
        for f in definition.signals.fields:
            for name, u in zip(f.entry_names(), f.entry_units(), strict=True):
                column[name] = k
                unit[name] = u
                k += 1
        names = controller_signal_names(column, reserved_names(plant) | taken)
        rows = self.law_signals[i, :n]
        return ({names[e]: rows[:, c].copy() for e, c in column.items()},
                {names[e]: unit[e] for e in column})


def _run_limits(context: dict[str, Any], i: int) -> dict[str, Any]:
    """Run ``i``'s torque limits for its result's settings, as the reference records them."""
    from ballbot.simulation.loop import limit_list

    n_u = context["torque_limits"].shape[1]
    return {"torque_limit_Nm": limit_list(context["torque_limits"][i], n_u),
            "controller_torque_limit_Nm": limit_list(context["controller_limits"][i], n_u)}


def _own_limit(ctrl: LinearController | LotfianiForm) -> Any:
    """The limit a controller form clips its outputs to [N m] (inf: none)."""
    if isinstance(ctrl, LotfianiForm):
        return ctrl.torque_limit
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


def controller_law(ctrl: LinearController | LotfianiForm) -> tuple[KernelLaw, Any, Any]:
    """The kernel's law, the parameter record and the law definition of a compiled form.

    A linear form runs the LTI law (:func:`ballbot.controllers.lti.lti_law`), a Lotfiani form
    its own law (:mod:`ballbot.controllers.laws.lotfiani`).
    """
    if isinstance(ctrl, LotfianiForm):
        definition, params = ctrl.definition, ctrl.params
    else:
        definition, params = lti_law(ctrl)
    return kernel_law(definition), params, definition


def _controller_laws(ctrls: list[LinearController | LotfianiForm],
                     n_u: int) -> tuple[KernelLaw, list[Any], list[Any]]:
    """The batch's one kernel law, and each run's parameter record and law definition."""
    first = ctrls[0]
    for c in ctrls:
        if c.dt != first.dt:
            raise BallbotInputError(f"all controllers of a batch must share one sample period "
                                    f"(got {c.dt} s and {first.dt} s)")
    if first.n_u != n_u:
        raise BallbotInputError(f"controller gives {first.n_u} torques but the plant has {n_u} "
                                "inputs")
    laws = [controller_law(c) for c in ctrls]
    law = laws[0][0]
    for other, _, _ in laws:
        if other.name != law.name:
            raise BallbotInputError("a batch runs linear controllers or Lotfiani controllers, "
                                    "not both (one kernel variant per batch)")
        if other.digest != law.digest:
            raise BallbotInputError(
                "all Lotfiani controllers of a batch must have internal models of one structure "
                "(friction in all or in none)")
        if other.shapes() != law.shapes():
            raise BallbotInputError("all controllers of a batch must have the same numbers of "
                                    "states, outputs, inputs and signals")
    return law, [p for _, p, _ in laws], [d for _, _, d in laws]


def _disturbance_arrays(dists: list[tuple[Any, ...]]) -> Disturbances:
    """The runs' force and torque pulses as the kernel reads them."""
    from ballbot.simulation.disturbances import ForceImpulse, TorquePulse

    n = len(dists)
    nd = max(1, max(len(d) for d in dists))
    out = Disturbances(n=np.zeros(n, np.int64), start=np.zeros((n, nd)), end=np.zeros((n, nd)),
                       force=np.zeros((n, nd, 3)), height=np.zeros((n, nd)),
                       torque=np.zeros((n, nd, 3)))
    for i, ds in enumerate(dists):
        out.n[i] = len(ds)
        for k, d in enumerate(ds):
            out.start[i, k] = float(d.start)
            out.end[i, k] = float(d.end)
            if isinstance(d, ForceImpulse):
                out.force[i, k] = d.force
                out.height[i, k] = d.height
            elif isinstance(d, TorquePulse):
                out.torque[i, k] = d.torque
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


def _lane_memory(kernel: Any, tables: Any, runs: np.ndarray, n_x: int, n_u: int) -> Any:
    """The hardware's lane memory of a block whose lanes run ``runs`` (None without hardware):
    its command ring holds the longest computation delay of those runs."""
    if tables is None:
        return None
    delay = int(tables.flags[runs, kernel.H_CDELAY].max())
    return lane_memory(len(runs), n_u, n_x, kernel.N_Y, delay)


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
    imu: Any = None,
    estimator: Any = None,
    record: bool = False,
    parallel: bool = True,
    threads: int | None = None,
    math_mode: str = "exact",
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
        As :func:`simulate_fast`.
    sensors : SensorModel or sequence of N (SensorModel or None), optional
        Sensor model of every run, or of each (see :func:`simulate_fast`).
    delay_steps : int or sequence of N ints
        Computation delay [samples].
    seed : int, numpy Generator, None, or sequence of N of them
        Seed of the sensor noise: one value seeds every run with it (N reference runs with
        that seed); give one per run for independent noise. A Generator serves one run only.
    imu : ImuModel or sequence of N of them, optional
        Raw sensors (:mod:`ballbot.imu`), given with ``estimator`` and not with ``sensors``:
        in every run of the batch or in none (see :func:`simulate_fast`).
    estimator : EstimatorSpec, LawEstimator or sequence of N of them, optional
        The estimator of each run (one kind per batch).
    record : bool
        Keep the trajectories at the control rate (memory: N x (t_final / dt) rows).
    parallel : bool
        Run on all cores (a thread pool over the GIL-free compiled blocks); False runs the
        blocks one after the other in this thread.
    threads : int, optional
        Number of threads (default: the cores this process may use).
    math_mode : {"exact", "fast"}
        ``"exact"``: libm's ``sin``, ``cos`` and ``tanh`` in the plant's equations (the
        reference simulator's to rounding); ``"fast"``: the vectorised arithmetic versions of
        :mod:`ballbot.fastsim.vecmath` (a few ulp from libm; docs/performance.md gives their
        bounds and the effect on whole rollouts).

    Returns
    -------
    BatchResult
    """
    require_numba()
    check_plant(plant)
    from ballbot.simulation.references import Hold

    math_mode = check_math_mode(math_mode)
    method = str(integrator).lower()
    if method not in INTEGRATORS:
        raise BallbotInputError(f"integrator '{integrator}' is not known to the compiled loop "
                                f"(use one of: {', '.join(INTEGRATORS)})")
    n_x = len(plant.state)
    n_u = len(plant.inputs)
    x0a = np.asarray(x0, dtype=float)
    n = _n_runs(x0a, robots, controllers, parameters, disturbances, torque_limit, sensors,
                delay_steps, seed, imu, estimator)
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
    if any(isinstance(c, LotfianiForm) for c in ctrls) and n_x != N_X:
        # as the Python controller, which reads the 10 states of the model without spin
        raise BallbotInputError(f"{ctrls[0].name} controls a plant with the {N_X} states "
                                f"{', '.join(STATE_NAMES)}; this plant has {n_x} "
                                f"({', '.join(sig.name for sig in plant.state)})")
    law, law_params, definitions = _controller_laws(ctrls, n_u)
    dists = _disturbance_lists(disturbances, n)
    # None when no run has one: the kernel variant without the disturbances' code
    dist = _disturbance_arrays(dists) if any(dists) else None
    lim = _limits(torque_limit, n, n_u)
    cos_fall = np.full(n, _cos_fall(fall_tilt))
    reference = Hold() if reference is None else reference
    substeps = rk4_substeps_for(dt, step, rk4_substeps) if method == "rk4" else 1
    if method == "rk45":
        for what, v in (("rtol", rtol), ("atol", atol)):
            if not (math.isfinite(v) and v > 0.0):
                raise BallbotInputError(f"{what} must be finite and > 0, got {v!r}")
    max_step_v = math.inf if max_step is None else float(max_step)

    from ballbot.fastsim.sensors import _per_run as _one_or_per_run

    imus = _one_or_per_run(imu, n, "imu")
    estimators = _one_or_per_run(estimator, n, "estimator")
    # IMU samples per period (1: none; checked by the raw path's builder below)
    ms = [1 if m is None or not hasattr(m, "samples_per_period") else m.samples_per_period(dt)
          for m in imus]
    # Groups of runs on one time grid, their intervals and segments concatenated.
    groups: dict[tuple[Any, ...], list[int]] = {}
    for i, ds in enumerate(dists):
        key = (ms[i], *sorted({float(d.start) for d in ds} | {float(d.end) for d in ds}))
        groups.setdefault(key, []).append(i)
    grid_parts: dict[str, list[np.ndarray]] = {k: [] for k in Grid._fields[:-1]}
    refs_parts: list[np.ndarray] = []
    group_range: list[tuple[int, int]] = []
    n_int_total = 0
    n_seg_total = 0
    imu_counts = [0] * n
    for members in groups.values():
        g = time_grid(dt, t_final, breakpoints(dists[members[0]]), substeps, ms[members[0]])
        for i in members:
            imu_counts[i] = int(np.sum(g.ssample))
        for k in ("it0", "it1", "st0", "st1", "sn", "ssample"):
            grid_parts[k].append(getattr(g, k))
        grid_parts["iseg0"].append(g.iseg0 + n_seg_total)
        grid_parts["iseg1"].append(g.iseg1 + n_seg_total)
        refs_parts.append(_reference_samples(reference, g.it0))
        group_range.append((n_int_total, n_int_total + g.n_intervals))
        n_int_total += g.n_intervals
        n_seg_total += g.st0.shape[0]
    refs = np.ascontiguousarray(np.concatenate(refs_parts))
    grid = Grid(*(np.ascontiguousarray(np.concatenate(grid_parts[k])) for k in Grid._fields[:-1]),
                refs)
    n_rec_rows = max(b - a for a, b in group_range) + 1
    hw = prepare_hardware(plant, robots, sensors, delay_steps, seed, n, n_rec_rows - 1, dt,
                          raw=[m is not None for m in imus], x0=x0a)
    raw = prepare_raw(plant, robots, imus, estimators, x0a, _one_or_per_run(seed, n, "seed"),
                      imu_counts, dt)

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
    # The law's rows: one per lane of every task (a lane repeating a run keeps its own state).
    lanes = task_l if method == "rk4" else [1] * len(task_runs)
    row0 = np.concatenate([[0], np.cumsum(lanes)]).astype(np.int64)
    raw_laws = None if raw is None else raw.laws()
    kernel = load_kernel(plant.options, law, raw=raw_laws, math_mode=math_mode)
    row_runs = [int(runs_arr[t, j]) for t in range(len(lanes)) for j in range(lanes[t])]
    law_rec = law_records(kernel, law, [law_params[r] for r in row_runs])
    raw_tab = None if raw is None else raw.kernel_tables(kernel, raw_laws, row_runs)

    out = Outcome(status=np.zeros(n, np.int64), t_end=np.zeros(n), x_end=np.zeros((n, n_x)),
                  cos_min=np.zeros(n), torque_max=np.zeros(n), n_steps=np.zeros(n, np.int64),
                  n_rows=np.zeros(n, np.int64))
    n_rec = n if record else 0
    rows = n_rec_rows if record else 0
    rec = Record(on=bool(record),
                 offset=np.arange(n, dtype=np.int64) if record else np.full(n, -1, np.int64),
                 t=np.full((n_rec, rows), np.nan), x=np.full((n_rec, rows, n_x), np.nan),
                 u=np.full((n_rec, rows, n_u), np.nan),
                 u_cmd=np.full((n_rec, rows, n_u), np.nan),
                 hw=np.full((n_rec if hw.on else 0, rows, hw.n_signals), np.nan),
                 law=np.full((n_rec, rows, law.n_signals), np.nan),
                 raw=np.full((n_rec if raw else 0, rows, raw.n_row if raw else 0), np.nan),
                 imu=np.full((n_rec if raw else 0, max(imu_counts) if raw else 0,
                              raw.n_sample if raw else 0), np.nan))
    n_samples = np.zeros(n, np.int64)
    tables = hw.kernel_tables(n_samples, kernel, row_runs)
    plant_runs = Runs(x0=x0a.copy(), params=pr, wheels=wt, limit=lim, cos_fall=cos_fall)
    n_dist = 0 if dist is None else dist.start.shape[1]
    if method == "rk4":
        tl = np.array(task_l, dtype=np.int64)
        order = np.argsort(-tl, kind="stable")  # big blocks first: the pool balances the rest
        n_scratch = kernel.W_ROWS * LANES
        fell = falls(n, n_x, n_u, n_dist, tables is not None)

        def run_task(b: int) -> None:
            # a block's scratch for rhs_lanes; None: a lone rollout (its own compiled variant)
            scratch = np.empty(n_scratch) if tl[b] > 1 else None
            n_l = LANES if tl[b] > 1 else 1
            work = block_work(n_l, n_x, n_u, kernel.N_PX, kernel.N_Q, n_dist,
                              _lane_memory(kernel, tables, runs_arr[b, :n_l], n_x, n_u),
                              None if raw is None else raw_work(n_l, n_u, n_x))
            kernel.run_block_rk4(runs_arr[b], int(row0[b]), int(i0[b]), int(i1[b]), scratch,
                                 work, grid, plant_runs, dist, law_rec, out, rec, tables,
                                 raw_tab, fell)
    else:
        order = np.arange(runs_arr.shape[0])
        tol = Rk45(float(rtol), float(atol), max_step_v)

        def run_task(b: int) -> None:
            r = int(runs_arr[b, 0])
            aug = tables is not None and tables.flags[r, kernel.H_AUG] != 0  # wheel angles
            arrays = rk45_arrays(n_x + n_u if aug else n_x, n_u,
                                 kernel.N_PX + (3 * n_u if aug else 0), kernel.N_Q, n_dist,
                                 _lane_memory(kernel, tables, runs_arr[b, :1], n_x, n_u),
                                 None if raw is None else raw_work(1, n_u, n_x))
            kernel.run_one_rk45(r, int(row0[b]), int(i0[b]), int(i1[b]), tol, arrays, grid,
                                plant_runs, dist, law_rec, out, rec, tables, raw_tab)

    t0 = time.perf_counter()
    run_tasks(run_task, [int(b) for b in order], parallel=parallel, threads=threads)
    if method == "rk4" and fell.pending.any():
        # the crossings of the runs that fell inside a step (compiled at the first fall)
        one = block_work(1, n_x, n_u, kernel.N_PX, kernel.N_Q, n_dist,
                         None if tables is None else lane_memory(1, n_u, n_x, kernel.N_Y, 0),
                         crossing=True)
        kernel.finish_falls(fell, one, plant_runs, dist, out, rec, tables)
    wall = time.perf_counter() - t0
    hw.finish(n_samples)
    if raw is not None:
        raw.finish()

    settings: dict[str, Any] = {
        "engine": "ballbot.fastsim (numba)", "dt_s": dt, "t_final_s": t_final,
        "integrator": method, "math_mode": math_mode,
        "fall_tilt_rad": None if fall_tilt is None else float(fall_tilt),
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
               "refs": refs, "interval_t0": grid.it0, "interval_range": run_range,
               "t_final": t_final, "fall_tilt": fall_tilt, "robot_names": robot_names,
               "controller_names": [c.name for c in ctrls], "hardware": hw,
               "torque_limits": lim, "controller_limits": [_own_limit(c) for c in ctrls],
               "definitions": definitions, "raw": raw}
    return BatchResult(
        status=out.status, t_end=out.t_end, x_end=out.x_end,
        peak_tilt=np.arccos(np.clip(out.cos_min, -1.0, 1.0)), max_torque=out.torque_max,
        n_steps=out.n_steps, n_rows=out.n_rows,
        time=rec.t if record else None, states=rec.x if record else None,
        inputs=rec.u if record else None, commanded_inputs=rec.u_cmd if record else None,
        signals=rec.hw if record and hw.on else None,
        law_signals=rec.law if record else None,
        raw_signals=rec.raw if record and raw else None,
        imu_rows=rec.imu if record and raw else None, wall_s=wall, settings=settings,
        _context=context,
    )


def simulate_fast(
    plant: Any,
    controller: Any,
    *,
    x0: np.ndarray | Sequence[float],
    t_final: float,
    reference: Any = None,
    disturbances: Sequence[Any] = (),
    torque_limit: float | np.ndarray | Sequence[float] | None = None,
    fall_tilt: float | None = math.radians(30),
    integrator: str = "rk4",
    step: float = 1e-3,
    rk4_substeps: int | None = None,
    rtol: float = 1e-7,
    atol: float = 1e-9,
    max_step: float | None = None,
    sensors: Any = None,
    delay_steps: int = 0,
    seed: Any = None,
    imu: Any = None,
    estimator: Any = None,
    math_mode: str = "exact",
) -> Any:
    """Simulate the 3D plant under a linear or a Lotfiani controller in the compiled loop.

    The same call as :func:`ballbot.simulation.simulate` (keyword-only, same meaning and the
    same :class:`~ballbot.simulation.SimResult`, controller signals included), for a
    :class:`~ballbot.models.threed.Ballbot3D` and a controller with a linear form
    (:func:`~ballbot.fastsim.linear_controller.to_linear_controller`) or Lotfiani's CTM or SMC
    (:func:`~ballbot.fastsim.lotfiani.to_lotfiani_form`; torques agree with ``step()`` to
    rounding, not bitwise).

    Parameters
    ----------
    plant : Ballbot3D
    controller : controller, design, LinearController or LotfianiForm
        Converted by :func:`fast_controller`.
    x0 : array_like, shape (n_x,)
        Initial state.
    t_final : float
        End time [s].
    reference : Reference, optional
        Sampled at the controller instants (default: hold the origin).
    disturbances : sequence of ForceImpulse or TorquePulse
    torque_limit : float or array_like, optional
        Actuator saturation [N m] applied after the controller's own limit.
    fall_tilt : float or None
        Tilt that stops the run as fallen [rad].
    integrator : {"rk4", "rk45"}
        Fixed-step RK4, or error-controlled Dormand-Prince (scipy's RK45 algorithm).
    step : float
        RK4 step [s] (default 1 ms): ``ceil(dt / step)`` steps per sample period.
    rk4_substeps : int, optional
        RK4 steps per sample period (overrides ``step``; the reference's argument).
    rtol, atol, max_step : float
        RK45 tolerances and largest step [s].
    sensors : SensorModel, optional
        Sensor model (:class:`ballbot.sensors.SensorModel`): the controller receives its
        estimate; the wheel angles are integrated with the plant and the result holds the
        reference's signals (``<state>_meas``, ``wheel_angle_i``, ...).
    delay_steps : int
        Computation delay: samples between computing a command and applying it.
    seed : int or numpy.random.Generator, optional
        Seed of the sensor noise (``None``: fresh entropy), as the reference's.
    imu : ImuModel, optional
        Raw sensors (:mod:`ballbot.imu`), sampled ``dt / imu.sample_time`` times per period,
        given with ``estimator`` and not with ``sensors``; the result holds the reference's
        raw-path signals and ``imu_samples`` (:mod:`ballbot.fastsim.rawpath`).
    estimator : EstimatorSpec or LawEstimator, optional
        What turns the raw readings into the state the controller receives.
    math_mode : {"exact", "fast"}
        As :func:`simulate_batch` (``"exact"``: libm, the default).

    Returns
    -------
    SimResult
        Recorded at every controller sample and at the end, as the reference.
    """
    batch = simulate_batch(
        plant, controller, x0=np.asarray(x0, dtype=float)[None, :], t_final=t_final,
        reference=reference, disturbances=[tuple(disturbances)], torque_limit=torque_limit,
        fall_tilt=fall_tilt, integrator=integrator, step=step, rk4_substeps=rk4_substeps,
        rtol=rtol, atol=atol, max_step=max_step, sensors=sensors, delay_steps=delay_steps,
        seed=seed, imu=imu, estimator=estimator, record=True, parallel=False,
        math_mode=math_mode,
    )
    return batch.result(0)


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
        reference, fall limit, torque limit, integrator, and the controller's law with the
        shapes of its records (for Lotfiani's controllers: the internal model's structure),
        and the estimator's kind (None: no raw sensors).
    raw : RawLaws or None
        The kernel's raw-path block (estimator and raw reading laws), with raw sensors.
    """

    plant: Any
    controller: LinearController | LotfianiForm
    key: tuple[Any, ...]
    raw: Any = None

    @property
    def integrator(self) -> str:
        """The scenario's integrator (``rk4`` or ``rk45``)."""
        return str(self.key[6])

    def kernel_ready(self) -> bool:
        """Whether the compiled loop of this plan is compiled already (in this process or in
        numba's disk cache); False: the first run compiles it (about 10 s)."""
        from ballbot.fastsim.compiled import kernel_compiled

        law = controller_law(self.controller)[0]
        return kernel_compiled(self.plant.options, law, self.integrator, raw=self.raw)


def fast_plan(scenario: Any, design: Any = None) -> FastPlan:
    """The compiled loop's plan for a scenario, or :class:`NotCompiled` saying why there is none.

    The one decision of which runs the compiled loop does: the sweep backend
    (:func:`sweep_backend`) and ``ballbot simulate`` (:mod:`ballbot.backends`) both ask it.
    It runs scenarios on the 3D model whose controller has a linear form or is Lotfiani's CTM
    or SMC, whose integrator is ``rk4`` or ``rk45`` and which have no actuator model (sensor
    models, delays, and raw sensors with an estimator are in the compiled loop).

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
    law = controller_law(lti)[0]
    raw = _raw_block(scenario, plant, lti.dt)
    key = (plant.options, lti.dt, scenario.duration, repr(scenario.reference),
           scenario.fall_tilt, effective_torque_limit(scenario), scenario.integrator, law.name,
           law.digest, law.shapes(), None if raw is None else raw.digest)
    return FastPlan(plant=plant, controller=lti, key=key, raw=raw)


def _raw_block(scenario: Any, plant: Any, dt: float) -> Any:
    """The kernel's raw-path block of a scenario with raw sensors (None without)."""
    from ballbot.estimators import estimator_definition
    from ballbot.fastsim.compiled import raw_laws
    from ballbot.imu import reading_definition

    imu = getattr(scenario, "imu", None)
    if imu is None:
        return None
    n = len(plant.inputs)
    m = imu.samples_per_period(dt)
    return raw_laws(estimator_definition(scenario.estimator.kind, n, dt / m),
                    reading_definition(n))


def simulate_planned(plans: Sequence[FastPlan], scenarios: Sequence[Any],
                     math_mode: str = "exact") -> BatchResult:
    """Simulate scenarios that share a plan key (:attr:`FastPlan.key`) as one recorded batch.

    Each scenario keeps its own initial state, robot, controller, disturbances, sensors (or raw
    sensors and estimator), delay and seed; the rest is the key's. RK4 takes 15 steps per
    sample, as the reference simulator.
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
        seed=[s.seed for s in scenarios], imu=[getattr(s, "imu", None) for s in scenarios],
        estimator=[getattr(s, "estimator", None) for s in scenarios], record=True,
        parallel=len(scenarios) > 1, math_mode=math_mode)


def simulate_scenario_fast(scenario: Any, design: Any = None,
                           plan: FastPlan | None = None) -> Any:
    """One scenario in the compiled loop: the counterpart of
    :func:`ballbot.scenarios.run_scenario` (``design``: the scenario the controller is designed
    for; ``plan``: from :func:`fast_plan`, made here if not given). Returns a ``SimResult``."""
    plan = fast_plan(scenario, design) if plan is None else plan
    return simulate_planned([plan], [scenario]).result(0)


# --------------------------------------------------------------------------- sweeps
def sweep_backend(cases: Sequence[Any], reference: Callable[[Any], Any],
                  math_mode: str = "exact") -> list[Any]:
    """A simulation backend for :mod:`ballbot.sweep` (``--backend fast``; ``--backend
    fast-vecmath`` runs it with ``math_mode="fast"``).

    The cases the compiled loop runs (:func:`fast_plan`) are grouped by their plan's key and
    run as batches in ``math_mode`` (:func:`simulate_batch`); every other case runs in
    ``reference`` (the sweep's reference simulator, ``reference(case) -> SimResult``). Returns
    one ``SimResult`` (or the exception raised for it) per case, in order.
    """
    math_mode = check_math_mode(math_mode)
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
                out[i] = reference(case)
            except Exception as exc:  # recorded per run
                out[i] = exc
    for items in batches.values():
        try:
            res = simulate_planned([p for _, p in items], [cases[i].scenario for i, _ in items],
                                   math_mode)
            for j, (i, _) in enumerate(items):
                out[i] = res.result(j)
        except Exception as exc:  # the whole batch failed: each case records it
            for i, _ in items:
                out[i] = exc
    return out
