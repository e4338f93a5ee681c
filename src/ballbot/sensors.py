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

These equations, in this order, are one law in the law subset
(:mod:`ballbot.estimators.laws.sensing`; records and ports: :func:`sensing_definition`):
:class:`SensorSuite` steps its Python target and the compiled loop (:mod:`ballbot.fastsim`)
prints it, so neither writes the model itself. The noise enters as the sample's standard normal
draws (:func:`noise_draws`), scaled by the law.
"""

from __future__ import annotations

import functools
import math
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
    Evaluates the sensor law's own function (:func:`ballbot.estimators.laws.sensing.
    ball_velocity`), which the law's velocity and odometry use.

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
    from ballbot.estimators.laws import sensing

    w = [float(v) for v in np.asarray(omega_rel, dtype=float)]
    a = [float(v) for v in np.asarray(angles, dtype=float)]
    q = [float(v) for v in np.asarray(rates, dtype=float)]
    return np.array(sensing.ball_velocity(int(kinematics == "planar"), *a, *w, *q,
                                          float(ball_radius)))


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


def encoder_quantiser(counts_per_rev: int) -> tuple[int, float]:
    """``(quantise, q)`` of an encoder for the laws: 1 and one count ``q = 2 pi / counts``
    [rad], or 0 (and 1.0) for an ideal encoder (``counts_per_rev = 0``) and for a count beyond
    2**53, whose step is below the resolution of a double at the angle (the division would
    overflow or lose every digit of the reading)."""
    if 0 < counts_per_rev <= _EXACT_COUNTS:
        return 1, 2.0 * math.pi / counts_per_rev
    return 0, 1.0


def quantize_angle(angle: np.ndarray | float, counts_per_rev: int) -> np.ndarray:
    """Encoder reading: the angle truncated to whole counts, ``floor(angle / q) q`` [rad].

    ``q = 2 pi / counts_per_rev``; ``counts_per_rev = 0`` returns the angle unchanged, and so
    does a count beyond 2**53 (:func:`encoder_quantiser`). Evaluates the sensor law's own
    function (:func:`ballbot.estimators.laws.sensing.encoder_reading`) entry by entry.
    """
    from ballbot.estimators.laws.sensing import encoder_reading

    a = np.asarray(angle, dtype=float)
    quantise, q = encoder_quantiser(counts_per_rev)
    return np.array([encoder_reading(float(v), quantise, q) for v in a.ravel()]).reshape(a.shape)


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


# --------------------------------------------------------------------------- the sensor law
N_DRAWS = 6
"""Standard normal numbers a sample may draw: the IMU angles' three, then the rates' three."""


@functools.lru_cache(maxsize=32)
def sensing_definition(n_wheels: int, ring_rows: int = 1) -> Any:
    """The sensor model's law for ``n_wheels`` encoders and a delay ring of ``ring_rows`` (the
    longest measurement delay + 1) (:mod:`ballbot.estimators.laws.sensing`).

    The one definition of the sensor model: :class:`SensorSuite` runs its Python target, the
    compiled loop prints it (``ballbot.targets.numba_source``; the printed text is the same for
    every size).
    """
    from ballbot.estimators.laws import kinematics as _kinematics
    from ballbot.estimators.laws import sensing as _sensing
    from ballbot.law.definition import LawDefinition, ports_from
    from ballbot.law.layout import Field, Layout

    n = int(n_wheels)
    params = Layout("SensorParams", "params", [
        Field("angle_bias", (3,), "rad", "constant bias of the IMU angles"),
        Field("rate_bias", (3,), "rad/s", "constant bias of the IMU rates"),
        Field("angle_sigma", (), "rad", "white noise of each IMU angle (0: none)"),
        Field("rate_sigma", (), "rad/s", "white noise of each IMU rate (0: none)"),
        Field("quantise", (), "1", "1: encoders read whole counts", dtype="int"),
        Field("count", (), "rad", "one encoder count"),
        Field("exact", (), "1", "1: the true wheel speeds, 0: the backward difference",
              dtype="int"),
        Field("planar", (), "1", "1: the planar kinematics (R = E = I)", dtype="int"),
        Field("J", (3, n), "1", "pinv(W): wheel speeds -> ball rate relative to the body"),
        Field("dt", (), "s", "sample period"),
        Field("ball_radius", (), "m", "r"),
        Field("position0", (2,), "m", "where the odometry starts"),
        Field("delay", (), "1", "measurement delay [samples]", dtype="int"),
    ])
    state = Layout("SensorState", "state", [
        Field("samples", (1,), "1", "samples taken", dtype="int"),
        Field("encoder", (n,), "rad", "the last encoder readings"),
        Field("angles", (3,), "rad", "the last IMU angles"),
        Field("position", (2,), "m", "the odometry's ball position"),
        Field("ring", (int(ring_rows), N_X), "state units", "the last measurements"),
    ])
    signals = Layout("SensorSignals", "signals", [
        Field("measurement", (N_X,), "state units", "this sample's measurement (before the "
              "delay)"),
        Field("encoder", (n,), "rad", "encoder readings"),
        Field("speeds", (n,), "rad/s", "wheel-speed estimates"),
    ])
    names = ([s.name for s in STATE] + [f"wheel_angle_{i + 1}" for i in range(n)]
             + [f"wheel_speed_{i + 1}" for i in range(n)])
    units = [s.unit for s in STATE] + ["rad"] * n + ["rad/s"] * n
    return LawDefinition(
        name="sensors", modules=(_sensing, _kinematics), params=params, state=state,
        work=Layout("SensorWork", "work", []), signals=signals,
        measurement=ports_from(names, units),
        reference=ports_from([f"n_{i + 1}" for i in range(N_DRAWS)], ["1"] * N_DRAWS),
        command=ports_from(list(measurement_signal_names()), [s.unit for s in STATE]),
        dt=1.0, doc="the sensor model (filtered IMU, encoders, odometry, measurement delay)")


def sensing_params(model: SensorModel, J: np.ndarray, ball_radius: float, dt: float,
                   kinematics: str, position0: Any, ring_rows: int | None = None) -> Any:
    """The parameter record of :func:`sensing_definition` for a model.

    Parameters
    ----------
    model : SensorModel
    J : ndarray, shape (3, n)
        ``pinv(W)`` of the drive.
    ball_radius, dt : float
        [m], the sample period [s].
    kinematics : {"3d", "planar"}
        Resolved (not ``"auto"``).
    position0 : array_like, shape (2,)
        The odometry's start [m].
    ring_rows : int, optional
        Rows of the delay ring the record is for (default ``delay_steps + 1``).
    """
    J = np.asarray(J, dtype=float)
    rows = model.delay_steps + 1 if ring_rows is None else int(ring_rows)
    quantise, count = encoder_quantiser(model.encoder_counts_per_rev)
    return sensing_definition(J.shape[1], rows).params.make(
        angle_bias=model.imu_angle_bias, rate_bias=model.imu_rate_bias,
        angle_sigma=model.imu_angle_noise, rate_sigma=model.imu_rate_noise,
        quantise=quantise, count=count, exact=int(model.wheel_speed == "exact"),
        planar=int(kinematics == "planar"), J=J, dt=float(dt), ball_radius=float(ball_radius),
        position0=np.asarray(position0, dtype=float)[:2], delay=model.delay_steps)


def noise_draws(model: SensorModel, rng: np.random.Generator) -> np.ndarray:
    """The standard normal draws of one sample (the law's reference), from ``rng``.

    ``rng.standard_normal(3)`` for the angles, then for the rates, each only where its noise
    is positive (the others are zero): the numbers of ``rng.normal(0, sigma, 3)`` before
    scaling, so ``S`` samples use those of one ``rng.standard_normal((S, k))``, row by row.
    """
    z = np.zeros(N_DRAWS)
    if model.imu_angle_noise > 0.0:
        z[:3] = rng.standard_normal(3)
    if model.imu_rate_noise > 0.0:
        z[3:] = rng.standard_normal(3)
    return z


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

    Each sample is a step of the sensor law (:func:`sensing_definition`, Python target).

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
        self.last: Reading | None = None
        self._law: Any = None  # the law's Python target, built by reset

    def law_params(self, position0: Any = (0.0, 0.0), ring_rows: int | None = None) -> Any:
        """The sensor law's parameter record of this suite with the odometry starting at
        ``position0`` (what :meth:`measure` runs; the compiled loop prints the same law)."""
        return sensing_params(self.model, self.J, self.radius, self.dt, self.kinematics,
                              position0, ring_rows)

    def reset(self, x0: np.ndarray) -> None:
        """Start a run: odometry at the initial position, encoders at zero, no history."""
        params = self.law_params(np.asarray(x0, dtype=float)[:2])
        self._law = sensing_definition(self.n_wheels, self.model.delay_steps + 1).instance(params)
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
        if self._law is None:
            self.reset(np.zeros(N_X))
        z = noise_draws(self.model, self.rng)
        y = np.concatenate([np.asarray(x, dtype=float), np.asarray(wheel_angles, dtype=float),
                            np.asarray(wheel_speeds, dtype=float)])
        law = self._law
        out = law.step(y, z)
        o = law.signals
        self.last = Reading(measurement=o.measurement.copy(), encoder_angles=o.encoder.copy(),
                            wheel_speeds=o.speeds.copy())
        return out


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
    "KINEMATICS", "MEASUREMENT_SUFFIX", "N_DRAWS", "WHEEL_SPEED_SOURCES", "Reading",
    "SensorModel", "SensorSuite", "ball_velocity", "count_resolution", "encoder_quantiser",
    "make_rng", "measurement_signal_names", "noise_draws", "plant_kinematics", "quantize_angle",
    "relative_angular_velocity", "sensing_definition", "sensing_params", "wheel_speed_function",
]
