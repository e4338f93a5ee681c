"""The raw-sensor path of a run: the IMU and encoders sampled, an estimator turning them into
the state the controller reads (``imu:`` + ``estimator:`` in a scenario file).

:class:`RawPath` is what :func:`ballbot.simulation.simulate` holds between the plant and the
controller when it is given ``imu`` and ``estimator``; the order of its operations and random
draws within the loop is in the loop's module docstring (:mod:`ballbot.simulation.loop`).
The sensors are :class:`ballbot.imu.RawSensors`, the estimator a
:class:`ballbot.estimators.LawEstimator` (the one definition of each filter; ``ballbot replay``
runs the same one on logged readings).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError
from ballbot.estimators.definition import EstimatorSpec, LawEstimator
from ballbot.imu import ImuModel, raw_reading_names, raw_reading_units
from ballbot.models.states import STATE

ESTIMATE_ERROR_SUFFIX = "_est_err"
"""Suffix of the result signals holding estimate minus truth, per state."""

ESTIMATOR_PREFIX = "est_"
"""Prefix of the result signals holding the estimator's own signals (bias, covariance, ...)."""


def build_raw_path(plant: Any, control_dt: float, imu: ImuModel,
                   estimator: EstimatorSpec | LawEstimator, x0: np.ndarray,
                   rng: np.random.Generator) -> RawPath:
    """The raw path of one run (checks its arguments, one line each).

    Parameters
    ----------
    plant : Plant
        A 10-state plant; its robot gives g, the drive and the ball radius, its name the
        odometry's kinematics (:func:`ballbot.sensors.plant_kinematics`).
    control_dt : float
        The controller's sample period [s]: the IMU samples ``m`` times in it
        (:meth:`ImuModel.samples_per_period`).
    imu : ImuModel
    estimator : EstimatorSpec or LawEstimator
        A spec is built for the plant's robot and the IMU's period and position, starting at
        ``x0``; a built estimator must run at the IMU's period.
    x0 : ndarray, shape (10,)
        The run's initial state.
    rng : numpy.random.Generator
        The run's generator (the IMU's noise).
    """
    from ballbot.sensors import plant_kinematics

    if not isinstance(imu, ImuModel):
        raise BallbotInputError(f"imu must be an ImuModel, got {imu!r:.60}")
    m = imu.samples_per_period(control_dt)
    model = imu.resolved(control_dt)
    if isinstance(estimator, EstimatorSpec):
        estimator = LawEstimator.build(estimator, plant.robot, model.sample_time, imu=model.imu,
                                       kinematics=plant_kinematics(plant), x0=x0)
    elif not isinstance(estimator, LawEstimator):
        raise BallbotInputError(f"estimator must be an EstimatorSpec or a LawEstimator, got "
                                f"{estimator!r:.60}")
    if abs(estimator.dt - model.sample_time) > 1e-12 * model.sample_time:
        raise BallbotInputError(f"the estimator runs every {estimator.dt:g} s but the IMU "
                                f"samples every {model.sample_time:g} s")
    n_u = len(plant.inputs)
    if estimator.n_wheels != n_u:
        raise BallbotInputError(f"the estimator reads {estimator.n_wheels} encoders but plant "
                                f"'{plant.name}' has {n_u} motors")
    return RawPath(model, estimator, model.build(plant, rng), m)


class RawPath:
    """Raw sensors and an estimator over one run (built by :func:`build_raw_path`).

    Attributes
    ----------
    model : ImuModel
        With its sample period set.
    estimator : LawEstimator
    samples_per_period : int
        IMU samples per controller period ``m``.
    reading, estimate : ndarray or None
        The latest raw reading and estimate (None before the first sample).
    """

    def __init__(self, model: ImuModel, estimator: LawEstimator, sensors: Any,
                 samples_per_period: int) -> None:
        self.model = model
        self.estimator = estimator
        self.sensors = sensors
        self.samples_per_period = int(samples_per_period)
        self.n_wheels = estimator.n_wheels
        self.names = raw_reading_names(self.n_wheels)
        self.units = raw_reading_units(self.n_wheels)
        self.reset()

    def reset(self) -> None:
        """Start a run: sensors' biases at their constants, the estimator reset, no samples."""
        self.sensors.reset()
        self.estimator.reset()
        self.reading: np.ndarray | None = None
        self.estimate: np.ndarray | None = None
        self._signals: dict[str, float] = {}
        self._t: list[float] = []
        self._readings: list[np.ndarray] = []
        self._truth: list[np.ndarray] = []
        self._held: list[np.ndarray] = []
        self._voltage: list[np.ndarray] = []

    def sample(self, t: float, x: np.ndarray, x_dot: np.ndarray, wheel_angles: np.ndarray,
               last_command: np.ndarray) -> np.ndarray:
        """One IMU sample: read the sensors, step the estimator; returns the estimate.

        Parameters
        ----------
        t : float
            The sample instant [s].
        x, x_dot : ndarray, shape (10,)
            True state and its derivative just before ``t`` (the torques held up to ``t``).
        wheel_angles : ndarray, shape (n,)
            True wheel angles relative to the body [rad].
        last_command : ndarray, shape (n,)
            The torque demand held over the last IMU period [N m] (the estimator's reference).
        """
        self.reading = self.sensors.sample(x, x_dot, wheel_angles)
        self.estimate = np.asarray(self.estimator.step(self.reading, last_command), dtype=float)
        self._signals = self.estimator.signals()
        self._t.append(float(t))
        self._readings.append(self.reading.copy())
        self._truth.append(np.array(x, dtype=float))
        return self.estimate.copy()

    def hold(self, torque: np.ndarray, voltage: np.ndarray | None) -> None:
        """The torque demand (and voltages) held from the latest sample on [N m, V]."""
        while len(self._held) < len(self._t):
            self._held.append(np.array(torque, dtype=float))
            if voltage is not None:
                self._voltage.append(np.array(voltage, dtype=float))

    def row_signals(self, x: np.ndarray) -> list[tuple[str, str, float]]:
        """(name, unit, value) of a result row at true state ``x``: the latest raw reading,
        the estimate's error per state and the estimator's signals (zeros before a sample)."""
        n_r = len(self.names)
        reading = self.reading if self.reading is not None else np.zeros(n_r)
        out = [(n, u, float(v)) for n, u, v in zip(self.names, self.units, reading, strict=True)]
        est = self.estimate if self.estimate is not None else np.asarray(x, dtype=float)
        for sig, e, v in zip(STATE, est, x, strict=False):
            out.append((sig.name + ESTIMATE_ERROR_SUFFIX, sig.unit, float(e - v)))
        units = self.estimator.signal_units()
        for key, unit in units.items():
            out.append((ESTIMATOR_PREFIX + key, unit, float(self._signals.get(key, 0.0))))
        return out

    def samples(self, n_x: int) -> dict[str, np.ndarray]:
        """Every IMU sample of the run (:attr:`ballbot.simulation.SimResult.imu_samples`)."""
        k = len(self._t)
        n = self.n_wheels
        out = {"t": np.array(self._t, dtype=float)}
        readings = np.array(self._readings, dtype=float).reshape(k, len(self.names))
        out |= {name: readings[:, i] for i, name in enumerate(self.names)}
        held = np.array(self._held[:k], dtype=float).reshape(-1, n)
        if held.shape[0] < k:  # the run stopped before the last sample's command
            held = np.vstack([held, np.zeros((k - held.shape[0], n))])
        out |= {f"tau_{i + 1}": held[:, i] for i in range(n)}
        if self._voltage:
            volts = np.array(self._voltage[:k], dtype=float).reshape(-1, n)
            volts = np.vstack([volts, np.zeros((k - volts.shape[0], n))])
            out |= {f"v_{i + 1}": volts[:, i] for i in range(n)}
        truth = np.array(self._truth, dtype=float).reshape(k, n_x)
        out |= {sig.name: truth[:, i] for i, sig in enumerate(STATE)}
        return out

    def describe(self) -> dict[str, Any]:
        """JSON-ready description for a result's settings."""
        spec = self.estimator.spec
        return {"imu": self.model.describe(),
                "estimator": ({"kind": self.estimator.name} if spec is None
                              else spec.describe()),
                "imu_samples_per_period": self.samples_per_period}
