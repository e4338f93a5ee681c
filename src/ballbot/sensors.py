"""Sensor models and state estimation from the wheel encoders, as the real robot does it.

What a real ballbot knows of its state is not the simulator's state. Pham et al. (2018,
experiment section) measure the body's angles and angular rates with an IMU and estimate the
ball's position and velocity from three wheel encoders (4000 counts per revolution) through the
drive kinematics (their eq. 5); Bonci's robot has 6533 counts per output revolution. This module
models those sensors and that estimator; :func:`ballbot.simulation.simulate` passes the
estimate, not the true state, to the controller when it is given a :class:`SensorModel`.

Kinematics
----------
With omega_rel the ball's angular velocity relative to the body (body axes), the wheel speeds are
``psi_dot = W omega_rel`` (:func:`ballbot.drives.wheel_speed_matrix`). The ball rolls without
slip and does not spin about the vertical, so its angular velocity in world axes is
``omega_b = [-y_dot / r, x_dot / r, 0]`` and

    omega_b = R omega_rel + E(theta, psi) [phi_dot, theta_dot, psi_dot]        ("3d")

with R = Rz(psi) Ry(theta) Rx(phi) and E the Euler-rate matrix (body angular velocity in world
axes, :func:`ballbot.models.newton_euler.euler_rate_matrix`). Hence

    x_dot = r omega_b[1],   y_dot = -r omega_b[0].

The decoupled planar model (:mod:`ballbot.models.planar`) uses the same relation with R = E = I
(``"planar"``): ``y_dot = -r (omega_rel_x + phi_dot)``, ``x_dot = r (omega_rel_y + theta_dot)``.
The estimator's kinematics should be those of the plant (``kinematics="auto"``), so that ideal
sensors reproduce the true state; choosing the other one shows the error of the simplification.

Estimator (one call per controller sample t_k, period dt)
---------------------------------------------------------
* IMU: Euler angles and Euler-angle rates, each with white Gaussian noise (a seeded
  :class:`numpy.random.Generator`) and a constant bias. Pham's IMU outputs Kalman-filtered
  angles and rates; the noise here stands for what is left of the sensor noise after that filter.
* Encoders: each wheel angle (the integral of its speed relative to the body, integrated with
  the plant) is truncated to whole counts, ``floor(angle / q) q`` with ``q = 2 pi / counts``;
  the error is in ``[0, q)``, less than one count. ``counts = 0`` is an ideal encoder.
* Wheel speeds: ``"difference"`` (default): the backward difference of the measured angles over
  the last sample period (what an encoder gives; it lags by half a sample and is quantized to
  ``q / dt``; zero at the first sample); ``"exact"``: the true wheel speeds at t_k (an ideal
  tachometer, for checks).
* Ball velocity: the kinematics above with ``omega_rel = pinv(W) psi_dot`` (Pham eq. 5) and the
  IMU angles and rates.
* Ball position: odometry, integrated from the increments of the measured wheel angles and IMU
  angles over each sample, ``Delta omega_b = R_mid pinv(W) Delta psi + E_mid Delta angles``
  (angles at the interval's midpoint, their mean), started at the true initial position. For
  the planar kinematics this sum is exact (the relation is linear, so the increments telescope);
  for the 3D kinematics it is the midpoint rule, second order in dt. Nothing is read from the
  simulator's position.
* Delay: ``delay_steps = d`` hands the controller the measurement taken d samples earlier (the
  first measurement until d samples have passed).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ballbot.drives import wheel_speed_matrix
from ballbot.errors import BallbotInputError
from ballbot.models.newton_euler import euler_rate_matrix, rotation
from ballbot.models.states import N_X, STATE, STATE_NAMES
from ballbot.params import RobotParams

WHEEL_SPEED_SOURCES: tuple[str, ...] = ("difference", "exact")
"""Accepted values of :attr:`SensorModel.wheel_speed`."""

KINEMATICS: tuple[str, ...] = ("auto", "3d", "planar")
"""Accepted values of :attr:`SensorModel.kinematics`."""

MEASUREMENT_SUFFIX = "_meas"
"""Suffix of the result signals that hold what the controller received."""


# --------------------------------------------------------------------------- kinematics
def plant_kinematics(plant: Any) -> str:
    """The kinematics a plant uses: ``"planar"`` for the decoupled model, else ``"3d"``."""
    return "planar" if getattr(plant, "name", "") == "planar" else "3d"


def _world_maps(angles: np.ndarray, kinematics: str) -> tuple[np.ndarray, np.ndarray]:
    """(R, E) for the kinematics: rotation body -> world and Euler-rate matrix."""
    if kinematics == "planar":
        return np.eye(3), np.eye(3)
    phi, theta, psi = (float(a) for a in angles)
    return rotation(phi, theta, psi), euler_rate_matrix(theta, psi)


def relative_angular_velocity(
    x: np.ndarray, ball_radius: float, kinematics: str = "3d"
) -> np.ndarray:
    """omega_rel, the ball's angular velocity relative to the body, body axes [rad/s].

    Parameters
    ----------
    x : ndarray, shape (10,)
        State (:data:`ballbot.models.states.STATE_NAMES`).
    ball_radius : float
        r [m].
    kinematics : {"3d", "planar"}
        See the module docstring.

    Returns
    -------
    ndarray, shape (3,)
        ``R^T (omega_b - E q_dot_angles)``.
    """
    x = np.asarray(x, dtype=float)
    rot, e = _world_maps(x[2:5], kinematics)
    omega_b = np.array([-x[6] / ball_radius, x[5] / ball_radius, 0.0])
    return rot.T @ (omega_b - e @ x[7:10])


def ball_velocity(
    omega_rel: np.ndarray,
    angles: np.ndarray,
    rates: np.ndarray,
    ball_radius: float,
    kinematics: str = "3d",
) -> np.ndarray:
    """Ball centre velocity (x_dot, y_dot) [m/s] from omega_rel and the body's attitude and rates.

    The inverse of :func:`relative_angular_velocity` for a ball that rolls without slip and does
    not spin about the vertical (the vertical component of ``R omega_rel + E rates`` is not used).

    Parameters
    ----------
    omega_rel : ndarray, shape (3,)
        Ball angular velocity relative to the body, body axes [rad/s].
    angles : ndarray, shape (3,)
        (phi, theta, psi) [rad].
    rates : ndarray, shape (3,)
        (phi_dot, theta_dot, psi_dot) [rad/s].
    ball_radius : float
        r [m].
    kinematics : {"3d", "planar"}

    Returns
    -------
    ndarray, shape (2,)
    """
    rot, e = _world_maps(np.asarray(angles, dtype=float), kinematics)
    omega_b = rot @ np.asarray(omega_rel, dtype=float) + e @ np.asarray(rates, dtype=float)
    return ball_radius * np.array([omega_b[1], -omega_b[0]])


def wheel_speed_function(plant: Any) -> Callable[[np.ndarray], np.ndarray]:
    """A function ``x -> psi_dot`` giving a plant's actuator speeds relative to the body [rad/s].

    Uses the plant's own ``wheel_speeds`` where it has one (:class:`~ballbot.models.threed.
    Ballbot3D`), else ``W omega_rel`` with the plant's kinematics (:func:`plant_kinematics`).
    """
    own = getattr(plant, "wheel_speeds", None)
    if callable(own):
        return lambda x: np.asarray(own(x), dtype=float)
    robot = plant.robot
    w = wheel_speed_matrix(robot.drive, robot.ball.radius)
    r = robot.ball.radius
    if plant_kinematics(plant) == "planar":
        from ballbot.models.planar import omega_rel_jacobian

        m = w @ omega_rel_jacobian(r)

        def planar(x: np.ndarray) -> np.ndarray:
            return m @ np.asarray(x, dtype=float)[5:10]

        return planar
    return lambda x: w @ relative_angular_velocity(x, r, "3d")


_EXACT_COUNTS = 2**53


def quantize_angle(angle: np.ndarray | float, counts_per_rev: int) -> np.ndarray:
    """Encoder reading: the angle truncated to whole counts, ``floor(angle / q) q`` [rad].

    ``q = 2 pi / counts_per_rev``; ``counts_per_rev = 0`` returns the angle unchanged, and so
    does a count beyond 2**53, whose step is below the resolution of a double at the angle
    (the division would overflow or lose every digit of the reading).
    """
    a = np.asarray(angle, dtype=float)
    if counts_per_rev == 0 or counts_per_rev > _EXACT_COUNTS:
        return a.copy()
    q = 2.0 * math.pi / counts_per_rev
    return np.floor(a / q) * q


# --------------------------------------------------------------------------- model
def _triple(value: Any, what: str) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise BallbotInputError(f"{what} must be a number or three finite numbers, got {value!r}")
    return float(arr[0]), float(arr[1]), float(arr[2])


@dataclass(frozen=True)
class SensorModel:
    """What the robot's sensors and estimator do (see the module docstring).

    Attributes
    ----------
    imu_angle_noise : float
        Standard deviation of the white noise on each IMU angle (phi, theta, psi) [rad], >= 0.
    imu_rate_noise : float
        Standard deviation of the white noise on each IMU rate [rad/s], >= 0.
    imu_angle_bias : tuple of float, shape (3,)
        Constant bias of the IMU angles (phi, theta, psi) [rad].
    imu_rate_bias : tuple of float, shape (3,)
        Constant bias of the IMU rates [rad/s].
    encoder_counts_per_rev : int
        Counts per wheel revolution, >= 0 (0: ideal, unquantized).
    wheel_speed : {"difference", "exact"}
        How the wheel speeds are obtained.
    kinematics : {"auto", "3d", "planar"}
        Kinematics of the estimator; ``"auto"``: the plant's.
    delay_steps : int
        Measurement delay in samples, >= 0.
    """

    imu_angle_noise: float = 0.0
    imu_rate_noise: float = 0.0
    imu_angle_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    imu_rate_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    encoder_counts_per_rev: int = 0
    wheel_speed: str = "difference"
    kinematics: str = "auto"
    delay_steps: int = 0

    def __post_init__(self) -> None:
        for name in ("imu_angle_noise", "imu_rate_noise"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0.0):
                raise BallbotInputError(f"SensorModel {name} must be finite and >= 0, got {v!r}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "imu_angle_bias",
                           _triple(self.imu_angle_bias, "SensorModel imu_angle_bias [rad]"))
        object.__setattr__(self, "imu_rate_bias",
                           _triple(self.imu_rate_bias, "SensorModel imu_rate_bias [rad/s]"))
        for name in ("encoder_counts_per_rev", "delay_steps"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 0:
                raise BallbotInputError(f"SensorModel {name} must be an integer >= 0, got {v!r}")
            object.__setattr__(self, name, int(v))
        if self.wheel_speed not in WHEEL_SPEED_SOURCES:
            raise BallbotInputError(f"SensorModel wheel_speed must be one of "
                                    f"{', '.join(WHEEL_SPEED_SOURCES)}, got {self.wheel_speed!r}")
        if self.kinematics not in KINEMATICS:
            raise BallbotInputError(f"SensorModel kinematics must be one of "
                                    f"{', '.join(KINEMATICS)}, got {self.kinematics!r}")

    @classmethod
    def from_robot(cls, robot: RobotParams, **changes: Any) -> SensorModel:
        """The sensors of a robot file (encoder counts, IMU noise), with some fields replaced."""
        s = robot.sensors
        base = cls(imu_angle_noise=s.imu_angle_noise, imu_rate_noise=s.imu_rate_noise,
                   encoder_counts_per_rev=s.encoder_counts_per_rev)
        return replace(base, **changes)

    @property
    def is_ideal(self) -> bool:
        """No noise, no bias, no quantization, exact wheel speeds and no delay."""
        return (self.imu_angle_noise == 0.0 and self.imu_rate_noise == 0.0
                and not any(self.imu_angle_bias) and not any(self.imu_rate_bias)
                and self.encoder_counts_per_rev == 0 and self.wheel_speed == "exact"
                and self.delay_steps == 0)

    def describe(self) -> dict[str, Any]:
        """JSON-ready description (SI units in the key names)."""
        return {
            "imu_angle_noise_rad": self.imu_angle_noise,
            "imu_rate_noise_rad_per_s": self.imu_rate_noise,
            "imu_angle_bias_rad": list(self.imu_angle_bias),
            "imu_rate_bias_rad_per_s": list(self.imu_rate_bias),
            "encoder_counts_per_rev": self.encoder_counts_per_rev,
            "wheel_speed": self.wheel_speed,
            "kinematics": self.kinematics,
            "delay_steps": self.delay_steps,
        }

    def build(self, plant: Any, dt: float, rng: np.random.Generator) -> SensorSuite:
        """The stateful sensors and estimator of one run on a plant sampled at ``dt``."""
        return SensorSuite(self, plant, dt, rng)


@dataclass
class _Previous:
    """What the estimator keeps from the last sample."""

    encoder: np.ndarray
    angles: np.ndarray
    position: np.ndarray


@dataclass
class Reading:
    """One sample of the sensors.

    Attributes
    ----------
    measurement : ndarray, shape (10,)
        The estimated state in :data:`~ballbot.models.states.STATE_NAMES` order, as measured at
        this sample (before any delay).
    encoder_angles : ndarray, shape (n,)
        Quantized wheel angles [rad].
    wheel_speeds : ndarray, shape (n,)
        Estimated wheel speeds [rad/s].
    """

    measurement: np.ndarray
    encoder_angles: np.ndarray
    wheel_speeds: np.ndarray


class SensorSuite:
    """IMU, encoders and odometry for one run (built by :meth:`SensorModel.build`).

    Parameters
    ----------
    model : SensorModel
    plant : Plant
        The simulated plant (its robot gives the drive and ball radius; its name the kinematics
        for ``"auto"``). Its state must be the 10-state of :mod:`ballbot.models.states`.
    dt : float
        Controller sample period [s].
    rng : numpy.random.Generator
        Source of the noise.
    """

    def __init__(self, model: SensorModel, plant: Any, dt: float,
                 rng: np.random.Generator) -> None:
        if len(getattr(plant, "state", STATE)) != N_X:
            raise BallbotInputError(
                f"sensor models need the {N_X}-state plants; '{plant.name}' has "
                f"{len(plant.state)} states")
        self.model = model
        self.dt = float(dt)
        self.rng = rng
        robot = plant.robot
        self.radius = float(robot.ball.radius)
        self.kinematics = (plant_kinematics(plant) if model.kinematics == "auto"
                           else model.kinematics)
        self.W = wheel_speed_matrix(robot.drive, self.radius)
        self.J = np.linalg.pinv(self.W)  # Pham eq. (5): omega_rel = J psi_dot
        self.n_wheels = int(self.W.shape[0])
        self._angle_bias = np.array(model.imu_angle_bias)
        self._rate_bias = np.array(model.imu_rate_bias)
        self._prev: _Previous | None = None
        self._queue: deque[np.ndarray] = deque()
        self._start = np.zeros(2)
        self.last: Reading | None = None

    def reset(self, x0: np.ndarray) -> None:
        """Start a run: odometry at the initial position, encoders at zero, no history."""
        self._start = np.asarray(x0, dtype=float)[:2].copy()
        self._prev = None
        self._queue.clear()
        self.last = None

    def signal_names(self) -> list[tuple[str, str]]:
        """(name, unit) of the measurement signals recorded in the result."""
        return [(s.name + MEASUREMENT_SUFFIX, s.unit) for s in STATE]

    def measure(self, t: float, x: np.ndarray, wheel_angles: np.ndarray,
                wheel_speeds: np.ndarray) -> np.ndarray:
        """Sample the sensors and run the estimator; returns what the controller receives.

        Parameters
        ----------
        t : float
            Sample time [s].
        x : ndarray, shape (10,)
            True state.
        wheel_angles : ndarray, shape (n,)
            True wheel angles relative to the body (zero at t = 0) [rad].
        wheel_speeds : ndarray, shape (n,)
            True wheel speeds [rad/s].

        Returns
        -------
        ndarray, shape (10,)
            The measurement of ``delay_steps`` samples ago (:attr:`last` holds this sample's).
        """
        m = self.model
        x = np.asarray(x, dtype=float)
        angles = x[2:5] + self._angle_bias
        rates = x[7:10] + self._rate_bias
        if m.imu_angle_noise > 0.0:
            angles = angles + self.rng.normal(0.0, m.imu_angle_noise, 3)
        if m.imu_rate_noise > 0.0:
            rates = rates + self.rng.normal(0.0, m.imu_rate_noise, 3)
        enc = quantize_angle(wheel_angles, m.encoder_counts_per_rev)
        prev = self._prev
        if m.wheel_speed == "exact":
            speeds = np.asarray(wheel_speeds, dtype=float).copy()
        elif prev is None:
            speeds = np.zeros(self.n_wheels)
        else:
            speeds = (enc - prev.encoder) / self.dt
        velocity = ball_velocity(self.J @ speeds, angles, rates, self.radius, self.kinematics)
        if prev is None:
            position = self._start.copy()
        else:
            mid = 0.5 * (angles + prev.angles)
            rot, e = _world_maps(mid, self.kinematics)
            d_omega = rot @ (self.J @ (enc - prev.encoder)) + e @ (angles - prev.angles)
            position = prev.position + self.radius * np.array([d_omega[1], -d_omega[0]])
        self._prev = _Previous(encoder=enc, angles=angles, position=position)
        y = np.concatenate([position, angles, velocity, rates])
        self.last = Reading(measurement=y, encoder_angles=enc, wheel_speeds=speeds)
        self._queue.append(y)
        while len(self._queue) > m.delay_steps + 1:
            self._queue.popleft()
        return self._queue[0].copy()


def measurement_signal_names() -> tuple[str, ...]:
    """Names of the measurement signals, ``<state>_meas``, in state order."""
    return tuple(n + MEASUREMENT_SUFFIX for n in STATE_NAMES)


def count_resolution(counts_per_rev: int) -> float:
    """Angle of one encoder count, ``2 pi / counts`` [rad] (``inf`` for an ideal encoder)."""
    return math.inf if counts_per_rev == 0 else 2.0 * math.pi / counts_per_rev


def make_rng(seed: int | np.random.Generator | None) -> np.random.Generator:
    """A numpy Generator from a seed, a Generator (used as is) or None (fresh entropy)."""
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is not None and (isinstance(seed, bool) or int(seed) != seed):
        raise BallbotInputError(f"seed must be an integer, a numpy Generator or None, got {seed!r}")
    return np.random.default_rng(seed)


__all__ = [
    "KINEMATICS", "MEASUREMENT_SUFFIX", "WHEEL_SPEED_SOURCES", "Reading", "SensorModel",
    "SensorSuite", "ball_velocity", "count_resolution", "make_rng", "measurement_signal_names",
    "plant_kinematics", "quantize_angle", "relative_angular_velocity", "wheel_speed_function",
]
