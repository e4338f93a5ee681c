"""The fit of :func:`identify`: windows, unknowns, residuals, Jacobian, intervals.

Method (``docs/identification.md`` says why): **output error over short windows** (multiple
shooting without continuity constraints). Each log is cut into windows of ``window`` seconds.
Over each window the package's model (:func:`ballbot.models.factory.make_plant`, the robot with
the free parameters in it) is integrated open loop from an initial state of its own, with the
logged torques (or voltages through the motor law) held row by row, and the raw sensors of
:mod:`ballbot.imu` predict what the gyro, the accelerometer and the encoders read at every row.
:func:`scipy.optimize.least_squares` ("trf", bounds) fits, together,

* the free robot parameters (named by their robot-file path, ``body.com_height``),
* per log, the gyro's and the accelerometer's constant biases (``sensor_bias``),
* per window, the initial state (tilt, velocities, rates; the position does not enter the
  readings and the 3D model's dynamics do not depend on the heading) and the encoders' angles
  at its start,

to the logged readings, each residual divided by its sensor's noise (per log and sensor: the
log's or the robot file's noise, then re-estimated from the fit's residuals, ``reweight``).
Short windows keep the open-loop unstable model near the data; fitting the readings
themselves keeps the sensor noise where it is, in the outputs, so the estimate is not biased by
noisy regressors (which an equation error on differentiated, estimated states would be). The
window states start from an estimator run over the log (:mod:`ballbot.estimators`, the EKF).

Scaling and intervals: each free parameter is fitted as ``p = p0 + s theta`` with ``s = |p0|``
(a typical value where ``p0 = 0``); least_squares scales the unknowns by its Jacobian. At the
solution the covariance of all unknowns is ``s^2 (J^T J)^-1`` with ``J`` the weighted Jacobian
and ``s^2`` the residual variance per degree of freedom; a parameter's 95 % interval is
``+-1.96`` standard deviations, its correlations those of the covariance's parameter block.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError, short_path
from ballbot.identification.parameters import FreeParameter, parse_free, with_values
from ballbot.params import RobotParams

Z95 = 1.959963984540054
"""Two-sided 95 % quantile of the standard normal distribution."""

MODELS = ("3d", "planar")

REWEIGHT_CHANGE = 0.25
"""Relative change of a sensor's noise estimate that makes :func:`identify` fit again."""

DENSE_LIMIT = 20_000_000
"""Most entries of a dense Jacobian (160 MB); beyond, it is sparse and the steps are LSMR's."""


# --------------------------------------------------------------------------- options
@dataclass(frozen=True)
class IdentifyOptions:
    """How the fit runs.

    Attributes
    ----------
    window : float
        Window length [s] (default 0.5: a few times the unstable mode's time constant of a
        person-sized ballbot; shorter for a faster, smaller robot).
    max_step : float
        Largest RK4 step of the window integration [s] (default 0.02: one step per row at
        50 Hz and faster; RK4's error there is far below a sensor's noise).
    sensor_bias : bool
        Fit each log's constant gyro and accelerometer biases.
    reweight : bool
        Re-estimate each log's noise per sensor (gyro, accelerometer, encoders) from the
        residuals of a first fit, and fit again where one changed by more than
        :data:`REWEIGHT_CHANGE`.
    initial_states : {"estimator", "truth"}
        Where the window states start: an EKF over the log's readings, or (simulated logs) the
        logged true state.
    inputs : {"auto", "torque", "voltage"}
        What drives the model: the logged torques, or the logged voltages through the robot's
        L = 0 motor law (needed to fit ``motor.*``; ``auto``: voltages exactly then).
    max_nfev : int
        Most function evaluations per fit.
    """

    window: float = 0.5
    max_step: float = 0.02
    sensor_bias: bool = True
    reweight: bool = True
    initial_states: str = "estimator"
    inputs: str = "auto"
    max_nfev: int = 60

    def __post_init__(self) -> None:
        for name in ("window", "max_step"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0.0):
                raise BallbotInputError(f"--{name.replace('_', '-')} {v!r}: a time > 0 s is "
                                        "required")
        if self.initial_states not in ("estimator", "truth"):
            raise BallbotInputError(f"initial_states {self.initial_states!r:.40}: allowed "
                                    "estimator, truth")
        if self.inputs not in ("auto", "torque", "voltage"):
            raise BallbotInputError(f"inputs {self.inputs!r:.40}: allowed auto, torque, "
                                    "voltage")


# --------------------------------------------------------------------------- the data
SENSOR_GROUPS = ("gyro", "accelerometer", "encoders")
"""The sensors whose residuals share a noise (a weight) per log."""
_SIGMA_FLOOR = 1e-12  # a noise-free log's residuals are round-off, not zero
_DEFAULT_SIGMA = {"gyro": 1e-3, "accelerometer": 1e-2, "encoders": 1e-3}
"""Noise [rad/s, m/s^2, rad] of the first pass where neither the log nor the robot says."""


def group_slices(n: int) -> dict[str, slice]:
    """The columns of each of :data:`SENSOR_GROUPS` in a raw reading of ``n`` encoders."""
    return {"gyro": slice(0, 3), "accelerometer": slice(3, 6), "encoders": slice(6, 6 + n)}


def _sensor_sigma(log: Any, imu: Any, counts: int, dt: float) -> tuple[dict[str, float],
                                                                     set[str]]:
    """Per-sample noise of a log's sensors, the first pass's weights: the log's own (a
    simulated log says), else the robot file's, else :data:`_DEFAULT_SIGMA`; and the sensors
    whose noise was stated (not a default)."""
    details = (log.meta.details or {}).get("imu") or {}

    def density(section: str, key: str, fallback: float) -> float:
        try:
            return float(details[section][key])
        except (KeyError, TypeError, ValueError):
            return fallback

    stated = {"gyro": density("gyro", "noise_density_rad_per_s_per_sqrt_hz",
                              imu.gyro.noise_density) / math.sqrt(dt),
              "accelerometer": density("accelerometer", "noise_density_m_per_s2_per_sqrt_hz",
                                       imu.accelerometer.noise_density) / math.sqrt(dt),
              "encoders": 2.0 * math.pi / counts / math.sqrt(12.0) if counts > 0 else 0.0}
    known = {g for g, v in stated.items() if v > 0.0}
    return {g: stated[g] if g in known else _DEFAULT_SIGMA[g] for g in stated}, known


@dataclass
class _LogData:
    """One log, prepared: arrays, windows, weights and the windows' first states."""

    name: str
    log: Any
    windows: list[tuple[int, int]]
    sigma: dict[str, float]
    sigma_prior: dict[str, float]
    stated: set[str]
    x_start: np.ndarray      # (n_windows, 10)
    w_start: np.ndarray      # (n_windows, n)
    substeps: np.ndarray     # (N - 1,) RK4 steps per row interval

    @property
    def weights(self) -> np.ndarray:
        """1 / noise of each entry of a raw reading."""
        n = self.log.n_wheels
        w = np.empty(6 + n)
        for group, sl in group_slices(n).items():
            w[sl] = 1.0 / max(self.sigma[group], _SIGMA_FLOOR)
        return w


def _windows(log: Any, window: float) -> list[tuple[int, int]]:
    """Rows ``[a, b)`` of consecutive windows from row 1 (row 0 has no torque before it)."""
    t = log.time
    n = t.shape[0]
    out = []
    a = 1
    while a < n - 1:
        b = int(np.searchsorted(t, t[a] + window - 1e-9 * window, side="left"))
        b = max(min(b, n), a + 2)
        if n - b < 2 or t[-1] - t[b - 1] < 0.5 * window:
            b = n  # a short tail joins the last window
        out.append((a, b))
        a = b
    return out


def _start_states(log: Any, robot: RobotParams, imu: Any, model: str,
                  initial: str) -> np.ndarray:
    """A state for every row to start the windows from: the EKF's estimate, or the truth."""
    if initial == "truth":
        if log.truth is None:
            raise BallbotInputError(f"{short_path(log.name)}: no true_ state columns: start the "
                                    "windows from the estimator instead")
        return np.array(log.truth)
    from ballbot.estimators import EstimatorSpec, LawEstimator

    dt = float(np.median(np.diff(log.time))) if log.n_samples > 1 else 0.01
    est = LawEstimator.build(EstimatorSpec(kind="ekf"), robot, dt, imu=imu,
                             kinematics="planar" if model == "planar" else "3d")
    before = np.vstack([np.zeros((1, log.n_wheels)), log.torques[:-1]])
    return est.run(log.readings, before)


# --------------------------------------------------------------------------- the problem
# State entries a window fits: the position never enters the readings; the 3D model's dynamics
# do not change with the heading (a turn of the world about the vertical turns the velocities
# with it), so its yaw stays at the estimate; the planar model's readings do see the heading.
_WINDOW_STATES = {"3d": (2, 3, 5, 6, 7, 8, 9), "planar": (2, 3, 4, 5, 6, 7, 8, 9)}
_FD_STEP = 1e-7


class _Problem:
    """The unknowns, the residuals and their Jacobian (module docstring)."""

    def __init__(self, data: list[_LogData], robot: RobotParams, free: list[FreeParameter],
                 model: str, imu: Any, options: IdentifyOptions, voltages: bool) -> None:
        from ballbot.imu import ImuModel
        from ballbot.sensors import wheel_speed_function

        self.data, self.robot, self.free, self.model = data, robot, free, model
        self.options = options
        self.voltages = voltages
        self.imu = ImuModel(imu=replace(imu, sample_time=None), encoder_counts_per_rev=0)
        self._speed_of = wheel_speed_function
        self.states = _WINDOW_STATES[model]
        n_p = len(free)
        self.n_p = n_p
        self.n_bias = 6 if options.sensor_bias else 0
        self.bias_at: list[int] = []
        self.window_at: list[list[int]] = []
        self.row_at: list[list[int]] = []
        col, row = n_p, 0
        for d in data:
            self.bias_at.append(col)
            col += self.n_bias
            cols, rows = [], []
            width = 6 + d.log.n_wheels
            for a, b in d.windows:
                cols.append(col)
                col += len(self.states) + d.log.n_wheels
                rows.append(row)
                row += (b - a) * width
            self.window_at.append(cols)
            self.row_at.append(rows)
        self.n_unknowns, self.n_residuals = col, row
        self._cache: tuple[bytes, Any, Any] | None = None

    # ----------------------------------------------------------------- unknowns
    def initial(self) -> np.ndarray:
        u = np.zeros(self.n_unknowns)
        for i, d in enumerate(self.data):
            if self.n_bias:
                imu = self.imu.imu
                u[self.bias_at[i]:self.bias_at[i] + 6] = [*imu.gyro.bias,
                                                          *imu.accelerometer.bias]
            for w, c in enumerate(self.window_at[i]):
                k = len(self.states)
                u[c:c + k] = d.x_start[w, list(self.states)]
                u[c + k:c + k + d.log.n_wheels] = d.w_start[w]
        return u

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.full(self.n_unknowns, -np.inf)
        hi = np.full(self.n_unknowns, np.inf)
        for i, p in enumerate(self.free):
            lo[i] = (p.lower - p.base) / p.scale
            hi[i] = (p.upper - p.base) / p.scale
        return lo, hi

    def values(self, u: np.ndarray) -> dict[str, float]:
        """Robot-file path -> value of the free parameters at ``u``."""
        return {p.path: p.base + p.scale * float(u[i]) for i, p in enumerate(self.free)}

    def robot_at(self, u: np.ndarray) -> RobotParams:
        return with_values(self.robot, self.values(u))

    def _plant(self, theta: np.ndarray) -> tuple[Any, Any, Any]:
        from ballbot.models.factory import make_plant

        robot = with_values(self.robot, {p.path: p.base + p.scale * float(theta[i])
                                         for i, p in enumerate(self.free)})
        try:
            plant = make_plant(robot, self.model)
        except BallbotInputError as exc:  # pragma: no cover - the bounds keep it valid
            raise FloatingPointError(str(exc)) from None
        motor = None
        if self.voltages:
            from ballbot.motors import MotorModel

            motor = MotorModel(robot.motor)
        return plant, self._speed_of(plant), motor

    # ----------------------------------------------------------------- one window
    def _simulate(self, model: tuple[Any, Any, Any], i: int, w: int,
                  u: np.ndarray) -> np.ndarray:
        """Predicted readings of window ``w`` of log ``i``, shape (rows, 6 + n)."""
        from ballbot.imu import raw_reading

        plant, speed, motor = model
        d = self.data[i]
        log = d.log
        n = log.n_wheels
        a, b = d.windows[w]
        c = self.window_at[i][w]
        x = np.array(d.x_start[w], dtype=float)
        x[:2] = 0.0
        x[list(self.states)] = u[c:c + len(self.states)]
        wheel = np.array(u[c + len(self.states):c + len(self.states) + n], dtype=float)
        if self.n_bias:
            s = self.bias_at[i]
            gyro_bias, accel_bias = u[s:s + 3], u[s + 3:s + 6]
        else:
            gyro_bias = accel_bias = None
        t = log.time
        gravity = plant.robot.gravity
        held = log.voltages if motor is not None else log.torques

        def drive(k: int, xk: np.ndarray) -> np.ndarray:
            if motor is None:
                return held[k]
            return motor.torque_from_voltage(held[k], speed(xk))

        def rhs(k: int, xk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return plant.dynamics(0.0, xk, drive(k, xk)), speed(xk)

        out = np.empty((b - a, 6 + n))
        for j, k in enumerate(range(a, b)):
            x_dot = plant.dynamics(0.0, x, drive(k - 1, x))
            out[j] = raw_reading(self.imu, x, x_dot, wheel, gravity=gravity,
                                 gyro_bias=gyro_bias, accel_bias=accel_bias)
            if k + 1 == b:
                break
            m = int(d.substeps[k])
            h = (t[k + 1] - t[k]) / m
            for _ in range(m):  # classical RK4 on [x, wheel angles], the inputs of row k held
                k1x, k1w = rhs(k, x)
                k2x, k2w = rhs(k, x + 0.5 * h * k1x)
                k3x, k3w = rhs(k, x + 0.5 * h * k2x)
                k4x, k4w = rhs(k, x + h * k3x)
                x = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
                wheel = wheel + h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w)
            if not np.all(np.isfinite(x)):
                raise FloatingPointError("the window's state became non-finite")
        return out

    def _window_residual(self, model: Any, i: int, w: int, u: np.ndarray) -> np.ndarray:
        d = self.data[i]
        a, b = d.windows[w]
        return ((d.log.readings[a:b] - self._simulate(model, i, w, u)) * d.weights).ravel()

    def _all(self, model: Any, u: np.ndarray) -> list[list[np.ndarray]]:
        return [[self._window_residual(model, i, w, u) for w in range(len(d.windows))]
                for i, d in enumerate(self.data)]

    def _evaluate(self, u: np.ndarray) -> tuple[Any, list[list[np.ndarray]]]:
        key = u.tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1], self._cache[2]
        model = self._plant(u[:self.n_p])
        parts = self._all(model, u)
        self._cache = (key, model, parts)
        return model, parts

    # ----------------------------------------------------------------- least squares
    def residuals(self, u: np.ndarray) -> np.ndarray:
        """Weighted residuals (logged minus predicted readings over their noise)."""
        try:
            _, parts = self._evaluate(u)
        except (FloatingPointError, ArithmeticError, ValueError):
            # a step that sent a window far off: a large residual makes the solver step back
            return np.full(self.n_residuals, 1e6)
        return np.concatenate([r for log_parts in parts for r in log_parts])

    @property
    def sparse(self) -> bool:
        """Whether the Jacobian is kept sparse (a long log: dense it would pass
        :data:`DENSE_LIMIT` entries); least_squares then takes its steps by LSMR."""
        return self.n_residuals * self.n_unknowns > DENSE_LIMIT

    def jacobian(self, u: np.ndarray) -> Any:
        """d residuals / d unknowns: finite differences for the parameters and the window
        states (a window's states move its rows only), exact for biases and encoder offsets.
        A dense array, or a CSR matrix where :attr:`sparse`."""
        rows_, cols_, vals_ = [], [], []
        dense = None if self.sparse else np.zeros((self.n_residuals, self.n_unknowns))

        def put(row0: int, cols: np.ndarray, block: np.ndarray) -> None:
            if dense is not None:
                dense[row0:row0 + block.shape[0], cols] = block
                return
            r, c = np.nonzero(block)
            rows_.append(row0 + r)
            cols_.append(cols[c])
            vals_.append(block[r, c])

        model, parts = self._evaluate(u)
        r0 = np.concatenate([r for log_parts in parts for r in log_parts])
        for j in range(self.n_p):
            h = _FD_STEP * max(1.0, abs(u[j]))
            up = u.copy()
            up[j] += h
            pert = self._plant(up[:self.n_p])
            r = np.concatenate([x for log_parts in self._all(pert, up) for x in log_parts])
            put(0, np.array([j]), ((r - r0) / h)[:, None])
        k_s = len(self.states)
        for i, d in enumerate(self.data):
            n = d.log.n_wheels
            width = 6 + n
            wts = d.weights
            for w, (a, b) in enumerate(d.windows):
                row, col = self.row_at[i][w], self.window_at[i][w]
                base = parts[i][w]
                block = np.zeros(((b - a) * width, k_s + n))
                for k in range(k_s):
                    h = _FD_STEP * max(1.0, abs(u[col + k]))
                    up = u.copy()
                    up[col + k] += h
                    block[:, k] = (self._window_residual(model, i, w, up) - base) / h
                view = block.reshape(b - a, width, k_s + n)
                for e in range(n):  # the encoder's angle at the window's start
                    view[:, 6 + e, k_s + e] = -wts[6 + e]
                put(row, np.arange(col, col + k_s + n), block)
                if self.n_bias:
                    bias = np.zeros((b - a, width, 6))
                    for e in range(6):
                        bias[:, e, e] = -wts[e]
                    put(row, np.arange(self.bias_at[i], self.bias_at[i] + 6),
                        bias.reshape(-1, 6))
        if dense is not None:
            return dense
        from scipy.sparse import csr_matrix

        return csr_matrix((np.concatenate(vals_), (np.concatenate(rows_),
                                                   np.concatenate(cols_))),
                          shape=(self.n_residuals, self.n_unknowns))

    def row_weights(self) -> np.ndarray:
        """The weight of every residual (1 / its sensor's noise), in residual order."""
        parts = [np.tile(d.weights, b - a) for d in self.data for a, b in d.windows]
        return np.concatenate(parts)

    def unweighted(self, u: np.ndarray) -> list[list[np.ndarray]]:
        """Logged minus predicted readings per log and window, shape (rows, 6 + n) each."""
        _, parts = self._evaluate(u)
        return [[p.reshape(-1, 6 + d.log.n_wheels) / d.weights for p in log_parts]
                for d, log_parts in zip(self.data, parts, strict=True)]

    def predicted(self, u: np.ndarray) -> list[list[np.ndarray]]:
        model, _ = self._evaluate(u)
        return [[self._simulate(model, i, w, u) for w in range(len(d.windows))]
                for i, d in enumerate(self.data)]


# --------------------------------------------------------------------------- the fit
@dataclass(frozen=True, eq=False)
class Identification:
    """The outcome of :func:`identify`.

    Attributes
    ----------
    robot : RobotParams
        The base robot with the fitted values in it.
    base : RobotParams
        The robot the fit started from.
    free : list of FreeParameter
    values, std : ndarray, shape (p,)
        Fitted values and their standard deviations [SI].
    correlation : ndarray, shape (p, p)
        Correlations of the fitted parameters.
    report : dict
        Everything as JSON types (:func:`report_text` prints it).
    """

    robot: RobotParams
    base: RobotParams
    free: list[FreeParameter]
    values: np.ndarray
    std: np.ndarray
    correlation: np.ndarray
    report: dict[str, Any]
    problem: Any = None
    solution: np.ndarray | None = None

    @property
    def ci95(self) -> np.ndarray:
        """95 % intervals, shape (p, 2) [SI]."""
        return np.column_stack([self.values - Z95 * self.std, self.values + Z95 * self.std])


def _load_logs(logs: Sequence[Any]) -> list[Any]:
    from ballbot.logs import RunLog, read_log

    if not logs:
        raise BallbotInputError("identify: give at least one log")
    return [log if isinstance(log, RunLog) else read_log(log) for log in logs]


def _choose_model(logs: list[Any], model: str | None) -> str:
    if model is None:
        given = {log.meta.model for log in logs if log.meta.model in MODELS}
        model = given.pop() if len(given) == 1 else "3d"
    if model not in MODELS:
        raise BallbotInputError(f"--model {model!r:.40}: allowed {', '.join(MODELS)}")
    return model


def _uses_voltages(free: list[FreeParameter], logs: list[Any], robot: RobotParams,
                   inputs: str) -> bool:
    motor_free = [p.path for p in free if p.path.startswith("motor.")]
    voltages = inputs == "voltage" or (inputs == "auto" and bool(motor_free))
    if motor_free and not voltages:
        raise BallbotInputError(f"--free {motor_free[0]}: the motor's constants act only "
                                "between a voltage and a torque: fit them to the logged "
                                "voltages (inputs 'voltage')")
    if voltages:
        if robot.motor is None:
            raise BallbotInputError(f"robot '{robot.name}' has no motor: section: the logged "
                                    "voltages need its motor law")
        for log in logs:
            if log.voltages is None:
                raise BallbotInputError(f"{short_path(log.name)}: column 'v_1' is missing "
                                        "(header): fitting to voltages needs the v_1 .. v_n "
                                        "columns")
    return voltages


def _prepare(log: Any, robot: RobotParams, imu: Any, model: str,
             options: IdentifyOptions) -> _LogData:
    where = short_path(log.name)
    n = robot.drive.n_actuators
    if log.n_wheels != n:
        raise BallbotInputError(f"{where}: {log.n_wheels} encoders and torques, robot "
                                f"'{robot.name}' has {n} motors: give the log's robot")
    windows = _windows(log, options.window)
    if not windows or log.n_samples < 3:
        raise BallbotInputError(f"{where}: column 't', row {log.n_samples}: {log.n_samples} "
                                "rows are too few to fit (a window needs 2 rows after the "
                                "first)")
    dt = float(np.median(np.diff(log.time)))
    counts = ((log.meta.details or {}).get("imu") or {}).get("encoder_counts_per_rev")
    if not (isinstance(counts, int) and counts > 0):
        counts = robot.sensors.encoder_counts_per_rev
    sigma, stated = _sensor_sigma(log, imu, counts, dt)
    states = _start_states(log, robot, imu, model, options.initial_states)
    starts = [a for a, _ in windows]
    half_count = math.pi / counts if counts > 0 else 0.0  # floor's mean error, half a count
    substeps = np.maximum(1, np.ceil(np.diff(log.time) / options.max_step - 1e-9)).astype(int)
    return _LogData(name=log.name, log=log, windows=windows, sigma=sigma,
                    sigma_prior=dict(sigma), stated=stated,
                    x_start=states[starts].copy(),
                    w_start=log.readings[starts, 6:] + half_count, substeps=substeps)


def _solve(problem: _Problem, u0: np.ndarray, options: IdentifyOptions) -> Any:
    from scipy.optimize import least_squares

    lo, hi = problem.bounds()
    u0 = np.clip(u0, lo, hi)
    # LSMR's steps need tight tolerances: with its defaults the fit takes 5-8 times the steps
    sparse = {"tr_solver": "lsmr", "tr_options": {"atol": 1e-14, "btol": 1e-14,
                                                  "maxiter": 10 * problem.n_unknowns}}
    return least_squares(problem.residuals, u0, jac=problem.jacobian, bounds=(lo, hi),
                         method="trf", x_scale="jac", max_nfev=options.max_nfev,
                         ftol=1e-10, xtol=1e-10, gtol=1e-10,
                         **(sparse if problem.sparse else {"tr_solver": "exact"}))


def _residual_rms(problem: _Problem, u: np.ndarray) -> list[dict[str, float]]:
    out = []
    for d, parts in zip(problem.data, problem.unweighted(u), strict=True):
        rows = np.vstack(parts)
        out.append({g: float(np.sqrt(np.mean(rows[:, sl] ** 2)))
                    for g, sl in group_slices(d.log.n_wheels).items()})
    return out


def identify(logs: Sequence[Any], robot: Any, free: str | Sequence[str] | list[FreeParameter],
             *, model: str | None = None, imu: Any = None,
             options: IdentifyOptions | None = None) -> Identification:
    """Fit free robot parameters to one or more logs (module docstring).

    Parameters
    ----------
    logs : sequence of RunLog or path
        The runs (:mod:`ballbot.logs`); files are read and checked.
    robot : RobotParams, str or Path
        The base robot: the fixed values and the free ones' starting values. Its ``imu:``
        section says where the IMU sits and how its axes are turned.
    free : str, sequence of str or of FreeParameter
        Robot-file paths (:func:`parse_free`), e.g. ``"body.mass,body.com_height"``.
    model : {"3d", "planar"}, optional
        The model to fit (default: the logs' own model where they say, else ``3d``).
    imu : Imu, optional
        The IMU's mounting and calibration instead of the robot file's.
    options : IdentifyOptions, optional

    Returns
    -------
    Identification
    """
    from ballbot.robotfile import load_robot

    options = options or IdentifyOptions()
    robot = load_robot(robot)
    logs = _load_logs(logs)
    if not (isinstance(free, list) and all(isinstance(p, FreeParameter) for p in free)):
        free = parse_free(free, robot)
    model = _choose_model(logs, model)
    imu = robot.imu if imu is None else imu
    voltages = _uses_voltages(free, logs, robot, options.inputs)
    data = [_prepare(log, robot, imu, model, options) for log in logs]
    problem = _Problem(data, robot, free, model, imu, options, voltages)
    sol = _solve(problem, problem.initial(), options)
    passes = 1
    jac, res = sol.jac, sol.fun
    if options.reweight:
        before = problem.row_weights()
        changed = False
        # the residuals' mean square is short of the noise's by the fitted unknowns' share
        dof = math.sqrt(problem.n_residuals / max(problem.n_residuals - problem.n_unknowns, 1))
        for d, rms in zip(data, _residual_rms(problem, sol.x), strict=True):
            new = {g: max(v * dof, _SIGMA_FLOOR) for g, v in rms.items()}
            changed = changed or any(abs(math.log(new[g] / d.sigma[g])) > math.log(
                1.0 + REWEIGHT_CHANGE) for g in new)
            d.sigma = new
        problem._cache = None
        if changed:
            sol, passes = _solve(problem, sol.x, options), 2
            jac, res = sol.jac, sol.fun
        else:  # the new weights would move the solution by a fraction of its intervals
            factor = problem.row_weights() / before
            if problem.sparse:
                from scipy.sparse import diags

                jac = diags(factor) @ jac
            else:
                jac = jac * factor[:, None]
            res = res * factor
    return _summarise(problem, sol, jac, np.asarray(res), passes, logs, model, voltages)


_CORRELATED = 0.95
_POORLY = 0.5
MISFIT = 1.3
"""Residual RMS over the stated noise above which the report warns of a misfit."""


def _summarise(problem: _Problem, sol: Any, jac: Any, r: np.ndarray, passes: int,
               logs: list[Any], model: str, voltages: bool) -> Identification:
    u = sol.x
    m, n_u = jac.shape
    dof = max(m - n_u, 1)
    s2 = float(r @ r) / dof
    jtj = jac.T @ jac
    if not isinstance(jtj, np.ndarray):
        jtj = jtj.toarray()
    from scipy.linalg import pinvh

    cov = s2 * pinvh(jtj)
    p = problem.n_p
    scale = np.array([f.scale for f in problem.free])
    cov_p = cov[:p, :p] * np.outer(scale, scale)
    std = np.sqrt(np.clip(np.diag(cov_p), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_p / np.outer(std, std)
    corr = np.where(np.isfinite(corr), corr, 0.0)
    np.fill_diagonal(corr, 1.0)
    values = np.array([problem.values(u)[f.path] for f in problem.free])
    robot = problem.robot_at(u)
    lo, hi = problem.bounds()

    warnings: list[str] = []
    if sol.status <= 0:
        warnings.append(f"the fit stopped after {sol.nfev} evaluations without converging "
                        f"({sol.message}): its values and intervals are not a minimum's")
    params = []
    for i, f in enumerate(problem.free):
        at_bound = bool(np.isclose(u[i], lo[i], atol=1e-9) or np.isclose(u[i], hi[i],
                                                                          atol=1e-9))
        params.append({
            "path": f.path, "unit": f.unit, "base": f.base, "value": float(values[i]),
            "std": float(std[i]), "ci95": [float(values[i] - Z95 * std[i]),
                                           float(values[i] + Z95 * std[i])],
            "change_percent": (100.0 * (values[i] - f.base) / f.base if f.base else None),
            "at_bound": at_bound,
        })
        if at_bound:
            warnings.append(f"{f.path} ended at its bound ({values[i]:.6g} {f.unit}): the logs "
                            "pull it beyond a physical value; its interval does not hold")
        elif std[i] > _POORLY * max(abs(values[i]), f.scale * 1e-3):
            warnings.append(f"{f.path} is poorly determined (+-{Z95 * std[i]:.3g} {f.unit} at "
                            "95 %): the logs hardly excite it (docs/identification.md)")
    for i in range(p):
        for j in range(i + 1, p):
            if abs(corr[i, j]) > _CORRELATED:
                warnings.append(f"{problem.free[i].path} and {problem.free[j].path} are "
                                f"correlated {corr[i, j]:+.3f}: the logs hardly separate them "
                                "(docs/identification.md, identifiability)")
    rms = _residual_rms(problem, u)
    log_rows = []
    for i, (d, log) in enumerate(zip(problem.data, logs, strict=True)):
        entry: dict[str, Any] = {
            "file": str(log.name), "rows": log.n_samples, "duration_s": log.duration,
            "windows": len(d.windows),
            "noise_assumed": {g: d.sigma_prior[g] for g in SENSOR_GROUPS},
            "noise_fitted": {g: d.sigma[g] for g in SENSOR_GROUPS},
            "residual_rms": rms[i],
        }
        if problem.n_bias:
            s = problem.bias_at[i]
            entry["gyro_bias_rad_per_s"] = u[s:s + 3].tolist()
            entry["accel_bias_m_per_s2"] = u[s + 3:s + 6].tolist()
        if log.truth is not None:
            k = len(problem.states)
            err = np.array([u[c:c + k] - log.truth[a, list(problem.states)]
                            for c, (a, _) in zip(problem.window_at[i], d.windows,
                                                 strict=True)])
            from ballbot.models.states import STATE_NAMES

            entry["window_state_rms_error"] = {
                STATE_NAMES[s_]: float(np.sqrt(np.mean(err[:, j] ** 2)))
                for j, s_ in enumerate(problem.states)}
        log_rows.append(entry)
        _imu_mismatch(log, problem.imu.imu, warnings)
        for g in sorted(d.stated):
            ratio = rms[i][g] / d.sigma_prior[g]
            if ratio > MISFIT:
                warnings.append(
                    f"{short_path(log.name)}: the {g} residuals are {ratio:.2g} times the "
                    "noise the log or robot file states: the model misses something (an "
                    "effect not free, a wrong fixed value, a disturbance) or the fit ended in "
                    "a wrong minimum (shorter --window)")
    report = {
        "robot": problem.robot.name,
        "model": model,
        "inputs": "voltage" if voltages else "torque",
        "method": (f"output error on the raw readings over {problem.options.window:g} s "
                   "windows (multiple shooting), scipy.optimize.least_squares (trf)"),
        "parameters": params,
        "correlation": {"names": [f.path for f in problem.free], "matrix": corr.tolist()},
        "logs": log_rows,
        "fit": {"residuals": int(m), "unknowns": int(n_u), "parameters": int(p),
                "dof": int(dof), "reduced_chi2": s2, "cost": 0.5 * float(r @ r),
                "evaluations": int(sol.nfev), "passes": passes, "status": str(sol.message),
                "converged": bool(sol.status > 0)},
        "warnings": warnings,
    }
    return Identification(robot=robot, base=problem.robot, free=list(problem.free),
                          values=values, std=std, correlation=corr, report=report,
                          problem=problem, solution=u)


def _imu_mismatch(log: Any, imu: Any, warnings: list[str]) -> None:
    """Warn where a simulated log's IMU sat elsewhere than the robot file's says."""
    position = ((log.meta.details or {}).get("imu") or {}).get("position_m")
    if position is None:
        return
    if not np.allclose(position, imu.position, atol=1e-9):
        warnings.append(f"{short_path(log.name)} was made with the IMU at {list(position)} m, "
                        f"the robot's imu.position is {list(imu.position)} m: the fit uses "
                        "the robot's")
