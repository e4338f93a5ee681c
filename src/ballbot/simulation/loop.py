"""The simulation engine: a sampled controller with zero-order hold on a continuous plant.

Timing
------
The controller runs at ``t_k = k * dt`` (``dt = controller.dt``; computed as a product, so the
grid does not drift). At each sample it receives the true state (or, with ``sensors``, the
sensor model's estimate) and the reference sampled at ``t_k``, and returns actuator torques.
These are clipped to ``+-torque_limit`` (actuator saturation) and held constant until
``t_{k+1}`` (zero-order hold). The last interval ends at ``t_final`` and may be shorter than
``dt``; the controller is not called at ``t_final``. The grid (intervals, their cuts at the
disturbances, the RK4 steps per segment) is :mod:`ballbot.simulation.grid`'s, which the compiled
loop (:mod:`ballbot.fastsim`) uses too.

Real-robot effects (all optional; without them the run is exactly the ideal one)
---------------------------------------------------------------------------------
* ``sensors`` (:class:`ballbot.sensors.SensorModel`): the controller receives the IMU angles and
  rates (noise, bias) and the ball position and velocity estimated from quantized wheel
  encoders (:mod:`ballbot.sensors`), optionally ``sensors.delay_steps`` samples old. The wheel
  angles the encoders read are integrated exactly with the plant (the ODE is augmented by one
  state per wheel, ``d(angle_i)/dt = psi_dot_i``, zero at t = 0).
* ``delay_steps`` (computation delay): the torques computed at ``t_k`` are applied from
  ``t_{k + delay_steps}`` on; zero torques before the first command arrives.
* ``actuators`` (:class:`ballbot.actuators.ActuatorModel`): the (delayed, clipped) torque demand
  becomes a voltage through the motor law at the measured wheel speed, clipped to the voltage
  limit and held; the wheel torque then follows the motor's electrical dynamics and current
  limit with the actual wheel speed (:mod:`ballbot.actuators`), integrated with the plant.
* ``imu`` with ``estimator`` (raw sensors, :mod:`ballbot.imu`, and an estimator,
  :mod:`ballbot.estimators`; instead of ``sensors``): the IMU and the encoders are sampled
  ``m = dt / imu.sample_time`` times per controller period, the estimator steps at each sample,
  and the controller receives the latest estimate (order below).
* ``seed``: the noise generator (a seed or a ``numpy.random.Generator``); the same seed gives
  the same run.

Raw sensors and estimator: the order of operations and random draws
--------------------------------------------------------------------
With ``imu`` and ``estimator`` the ODE is augmented by the wheel angles (as with ``sensors``);
the run's generator ``rng`` is made once from ``seed`` and only the IMU draws from it. The IMU
samples at ``tau_{k,j} = t_k + j * (dt / m)`` (``t_k = k * dt``, ``j = 0 .. m - 1``; a sample
inside the last, shorter, interval only if it lies before ``t_final``,
:func:`ballbot.simulation.grid.imu_cuts`), and the plant's integration is cut at each sample
(:func:`ballbot.simulation.grid.time_grid` with ``imu_samples = m``; with ``m = 1`` the grid is
the one without raw sensors). Before the run: the sensors' biases are set to their constant
values and the estimator is reset (:meth:`ballbot.simulation.rawpath.RawPath.reset`); the
held torque demand is zero.

At each IMU sample ``tau`` (in time order), :meth:`_Hardware.imu_sample`:

1. ``x_dot`` = the right-hand side of the segment that ends at ``tau`` evaluated at
   ``(tau, z(tau))``: the torques held over that segment (the held demand, or with motor
   drivers the wheel torque at the held voltage and the actuator state) and the disturbances
   active on it (a pulse with ``start < tau <= end``); at ``t = 0`` zero torque (zero voltage)
   and no disturbance. The accelerometer therefore reads the accelerations just *before* the
   sample, before a new command acts;
2. the reading (:meth:`ballbot.imu.RawSensors.sample`): if the IMU is stochastic, exactly one
   call ``rng.standard_normal(12)`` (gyro white noise x, y, z; accelerometer white noise
   x, y, z; gyro bias walk x, y, z; accelerometer bias walk x, y, z), none otherwise; gyro and
   accelerometer from ``x``, ``x_dot`` and the biases before this sample's walk, the encoders
   the wheel angles ``z[n_x : n_x + n]`` quantised; then the biases walk;
3. the estimator's step (:meth:`ballbot.estimators.LawEstimator.step`) on the reading, with
   the held torque demand over the last IMU period as its reference port (``tau_1 .. tau_n``,
   after the torque limit and the computation delay; zero before the first command).

At a controller sample ``t_k`` (``j = 0``): the IMU sample above, then the reference sampled,
the controller stepped on the latest estimate (what it receives, ``<state>_meas``), the
command clipped, delayed and applied (motor drivers: the voltage from the wheel speeds the
encoders give), and the row recorded. At ``j = 1 .. m - 1`` the IMU sample happens between
two integrated segments, with the torque of the period held. Nothing else draws from ``rng``
(the motor drivers are deterministic), so a compiled loop can draw every IMU sample's 12
numbers beforehand, ``rng.standard_normal((K, 12))`` row by row.

Each row then also holds the latest raw reading (``gyro_x .. acc_z``, ``enc_1 ..``; at ``t_k``
the one just taken), the estimate's error per state, estimate minus truth
(``<state>_est_err``; at the last row the truth of ``t_end`` against the last estimate) and the
estimator's signals prefixed ``est_`` (bias, covariance diagonal, innovations: the law's);
every IMU sample (reading, torque held from it on, voltages, truth) is in
:attr:`SimResult.imu_samples`, the columns of a run log (:mod:`ballbot.logs`).

The result then also holds, as signals, what the controller received (``<state>_meas``), the
wheel angles and speeds (``wheel_angle_i``, ``wheel_speed_i``, and with sensors the encoder
readings ``encoder_angle_i`` and estimated speeds ``wheel_speed_meas_i``) and, with
actuators, ``voltage_i`` (applied), ``voltage_cmd_i`` (before the voltage limit),
``current_i`` and ``actuator_limited`` (1 where a torque, voltage or current limit was active).
The ``inputs`` of a row are then the wheel torques at its instant (with actuators they vary
between samples); ``commanded_inputs`` stay the controller's torques.

Integration
-----------
Between samples the plant is integrated with the torques held:

* ``"rk45"``, ``"dop853"``, ``"lsoda"``: scipy's error-controlled solvers (the ones behind
  ``scipy.integrate.solve_ivp``), restarted at every sample so the jump of the held torques
  never sits inside a step; the step size reached in one interval seeds the next.
* ``"rk4"``: classical fixed-step Runge-Kutta, ``rk4_substeps`` steps per sample period.

Every interval is also split at the start and end times of the disturbances, so a pulse acts on
exactly ``[start, start + duration)`` and its impulse is integrated exactly.

Stopping
--------
The run ends early, keeping the data up to the stop and saying why (``status``, ``t_end``,
``reason``):

* ``"fell"``: the tilt ``arccos(cos(phi) cos(theta))`` exceeded ``fall_tilt``. The crossing is
  located to ~1e-12 s on the integrator's continuous extension (dense output; for RK4 a partial
  step), so the last row has tilt = ``fall_tilt``. Crossings are checked at step ends: a tilt
  excursion that starts and ends inside one integrator step is not seen.
* ``"diverged"``: the state or its derivative became non-finite (or the plant raised an
  ``ArithmeticError``); the last row is the last state known to be finite.
* ``"failed"``: the integrator gave up (step size too small), or the controller returned
  non-finite torques.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.integrate import DOP853, LSODA, RK45, OdeSolver
from scipy.optimize import brentq

from ballbot.actuators import ActuatorModel
from ballbot.controllers.base import Controller, ReferenceSample
from ballbot.errors import BallbotInputError
from ballbot.estimators.definition import EstimatorSpec, LawEstimator
from ballbot.imu import ImuModel
from ballbot.models.base import Plant
from ballbot.models.states import IX, STATE
from ballbot.sensors import SensorModel, SensorSuite, make_rng, wheel_speed_function
from ballbot.simulation.disturbances import Disturbance, breakpoints, describe
from ballbot.simulation.grid import time_grid
from ballbot.simulation.rawpath import RawPath, build_raw_path
from ballbot.simulation.references import Hold, Reference
from ballbot.simulation.result import (
    COMMAND_SUFFIX,
    REFERENCE_NAMES,
    SimResult,
    tilt_angle,
)

INTEGRATORS: tuple[str, ...] = ("rk45", "dop853", "lsoda", "rk4")
"""Accepted values of ``integrator``."""

_SOLVERS: dict[str, type[OdeSolver]] = {"rk45": RK45, "dop853": DOP853, "lsoda": LSODA}


class _NonFiniteDerivative(ArithmeticError):
    """Raised inside the right-hand side when the plant returns a non-finite derivative."""

    def __init__(self, t: float) -> None:
        super().__init__(f"non-finite state derivative at t = {t:.9g} s")
        self.t = t


@dataclass
class _Stop:
    """Why and where an interval's integration stopped early."""

    status: str
    t: float
    x: np.ndarray
    reason: str


def simulate(
    plant: Plant,
    controller: Controller,
    *,
    x0: np.ndarray | Sequence[float],
    t_final: float,
    reference: Reference | None = None,
    disturbances: Sequence[Disturbance] = (),
    torque_limit: float | np.ndarray | Sequence[float] | None = None,
    fall_tilt: float | None = math.radians(30),
    integrator: str = "rk45",
    rtol: float = 1e-7,
    atol: float = 1e-9,
    max_step: float | None = None,
    rk4_substeps: int = 15,
    sensors: SensorModel | None = None,
    actuators: ActuatorModel | None = None,
    delay_steps: int = 0,
    seed: int | np.random.Generator | None = None,
    imu: ImuModel | None = None,
    estimator: EstimatorSpec | LawEstimator | None = None,
) -> SimResult:
    """Simulate a plant under a sampled controller with zero-order hold.

    Parameters
    ----------
    plant : Plant
        Continuous-time model (see :class:`ballbot.models.base.Plant`).
    controller : Controller
        Discrete-time controller; ``controller.dt`` is the sample period [s] and
        ``controller.n_outputs`` must equal the plant's number of inputs. It is ``reset()``
        before the run.
    x0 : array_like, shape (10,)
        Initial state, in the order of :data:`ballbot.models.states.STATE_NAMES`.
    t_final : float
        End time [s], > 0.
    reference : Reference, optional
        Reference trajectory; default :class:`~ballbot.simulation.references.Hold` at the
        origin with zero yaw.
    disturbances : sequence of ForceImpulse or TorquePulse
        External pulses on the body.
    torque_limit : float or array_like, shape (n_u,), optional
        Saturation of each actuator torque, ``|u_i| <= torque_limit_i`` [N m], >= 0;
        ``None`` for none.
    fall_tilt : float or None
        Tilt beyond which the robot counts as fallen and the run stops [rad]; ``None``
        disables the check.
    integrator : {"rk45", "dop853", "lsoda", "rk4"}
        Integration method between samples (see the module docstring).
    rtol, atol : float
        Relative and absolute tolerances of the error-controlled integrators.
    max_step : float, optional
        Largest step of the error-controlled integrators [s]; default unbounded.
    rk4_substeps : int
        RK4 steps per sample period (``integrator="rk4"`` only), >= 1.
    sensors : SensorModel, optional
        Sensor model: the controller receives its estimate instead of the true state.
    actuators : ActuatorModel, optional
        Motor drivers between the controller's torques and the plant (voltage command,
        electrical dynamics, voltage and current limits, backlash).
    delay_steps : int
        Computation delay: samples between computing a command and applying it, >= 0.
    seed : int or numpy.random.Generator, optional
        Seed of the sensor noise (``None``: fresh entropy, not reproducible).
    imu : ImuModel, optional
        Raw sensors (:mod:`ballbot.imu`), sampled ``controller.dt / imu.sample_time`` times per
        controller period; given with ``estimator`` and not with ``sensors``.
    estimator : EstimatorSpec or LawEstimator, optional
        What turns the raw readings into the state the controller receives
        (:mod:`ballbot.estimators`; a spec is built for the plant's robot, the IMU and ``x0``).

    Returns
    -------
    SimResult
        Recorded at every controller sample plus the final time; ``status`` says how the run
        ended.

    Raises
    ------
    BallbotInputError
        For invalid arguments (shapes, non-positive times, unknown integrator, ...).
    """
    n_x = len(plant.state)
    n_u = len(plant.inputs)
    x = np.array(x0, dtype=float)
    if x.shape != (n_x,) or not np.all(np.isfinite(x)):
        raise BallbotInputError(f"x0 must be {n_x} finite numbers, got shape {x.shape}")
    t_final = _positive_finite(t_final, "t_final [s]")
    dt = _positive_finite(controller.dt, "controller.dt [s]")
    if int(controller.n_outputs) != n_u:
        raise BallbotInputError(
            f"controller gives {controller.n_outputs} torques but plant '{plant.name}' has "
            f"{n_u} inputs ({', '.join(s.name for s in plant.inputs)})"
        )
    method = str(integrator).lower()
    if method not in INTEGRATORS:
        raise BallbotInputError(
            f"integrator '{integrator}' is not known (use one of: {', '.join(INTEGRATORS)})"
        )
    if method == "rk4":
        if isinstance(rk4_substeps, bool) or int(rk4_substeps) != rk4_substeps or rk4_substeps < 1:
            raise BallbotInputError(f"rk4_substeps must be an integer >= 1, got {rk4_substeps!r}")
        rk4_substeps = int(rk4_substeps)
    else:
        rtol = _positive_finite(rtol, "rtol")
        atol = _positive_finite(atol, "atol")
        max_step = math.inf if max_step is None else _positive_finite(max_step, "max_step [s]")
    limit = _torque_limit(torque_limit, n_u)
    if isinstance(delay_steps, bool) or int(delay_steps) != delay_steps or delay_steps < 0:
        raise BallbotInputError(f"delay_steps must be an integer >= 0, got {delay_steps!r}")
    if sensors is not None and not isinstance(sensors, SensorModel):
        raise BallbotInputError(f"sensors must be a SensorModel or None, got {sensors!r}")
    if actuators is not None and not isinstance(actuators, ActuatorModel):
        raise BallbotInputError(f"actuators must be an ActuatorModel or None, got {actuators!r}")
    if (imu is None) != (estimator is None):
        raise BallbotInputError("imu (the raw sensors) and estimator (what turns them into the "
                                "state) are given together")
    if imu is not None and sensors is not None:
        raise BallbotInputError("give either sensors (filtered angles and odometry) or imu with "
                                "estimator (raw sensors), not both")
    hw = None
    raw = None
    if (sensors is not None or actuators is not None or delay_steps > 0
            or imu is not None):
        rng = make_rng(seed)
        if imu is not None:
            raw = build_raw_path(plant, dt, imu, estimator, x, rng)
        hw = _Hardware(plant, dt, sensors, actuators, int(delay_steps), rng, raw)
        x = hw.initial_state(x)
    cos_fall = _cos_fall(fall_tilt)
    reference = Hold() if reference is None else reference
    disturbances = tuple(disturbances)
    # the control intervals and their segments: ballbot.simulation.grid, shared with the
    # compiled loop
    grid = time_grid(dt, t_final, breakpoints(disturbances),
                     rk4_substeps if method == "rk4" else 1,
                     1 if raw is None else raw.samples_per_period)

    i_phi, i_theta = IX["phi"], IX["theta"]

    def fallen_margin(state: np.ndarray) -> float:
        """cos(tilt) - cos(fall_tilt): < 0 once fallen (smooth, unlike the arccos)."""
        return float(np.cos(state[i_phi]) * np.cos(state[i_theta]) - cos_fall)

    rec = _Recorder()
    controller.reset()
    n_intervals = grid.n_intervals
    u = np.zeros(n_u)
    u_cmd = np.zeros(n_u)
    stop: _Stop | None = None
    h_hint: float | None = None
    rhs: Callable[[float, np.ndarray], np.ndarray] | None = None  # the last segment's

    if fallen_margin(x) < 0.0:
        # Already beyond the limit: record the first sample and stop.
        ref = reference.sample(0.0)
        if raw is not None:
            hw.imu_sample(0.0, x, None)
        meas = x.copy() if hw is None else hw.measure(0.0, x)
        u_cmd = np.asarray(controller.step(0.0, meas, ref), dtype=float)
        u = _saturate(u_cmd, limit) if np.all(np.isfinite(u_cmd)) else np.zeros(n_u)
        if hw is not None:
            u = hw.apply(u, u_cmd, x)
        rec.append(0.0, x[:n_x], u, u_cmd, ref, controller.signals())
        stop = _Stop("fell", 0.0, x, _fall_reason(x, fall_tilt, 0.0, "initial state"))
        n_intervals = 0

    for k in range(n_intervals):
        t_k = float(grid.it0[k])
        ref = reference.sample(t_k)
        if raw is not None:  # the IMU samples before the new command acts
            hw.imu_sample(t_k, x, rhs)
        meas = x.copy() if hw is None else hw.measure(t_k, x)
        u_new = np.asarray(controller.step(t_k, meas, ref), dtype=float)
        if u_new.shape != (n_u,):
            raise ValueError(
                f"controller returned torques of shape {u_new.shape}, expected ({n_u},)"
            )
        if not np.all(np.isfinite(u_new)):
            if hw is not None:
                hw.record(x, repeat=True)
            rec.append(t_k, x[:n_x], u, u_new, ref, controller.signals())
            stop = _Stop(
                "failed", t_k, x,
                f"controller returned non-finite torques {u_new.tolist()} at t = {t_k:.6g} s",
            )
            break
        u_cmd = u_new
        u = _saturate(u_cmd, limit)
        if hw is not None:
            u = hw.apply(u, u_cmd, x)
            hw.hold_imu()
        rec.append(t_k, x[:n_x], u, u_cmd, ref, controller.signals())

        for s0, s1, n_sub, sample in grid.sampled_segments(k):
            if sample and raw is not None and s0 != t_k:  # an IMU sample inside the period
                hw.imu_sample(s0, x, rhs)
                hw.hold_imu()
            mid = 0.5 * (s0 + s1)
            active = tuple(d for d in disturbances if d.active(mid))
            rhs = _make_rhs(plant, u, active) if hw is None else hw.rhs(active)
            with np.errstate(all="ignore"):
                if method == "rk4":
                    x, stop = _integrate_rk4(rhs, s0, s1, x, n_sub, fallen_margin)
                else:
                    x, stop, h_hint = _integrate_ode(
                        _SOLVERS[method], rhs, s0, s1, x, rtol, atol, max_step, h_hint,
                        fallen_margin, method,
                    )
            if stop is not None:
                if stop.status == "fell":
                    stop.reason = _fall_reason(stop.x, fall_tilt, stop.t, "")
                break
        if stop is not None:
            break

    if stop is None:
        stop = _Stop("ok", t_final, x, f"reached t_final = {t_final:.6g} s")
    if stop.t > rec.last_time:
        if hw is not None:
            u = hw.final_torque(stop.x)
            hw.record(stop.x, repeat=True)
        rec.append(stop.t, stop.x[:n_x], u, u_cmd, reference.sample(stop.t), None)

    reserved = reserved_names(plant)
    extra_signals: dict[str, np.ndarray] = {}
    extra_units: dict[str, str] = {}
    if hw is not None:
        extra_signals, extra_units = hw.signal_arrays()
        reserved |= set(extra_signals)
    signals, units = rec.signal_arrays(controller.signal_units(), reserved)
    signals |= extra_signals
    units |= extra_units
    settings: dict[str, object] = {
        "dt_s": dt,
        "t_final_s": t_final,
        "integrator": method,
        "torque_limit_Nm": None if limit is None else limit.tolist(),
        # the controller clips its own output too (before the loop): with this the metrics
        # tell a torque at the limit (saturated) from one below it
        "controller_torque_limit_Nm": limit_list(getattr(controller, "torque_limit", None), n_u),
        "fall_tilt_rad": None if fall_tilt is None else float(fall_tilt),
    }
    if method == "rk4":
        settings["rk4_substeps"] = rk4_substeps
    else:
        settings.update(rtol=rtol, atol=atol, max_step_s=None if math.isinf(max_step) else max_step)
    if hw is not None:
        settings.update(
            sensors=None if sensors is None else sensors.describe(),
            **({} if raw is None else raw.describe()),
            actuators=None if actuators is None else actuators.describe(),
            delay_steps=int(delay_steps),
            seed=(None if seed is None else int(seed) if isinstance(seed, numbers.Integral)
                  else "numpy Generator"),
        )
    return SimResult(
        time=np.array(rec.time),
        states=np.array(rec.states).reshape(-1, n_x),
        inputs=np.array(rec.inputs).reshape(-1, n_u),
        commanded_inputs=np.array(rec.commands).reshape(-1, n_u),
        references=np.array(rec.refs).reshape(-1, len(REFERENCE_NAMES)),
        signals=signals,
        signal_units=units,
        status=stop.status,
        t_end=stop.t,
        reason=stop.reason,
        plant_name=str(plant.name),
        robot_name=str(plant.robot.name),
        controller_name=str(getattr(controller, "name", type(controller).__name__)),
        reference_name=str(getattr(reference, "name", type(reference).__name__)),
        input_names=tuple(s.name for s in plant.inputs),
        input_units=tuple(s.unit for s in plant.inputs),
        state_names=tuple(s.name for s in plant.state),
        state_units=tuple(s.unit for s in plant.state),
        settings=settings,
        disturbances=tuple(describe(d) for d in disturbances),
        imu_samples={} if raw is None else raw.samples(n_x),
    )


# --------------------------------------------------------------------------- real-robot effects
class _Hardware:
    """Sensors, computation delay and motor drivers between the controller and the plant.

    The ODE state is augmented: ``z = [x (n_x), wheel angles (n_u), actuator states]``; the
    wheel angles integrate the plant's wheel speeds (zero at t = 0), the actuator states are
    those of :meth:`ActuatorModel.state_signals`. Per-row signals are collected here.
    """

    def __init__(self, plant: Plant, dt: float, sensors: SensorModel | None,
                 actuators: ActuatorModel | None, delay_steps: int,
                 rng: np.random.Generator, raw: RawPath | None = None) -> None:
        self.plant = plant
        self.n_x = len(plant.state)
        self.n_u = n_u = len(plant.inputs)
        self.wheel_speeds = wheel_speed_function(plant)
        self.suite: SensorSuite | None = (None if sensors is None
                                          else sensors.build(plant, dt, rng))
        self.act = actuators
        self.delay_steps = delay_steps
        self.i_w = slice(self.n_x, self.n_x + n_u)
        n_a = 0 if actuators is None else actuators.n_states(n_u)
        self.i_a = slice(self.n_x + n_u, self.n_x + n_u + n_a)
        self._queue: list[tuple[np.ndarray, bool]] = []
        self.held = np.zeros(n_u)          # torque demand held over the interval [N m]
        self.voltage = np.zeros(n_u)       # applied voltage [V]
        self.voltage_demand = np.zeros(n_u)
        self.limited = False
        self._meas: np.ndarray | None = None
        self.rows: dict[str, list[float]] = {}
        self.units: dict[str, str] = {}
        self.raw = raw

    def initial_state(self, x0: np.ndarray) -> np.ndarray:
        """z at t = 0 from the plant state; resets the sensors."""
        parts = [x0, np.zeros(self.n_u)]
        if self.act is not None:
            parts.append(self.act.initial_state(self.wheel_speeds(x0)))
        if self.suite is not None:
            self.suite.reset(x0)
        if self.raw is not None:
            self.raw.reset()
        return np.concatenate(parts)

    def imu_sample(self, t: float, z: np.ndarray,
                   rhs: Callable[[float, np.ndarray], np.ndarray] | None) -> None:
        """One sample of the raw sensors and the estimator at ``t`` (module docstring).

        ``rhs`` is the right-hand side of the segment that ends at ``t`` (None at the start:
        the torques held so far, zero, and no disturbance), so the accelerometer reads the
        accelerations just before ``t``.
        """
        assert self.raw is not None
        f = self.rhs(()) if rhs is None else rhs
        x = z[:self.n_x]
        x_dot = np.asarray(f(t, z), dtype=float)[:self.n_x]
        self.raw.sample(t, x, x_dot, z[self.i_w], self.held)

    def hold_imu(self) -> None:
        """Note the torque demand (and voltages) held from the latest IMU sample on."""
        if self.raw is not None:
            self.raw.hold(self.held, None if self.act is None else self.voltage)

    def measure(self, t: float, z: np.ndarray) -> np.ndarray:
        """What the controller receives at ``t``."""
        x = z[:self.n_x]
        if self.raw is not None:
            assert self.raw.estimate is not None  # imu_sample comes first
            self._meas = self.raw.estimate.copy()
        elif self.suite is None:
            self._meas = x.copy()
        else:
            self._meas = self.suite.measure(t, x, z[self.i_w], self.wheel_speeds(x))
        return self._meas.copy()

    def apply(self, u: np.ndarray, u_cmd: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Take the controller's (clipped) torques at a sample; returns the wheel torques now."""
        clipped = bool(np.any(u != u_cmd))
        self._queue.append((u.copy(), clipped))
        if len(self._queue) > self.delay_steps:
            self.held, clipped = self._queue.pop(0)
        else:
            self.held, clipped = np.zeros(self.n_u), False
        x = z[:self.n_x]
        if self.act is None:
            tau = self.held.copy()
            self.limited = clipped
        else:
            speed = (self.wheel_speeds(x) if self.suite is None or self.suite.last is None
                     else self.suite.last.wheel_speeds)
            self.voltage_demand, self.voltage = self.act.voltage(self.held, speed)
            tau, _, _, lim = self.act.evaluate(self.voltage, self.wheel_speeds(x), z[self.i_a])
            self.limited = clipped or lim or bool(np.any(self.voltage != self.voltage_demand))
        self.record(z, repeat=False)
        return tau

    def final_torque(self, z: np.ndarray) -> np.ndarray:
        """Wheel torques at the end of the run (the held voltage at the final state)."""
        if self.act is None:
            return self.held.copy()
        x = z[:self.n_x]
        return self.act.evaluate(self.voltage, self.wheel_speeds(x), z[self.i_a])[0]

    def rhs(self, active: tuple[Disturbance, ...]) -> Callable[[float, np.ndarray], np.ndarray]:
        """Right-hand side of the augmented ODE over one interval."""
        plant, n_x, act = self.plant, self.n_x, self.act
        held, voltage, i_a = self.held.copy(), self.voltage.copy(), self.i_a
        speeds = self.wheel_speeds

        def rhs(t: float, z: np.ndarray) -> np.ndarray:
            x = z[:n_x]
            q_ext = None
            if active:
                q_ext = np.sum([d.generalized_force(plant, x) for d in active], axis=0)
            w = speeds(x)
            if act is None:
                tau, da = held, None
            else:
                tau, _, da, _ = act.evaluate(voltage, w, z[i_a])
            dx = np.asarray(plant.dynamics(t, x, tau, q_ext), dtype=float)
            out = np.concatenate([dx, w] if da is None else [dx, w, da])
            if not np.all(np.isfinite(out)):
                raise _NonFiniteDerivative(t)
            return out

        return rhs

    def _put(self, name: str, unit: str, value: float) -> None:
        self.rows.setdefault(name, []).append(float(value))
        self.units[name] = unit

    def record(self, z: np.ndarray, *, repeat: bool) -> None:
        """Add the extra signals of a row.

        The measurement, voltages and limit flag are those of the last sample; ``repeat`` marks
        a row without a sample of its own (the end of the run).
        """
        x = z[:self.n_x]
        meas = self._meas if self._meas is not None else x
        for sig, v in zip(STATE, meas, strict=False):
            self._put(sig.name + "_meas", sig.unit, v)
        speeds = self.wheel_speeds(x)
        for i in range(self.n_u):
            self._put(f"wheel_angle_{i + 1}", "rad", z[self.n_x + i])
            self._put(f"wheel_speed_{i + 1}", "rad/s", speeds[i])
        if self.suite is not None:
            last = self.suite.last
            est = last.wheel_speeds if last is not None else np.zeros(self.n_u)
            enc = last.encoder_angles if last is not None else np.zeros(self.n_u)
            for i in range(self.n_u):
                self._put(f"wheel_speed_meas_{i + 1}", "rad/s", est[i])
                self._put(f"encoder_angle_{i + 1}", "rad", enc[i])
        if self.raw is not None:
            for name, unit, value in self.raw.row_signals(x):
                self._put(name, unit, value)
        if self.act is not None:
            current = self.act.evaluate(self.voltage, speeds, z[self.i_a])[1]
            for i in range(self.n_u):
                self._put(f"voltage_{i + 1}", "V", self.voltage[i])
                self._put(f"voltage_cmd_{i + 1}", "V", self.voltage_demand[i])
                self._put(f"current_{i + 1}", "A", current[i])
            if self.act.has_backlash:
                off = self.i_a.start + (self.n_u if self.act.inductive else 0)
                for i in range(self.n_u):
                    self._put(f"gear_gap_{i + 1}", "rad", z[off + i])
                    self._put(f"motor_speed_{i + 1}", "rad/s", z[off + self.n_u + i])
        self._put("actuator_limited", "1", float(self.limited))

    def signal_arrays(self) -> tuple[dict[str, np.ndarray], dict[str, str]]:
        """The collected rows as arrays, with units."""
        arrays = {k: np.array(v, dtype=float) for k, v in self.rows.items()}
        return arrays, {k: self.units[k] for k in arrays}


# --------------------------------------------------------------------------- integration
def _make_rhs(
    plant: Plant, u: np.ndarray, active: tuple[Disturbance, ...]
) -> Callable[[float, np.ndarray], np.ndarray]:
    """Right-hand side with the held torques and the active disturbances."""
    u = u.copy()

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        q_ext = None
        if active:
            q_ext = np.sum([d.generalized_force(plant, x) for d in active], axis=0)
        dx = np.asarray(plant.dynamics(t, x, u, q_ext), dtype=float)
        if not np.all(np.isfinite(dx)):
            raise _NonFiniteDerivative(t)
        return dx

    return rhs


def _integrate_ode(
    solver_cls: type[OdeSolver],
    rhs: Callable[[float, np.ndarray], np.ndarray],
    t0: float,
    t1: float,
    x0: np.ndarray,
    rtol: float,
    atol: float,
    max_step: float,
    h_hint: float | None,
    fallen_margin: Callable[[np.ndarray], float],
    method: str,
) -> tuple[np.ndarray, _Stop | None, float | None]:
    """Integrate over [t0, t1] with a scipy solver; returns (x(t1), stop, step hint)."""
    kwargs: dict[str, float] = {}
    if h_hint is not None and h_hint > 0.0:
        kwargs["first_step"] = min(h_hint, t1 - t0)
    t_prev, x_prev = t0, x0.copy()
    try:
        solver = solver_cls(rhs, t0, x0.copy(), t1, rtol=rtol, atol=atol, max_step=max_step,
                            **kwargs)
        while solver.status == "running":
            message = solver.step()
            if solver.status == "failed":
                return x_prev, _Stop(
                    "failed", t_prev, x_prev,
                    f"integrator {method} failed at t = {t_prev:.9g} s: {message}",
                ), None
            t_new, x_new = float(solver.t), np.array(solver.y, dtype=float)
            if not np.all(np.isfinite(x_new)):
                return x_prev, _diverged(t_prev, x_prev, t_new), None
            if fallen_margin(x_new) < 0.0:
                dense = solver.dense_output()
                t_f = _crossing(lambda t, d=dense: fallen_margin(d(t)), t_prev, t_new)
                x_f = np.array(dense(t_f), dtype=float) if t_f < t_new else x_new
                return x_f, _Stop("fell", t_f, x_f, ""), None
            t_prev, x_prev = t_new, x_new
    except ArithmeticError as exc:
        t_bad = exc.t if isinstance(exc, _NonFiniteDerivative) else None
        return x_prev, _diverged(t_prev, x_prev, t_bad, exc), None
    h_next = getattr(solver, "h_abs", None)
    return x_prev, None, (float(h_next) if h_next is not None else None)


def _rk4_step(
    rhs: Callable[[float, np.ndarray], np.ndarray], t: float, x: np.ndarray, h: float
) -> np.ndarray:
    k1 = rhs(t, x)
    k2 = rhs(t + 0.5 * h, x + 0.5 * h * k1)
    k3 = rhs(t + 0.5 * h, x + 0.5 * h * k2)
    k4 = rhs(t + h, x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _integrate_rk4(
    rhs: Callable[[float, np.ndarray], np.ndarray],
    t0: float,
    t1: float,
    x0: np.ndarray,
    n_steps: int,
    fallen_margin: Callable[[np.ndarray], float],
) -> tuple[np.ndarray, _Stop | None]:
    """``n_steps`` equal RK4 steps over [t0, t1]; returns (x(t1), stop)."""
    h = (t1 - t0) / n_steps
    x = x0.copy()
    for i in range(n_steps):
        t = t0 + i * h
        h_i = (t1 - t) if i == n_steps - 1 else h
        try:
            x_new = _rk4_step(rhs, t, x, h_i)
            if not np.all(np.isfinite(x_new)):
                return x, _diverged(t, x, t + h_i)
            if fallen_margin(x_new) < 0.0:
                # Locate the crossing on the RK4 step of variable length from (t, x).
                s = _crossing(
                    lambda s, t=t, x=x: fallen_margin(_rk4_step(rhs, t, x, s)), 0.0, h_i
                )
                x_f = _rk4_step(rhs, t, x, s) if s < h_i else x_new
                return x_f, _Stop("fell", t + s, x_f, "")
        except ArithmeticError as exc:
            t_bad = exc.t if isinstance(exc, _NonFiniteDerivative) else None
            return x, _diverged(t, x, t_bad, exc)
        x = x_new
    return x, None


def _crossing(g: Callable[[float], float], a: float, b: float) -> float:
    """Root of g on [a, b] where g(a) >= 0 > g(b); ``b`` if the root cannot be bracketed."""
    ga = g(a)
    if not math.isfinite(ga) or ga < 0.0:
        return b
    if ga == 0.0:
        return a
    xtol = max(1e-13, 4.0 * np.finfo(float).eps * max(abs(a), abs(b)))
    return float(brentq(g, a, b, xtol=xtol, rtol=4.0 * np.finfo(float).eps, maxiter=200))


def _diverged(
    t_last: float, x_last: np.ndarray, t_bad: float | None, exc: BaseException | None = None
) -> _Stop:
    where = f" at t = {t_bad:.9g} s" if t_bad is not None else ""
    what = str(exc) if exc is not None and not isinstance(exc, _NonFiniteDerivative) else ""
    detail = f" ({type(exc).__name__}: {what})" if what else ""
    return _Stop(
        "diverged", t_last, x_last.copy(),
        f"state or its derivative became non-finite{where}{detail}; the data end at the last "
        f"finite state, t = {t_last:.9g} s",
    )


# --------------------------------------------------------------------------- helpers
def _positive_finite(value: object, what: str) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise BallbotInputError(f"{what} must be a number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise BallbotInputError(f"{what} must be finite and > 0, got {value!r}")
    return v


def _torque_limit(value: object, n_u: int) -> np.ndarray | None:
    if value is None:
        return None
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = np.array([math.nan])
    if arr.ndim == 0:
        arr = np.full(n_u, float(arr))
    if arr.shape != (n_u,) or np.any(np.isnan(arr)) or np.any(arr < 0.0):
        raise BallbotInputError(
            f"torque_limit must be a number or {n_u} numbers, each >= 0 [N m], got {value!r}"
        )
    return arr


def limit_list(value: object, n_u: int) -> list[float] | None:
    """Torque limits as one number per actuator [N m], for a result's ``settings``.

    ``value`` is a number, one per actuator, or None; None (and a limit that is infinite for
    every actuator, or not a number) gives None: no limit.
    """
    if value is None:
        return None
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (n_u,))
    except (TypeError, ValueError):
        return None
    if not np.any(np.isfinite(arr)):
        return None
    return [float(v) for v in arr]


def _saturate(u: np.ndarray, limit: np.ndarray | None) -> np.ndarray:
    return u.copy() if limit is None else np.clip(u, -limit, limit)


def _cos_fall(fall_tilt: float | None) -> float:
    if fall_tilt is None:
        return -2.0  # never reached: cos(tilt) >= -1
    v = float(fall_tilt)
    if not (0.0 < v <= math.pi):
        raise BallbotInputError(f"fall_tilt must be in (0, pi] rad or None, got {fall_tilt!r}")
    return -2.0 if v == math.pi else math.cos(v)


def _fall_reason(x: np.ndarray, fall_tilt: float | None, t: float, where: str) -> str:
    tilt = math.degrees(float(tilt_angle(x[IX["phi"]], x[IX["theta"]])))
    limit = math.degrees(float(fall_tilt)) if fall_tilt is not None else math.nan
    prefix = f"{where}: " if where else ""
    return (f"{prefix}tilt {tilt:.2f} deg exceeded the fall limit {limit:.2f} deg "
            f"at t = {t:.6g} s")


def reserved_names(plant: Plant) -> set[str]:
    """Column names of a result that a controller signal may not take (time, tilt, references,
    the plant's states and inputs, the commands)."""
    names = {"t", "tilt", *REFERENCE_NAMES}
    names.update(s.name for s in plant.state)
    for s in plant.inputs:
        names.update((s.name, s.name + COMMAND_SUFFIX))
    return names


class _Recorder:
    """Rows of the result, appended at every sample and at the end."""

    def __init__(self) -> None:
        self.time: list[float] = []
        self.states: list[np.ndarray] = []
        self.inputs: list[np.ndarray] = []
        self.commands: list[np.ndarray] = []
        self.refs: list[list[float]] = []
        self.signal_rows: list[dict[str, float]] = []

    @property
    def last_time(self) -> float:
        return self.time[-1] if self.time else -math.inf

    def append(
        self,
        t: float,
        x: np.ndarray,
        u: np.ndarray,
        u_cmd: np.ndarray,
        ref: ReferenceSample,
        signals: dict[str, float] | None,
    ) -> None:
        """Add a row; ``signals=None`` repeats the previous row's controller signals."""
        self.time.append(float(t))
        self.states.append(np.array(x, dtype=float))
        self.inputs.append(np.array(u, dtype=float))
        self.commands.append(np.array(u_cmd, dtype=float))
        pos = np.asarray(ref.position, dtype=float).reshape(2)
        vel = np.asarray(ref.velocity, dtype=float).reshape(2)
        self.refs.append([pos[0], pos[1], vel[0], vel[1], float(ref.yaw), float(ref.yaw_rate)])
        if signals is None:
            signals = self.signal_rows[-1] if self.signal_rows else {}
        self.signal_rows.append({k: float(v) for k, v in signals.items()})

    def signal_arrays(
        self, units: dict[str, str], reserved: set[str]
    ) -> tuple[dict[str, np.ndarray], dict[str, str]]:
        """Controller signals as arrays (nan where a row lacks one); clashing names prefixed."""
        keys: dict[str, None] = {}
        for row in self.signal_rows:
            keys.update(dict.fromkeys(row))
        arrays: dict[str, np.ndarray] = {}
        out_units: dict[str, str] = {}
        for key, name in controller_signal_names(keys, reserved).items():
            arrays[name] = np.array([row.get(key, math.nan) for row in self.signal_rows])
            out_units[name] = str(units.get(key, ""))
        return arrays, out_units


def controller_signal_names(keys: Iterable[str], reserved: set[str]) -> dict[str, str]:
    """The result's column name of each controller signal, in order: the signal's own name,
    prefixed with ``ctrl_`` while it clashes with a reserved name (:func:`reserved_names`, the
    hardware's signals) or an earlier signal's column."""
    out: dict[str, str] = {}
    taken: set[str] = set()
    for key in keys:
        name = key
        while name in reserved or name in taken:
            name = "ctrl_" + name
        out[key] = name
        taken.add(name)
    return out
