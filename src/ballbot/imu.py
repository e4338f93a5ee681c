"""Raw sensors: what a real IMU's gyro and accelerometer read, and the wheel encoders.

:mod:`ballbot.sensors` hands the controller noisy Euler angles and rates, as if a filter on the
robot had already turned the IMU's readings into a state. This module models the readings
themselves, for an estimator (:mod:`ballbot.estimators`) to turn into a state. The equations,
units and conventions are in ``docs/estimation.md``; in short, at a state ``x = [q, q_dot]``
with derivative ``x_dot = [q_dot, q_ddot]`` (from the plant's ``dynamics``):

Kinematics (the 3D model's, :mod:`ballbot.models.newton_euler`)
-------------------------------------------------------------
* ``R = Rz(psi) Ry(theta) Rx(phi)`` body to world, ``E(theta, psi)`` the Euler-rate matrix:
  the body's angular velocity is ``omega = E [phi_dot, theta_dot, psi_dot]`` (world axes),
  ``Omega = R^T omega`` (body axes), its angular acceleration
  ``alpha = E q_ddot_angles + E_dot q_dot_angles``.
* The body frame's origin is the ball centre (:mod:`ballbot.params`: the body's point at the
  ball centre moves with it), at ``c = [x, y, r]``, so ``a_c = [x_ddot, y_ddot, 0]``. The
  accelerometer sits at ``r_b`` (``imu.position``, body axes) from it, at
  ``p = c + R r_b``, whose acceleration is the rigid-body formula
  ``a_p = a_c + alpha x rho + omega x (omega x rho)`` with ``rho = R r_b``.

Readings (SI; each sensor in its own axes)
------------------------------------------
* gyro: ``w = (I + diag(s_g)) C_g^T Omega + b_g + sigma_g n_g`` [rad/s];
* accelerometer: the specific force ``f = R^T (a_p - g_vec)`` with ``g_vec = [0, 0, -g]``,
  read as ``(I + diag(s_a)) C_a^T f + b_a + sigma_a n_a`` [m/s^2]: at rest upright
  ``[0, 0, +g]``;
* encoders: each wheel angle relative to the body, truncated to whole counts
  (:func:`ballbot.sensors.quantize_angle`) [rad].

``C`` is the rotation of a sensor's axes from the body axes (its ``misalignment`` rotation
vector), ``s`` its scale errors, ``b`` its bias (the constant bias plus the random walk) and
``sigma = noise_density / sqrt(dt)`` its per-sample white-noise standard deviation at the IMU's
sample period ``dt``; each bias walks by ``bias_walk * sqrt(dt) * N(0, 1)`` per axis and sample,
starting at the constant bias.

Random numbers
--------------
Each sample of a :class:`RawSensors` makes exactly one call ``rng.standard_normal(12)`` (when a
sensor has white noise or a bias walk; none for deterministic sensors), used in this order:
gyro white noise (x, y, z), accelerometer white noise (x, y, z), gyro bias walk (x, y, z),
accelerometer bias walk (x, y, z). The reading uses the biases before this sample's walk.
``K`` samples therefore use the numbers of one call ``rng.standard_normal((K, 12))``, row by row,
so a compiled loop can draw them beforehand.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError
from ballbot.models.newton_euler import cross, euler_rate_bias, euler_rate_matrix, rotation
from ballbot.models.states import N_X
from ballbot.params import Imu, InertialSensor, RobotParams
from ballbot.sensors import _EXACT_COUNTS

GYRO_NAMES: tuple[str, ...] = ("gyro_x", "gyro_y", "gyro_z")
ACCEL_NAMES: tuple[str, ...] = ("acc_x", "acc_y", "acc_z")
N_INERTIAL = len(GYRO_NAMES) + len(ACCEL_NAMES)
"""Entries of the raw reading before the encoders."""

N_DRAWS = 12
"""Standard normal numbers drawn per IMU sample (module docstring, "Random numbers")."""

_G_VEC_UNIT = np.array([0.0, 0.0, -1.0])


def raw_reading_names(n_wheels: int) -> tuple[str, ...]:
    """Names of the raw reading vector: ``gyro_x..z, acc_x..z, enc_1..enc_n``."""
    return GYRO_NAMES + ACCEL_NAMES + tuple(f"enc_{i + 1}" for i in range(int(n_wheels)))


def raw_reading_units(n_wheels: int) -> tuple[str, ...]:
    """Units of :func:`raw_reading_names`."""
    return ("rad/s",) * 3 + ("m/s^2",) * 3 + ("rad",) * int(n_wheels)


def raw_reading_docs(n_wheels: int) -> dict[str, str]:
    """One line on each entry of the raw reading."""
    out = {f"gyro_{a}": f"angular velocity of the body about the gyro's {a} axis" for a in "xyz"}
    out |= {f"acc_{a}": f"specific force along the accelerometer's {a} axis (+g up at rest)"
            for a in "xyz"}
    out |= {f"enc_{i + 1}": f"wheel {i + 1} angle relative to the body, whole counts"
            for i in range(int(n_wheels))}
    return out


# --------------------------------------------------------------------------- kinematics
def _check_state(x: np.ndarray, what: str = "x") -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape != (N_X,):
        raise ValueError(f"{what} must have shape ({N_X},) (ballbot.models.states), got "
                         f"{x.shape}")
    return x


def _frames(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, E) at a state."""
    return rotation(x[2], x[3], x[4]), euler_rate_matrix(x[3], x[4])


def body_rate(x: np.ndarray) -> np.ndarray:
    """The body's angular velocity in body axes, ``Omega = R^T E [phi_dot, theta_dot, psi_dot]``.

    Parameters
    ----------
    x : ndarray, shape (10,)
        State (:mod:`ballbot.models.states`).

    Returns
    -------
    ndarray, shape (3,)
        [rad/s].
    """
    x = _check_state(x)
    rot, e = _frames(x)
    return rot.T @ (e @ x[7:10])


def _point_acceleration(rot: np.ndarray, e: np.ndarray, x: np.ndarray, x_dot: np.ndarray,
                        position: Any) -> np.ndarray:
    rates = x[7:10]
    omega = e @ rates
    alpha = e @ x_dot[7:10] + euler_rate_bias(x[3], x[4], rates)
    rho = rot @ np.asarray(position, dtype=float)
    a_c = np.array([x_dot[5], x_dot[6], 0.0])
    return a_c + cross(alpha, rho) + cross(omega, cross(omega, rho))


def point_acceleration(x: np.ndarray, x_dot: np.ndarray, position: np.ndarray) -> np.ndarray:
    """Acceleration of the body's point at ``position`` (body axes, from the ball centre).

    ``a_p = a_c + alpha x rho + omega x (omega x rho)``, ``rho = R position`` (module
    docstring).

    Parameters
    ----------
    x, x_dot : ndarray, shape (10,)
        State and its derivative (``plant.dynamics``).
    position : array_like, shape (3,)
        The point in body axes [m].

    Returns
    -------
    ndarray, shape (3,)
        World axes [m/s^2].
    """
    x = _check_state(x)
    x_dot = _check_state(x_dot, "x_dot")
    rot, e = _frames(x)
    return _point_acceleration(rot, e, x, x_dot, position)


def specific_force(x: np.ndarray, x_dot: np.ndarray, position: np.ndarray,
                   gravity: float) -> np.ndarray:
    """What an ideal accelerometer at ``position`` reads: ``R^T (a_p - g_vec)``, body axes.

    Parameters
    ----------
    x, x_dot : ndarray, shape (10,)
    position : array_like, shape (3,)
        Body axes from the ball centre [m].
    gravity : float
        g [m/s^2]; ``g_vec = [0, 0, -g]``.

    Returns
    -------
    ndarray, shape (3,)
        [m/s^2]; ``[0, 0, g]`` at rest upright.
    """
    x = _check_state(x)
    x_dot = _check_state(x_dot, "x_dot")
    rot, e = _frames(x)
    return rot.T @ (_point_acceleration(rot, e, x, x_dot, position) - gravity * _G_VEC_UNIT)


@functools.lru_cache(maxsize=64)
def sensor_matrix(scale_error: tuple[float, float, float],
                  misalignment: tuple[float, float, float]) -> np.ndarray:
    """``(I + diag(s)) C^T``: a body-axes vector as the sensor reads it, before bias and noise.

    ``C`` is the rotation by the ``misalignment`` rotation vector (the sensor's axes in body
    coordinates are its columns).
    """
    from scipy.spatial.transform import Rotation

    c = Rotation.from_rotvec(np.asarray(misalignment, dtype=float)).as_matrix()
    m = np.diag(1.0 + np.asarray(scale_error, dtype=float)) @ c.T
    m.setflags(write=False)
    return m


# --------------------------------------------------------------------------- model
def _finite3(value: Any, what: str) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise BallbotInputError(f"{what} must be three finite numbers, got {value!r:.80}")
    return float(arr[0]), float(arr[1]), float(arr[2])


def _checked_sensor(s: InertialSensor, what: str) -> InertialSensor:
    for name in ("noise_density", "bias_walk"):
        v = float(getattr(s, name))
        if not (math.isfinite(v) and v >= 0.0):
            raise BallbotInputError(f"{what}.{name} must be finite and >= 0, got {v!r}")
    scale = _finite3(s.scale_error, f"{what}.scale_error")
    if min(scale) <= -1.0:
        raise BallbotInputError(f"{what}.scale_error must be > -1 (a sensor that reads), got "
                                f"{list(scale)}")
    return InertialSensor(noise_density=float(s.noise_density),
                          bias=_finite3(s.bias, f"{what}.bias"), bias_walk=float(s.bias_walk),
                          scale_error=scale,
                          misalignment=_finite3(s.misalignment, f"{what}.misalignment"))


@dataclass(frozen=True)
class ImuModel:
    """The raw sensors of a run: an IMU (:class:`ballbot.params.Imu`) and the wheel encoders.

    Attributes
    ----------
    imu : Imu
        Mounting point, sample period and the gyro's and accelerometer's errors.
    encoder_counts_per_rev : int
        Counts per wheel revolution, >= 0 (0: ideal, unquantised).
    """

    imu: Imu = Imu()
    encoder_counts_per_rev: int = 0

    def __post_init__(self) -> None:
        imu = self.imu
        if imu.sample_time is not None:
            dt = float(imu.sample_time)
            if not (math.isfinite(dt) and dt > 0.0):
                raise BallbotInputError(f"imu.sample_time must be finite and > 0 [s], got {dt!r}")
        checked = Imu(position=_finite3(imu.position, "imu.position [m]"),
                      sample_time=None if imu.sample_time is None else float(imu.sample_time),
                      gyro=_checked_sensor(imu.gyro, "imu.gyro"),
                      accelerometer=_checked_sensor(imu.accelerometer, "imu.accelerometer"))
        object.__setattr__(self, "imu", checked)
        n = self.encoder_counts_per_rev
        if isinstance(n, bool) or int(n) != n or n < 0:
            raise BallbotInputError(f"encoder_counts_per_rev must be an integer >= 0, got {n!r}")
        object.__setattr__(self, "encoder_counts_per_rev", int(n))

    @classmethod
    def from_robot(cls, robot: RobotParams, **changes: Any) -> ImuModel:
        """The robot file's IMU and encoders, with some fields of this model replaced."""
        base = cls(imu=robot.imu, encoder_counts_per_rev=robot.sensors.encoder_counts_per_rev)
        return replace(base, **changes)

    @property
    def sample_time(self) -> float | None:
        """The IMU's sample period [s] (None: the controller's)."""
        return self.imu.sample_time

    @property
    def is_stochastic(self) -> bool:
        """Whether a sample draws random numbers."""
        return self.imu.gyro.is_stochastic or self.imu.accelerometer.is_stochastic

    @property
    def is_ideal(self) -> bool:
        """Error-free gyro and accelerometer and unquantised encoders."""
        return (self.imu.gyro.is_ideal and self.imu.accelerometer.is_ideal
                and self.encoder_counts_per_rev == 0)

    def samples_per_period(self, control_dt: float) -> int:
        """IMU samples per controller period, ``m = control_dt / imu.sample_time`` (whole).

        Raises
        ------
        BallbotInputError
            If the controller's period is not a whole multiple (>= 1) of the IMU's.
        """
        control_dt = float(control_dt)
        dt = control_dt if self.sample_time is None else self.sample_time
        m = round(control_dt / dt)
        if m < 1 or abs(m * dt - control_dt) > 1e-9 * control_dt:
            raise BallbotInputError(
                f"imu.sample_time = {dt:g} s: the controller's sample_time {control_dt:g} s must "
                "be a whole multiple (>= 1) of it")
        return int(m)

    def resolved(self, control_dt: float) -> ImuModel:
        """This model with its sample period set: the controller's ``/ m`` (checked)."""
        m = self.samples_per_period(control_dt)
        return replace(self, imu=replace(self.imu, sample_time=float(control_dt) / m))

    def describe(self) -> dict[str, Any]:
        """JSON-ready description (SI units in the key names)."""

        def sensor(s: InertialSensor, unit: str) -> dict[str, Any]:
            return {f"noise_density_{unit}_per_sqrt_hz": s.noise_density,
                    f"bias_{unit}": list(s.bias),
                    f"bias_walk_{unit}_per_sqrt_s": s.bias_walk,
                    "scale_error": list(s.scale_error),
                    "misalignment_rad": list(s.misalignment)}

        return {"position_m": list(self.imu.position), "sample_time_s": self.sample_time,
                "gyro": sensor(self.imu.gyro, "rad_per_s"),
                "accelerometer": sensor(self.imu.accelerometer, "m_per_s2"),
                "encoder_counts_per_rev": self.encoder_counts_per_rev}

    def build(self, plant: Any, rng: np.random.Generator) -> RawSensors:
        """The stateful raw sensors of one run on ``plant`` (its robot's gravity)."""
        if len(getattr(plant, "state", ())) != N_X:
            raise BallbotInputError(
                f"the raw IMU needs the {N_X}-state plants; '{plant.name}' has "
                f"{len(plant.state)} states")
        return RawSensors(self, float(plant.robot.gravity), rng)


def _sigma(s: InertialSensor, dt: float) -> float:
    return s.noise_density / math.sqrt(dt)


# --------------------------------------------------------------------------- the reading law
@functools.lru_cache(maxsize=16)
def reading_definition(n_wheels: int) -> Any:
    """The raw reading's law for ``n_wheels`` encoders (:mod:`ballbot.estimators.laws.reading`).

    The one definition of the measurement model: :class:`RawSensors` and :func:`raw_reading`
    run its Python target, the compiled loop prints it (``ballbot.targets.numba_source``).
    """
    from ballbot.estimators.laws import kinematics as _kinematics
    from ballbot.estimators.laws import reading as _reading
    from ballbot.law.definition import LawDefinition, ports_from
    from ballbot.law.layout import Field, Layout
    from ballbot.models.states import STATE

    n = int(n_wheels)
    params = Layout("ImuReadingParams", "params", [
        Field("gravity", (), "m/s^2", "g"),
        Field("position", (3,), "m", "accelerometer position, body axes from the ball centre"),
        Field("gyro_matrix", (3, 3), "1", "(I + diag(s_g)) C_g^T"),
        Field("accel_matrix", (3, 3), "1", "(I + diag(s_a)) C_a^T"),
        Field("gyro_bias", (3,), "rad/s", "constant gyro bias"),
        Field("accel_bias", (3,), "m/s^2", "constant accelerometer bias"),
        Field("white", (), "1", "1: white noise added", dtype="int"),
        Field("gyro_sigma", (), "rad/s", "gyro white noise per sample"),
        Field("accel_sigma", (), "m/s^2", "accelerometer white noise per sample"),
        Field("walk", (), "1", "1: the biases walk", dtype="int"),
        Field("gyro_walk", (), "rad/s", "gyro bias walk per sample"),
        Field("accel_walk", (), "m/s^2", "accelerometer bias walk per sample"),
        Field("quantise", (), "1", "1: encoders quantised", dtype="int"),
        Field("count", (), "rad", "one encoder count"),
    ])
    state = Layout("ImuReadingState", "state", [
        Field("gyro_bias", (3,), "rad/s", "gyro bias now"),
        Field("accel_bias", (3,), "m/s^2", "accelerometer bias now"),
    ])
    names = ([s.name for s in STATE] + [f"{s.name}_dot" for s in STATE]
             + [f"wheel_angle_{i + 1}" for i in range(n)])
    units = [s.unit for s in STATE] + [f"{s.unit}/s" for s in STATE] + ["rad"] * n
    draws = [f"n_{i + 1}" for i in range(N_DRAWS)]
    return LawDefinition(
        name="imu_reading", modules=(_reading, _kinematics),
        params=params, state=state, work=Layout("ImuReadingWork", "work", []),
        signals=Layout("ImuReadingSignals", "signals", []),
        measurement=ports_from(names, units), reference=ports_from(draws, ["1"] * N_DRAWS),
        command=ports_from(raw_reading_names(n), raw_reading_units(n)),
        dt=1.0, doc="the raw IMU's measurement model (gyro, accelerometer, encoders)")


def reading_params(model: ImuModel, gravity: float, n_wheels: int, *, white: bool,
                   walk: bool) -> Any:
    """The parameter record of :func:`reading_definition` for a model.

    ``white`` / ``walk``: the sample adds white noise / walks the biases (each needs the IMU's
    sample period when its density is positive).
    """
    imu = model.imu
    dt = model.sample_time
    if (white or walk) and dt is None:
        raise ValueError("white noise needs the IMU's sample period: use "
                         "ImuModel.resolved(controller dt)")
    counts = model.encoder_counts_per_rev
    quantise = 0 < counts <= _EXACT_COUNTS
    root = math.sqrt(dt) if walk else 0.0
    return reading_definition(n_wheels).params.make(
        gravity=float(gravity), position=np.asarray(imu.position, dtype=float),
        gyro_matrix=sensor_matrix(imu.gyro.scale_error, imu.gyro.misalignment),
        accel_matrix=sensor_matrix(imu.accelerometer.scale_error,
                                   imu.accelerometer.misalignment),
        gyro_bias=imu.gyro.bias, accel_bias=imu.accelerometer.bias, white=int(white),
        gyro_sigma=_sigma(imu.gyro, dt) if white else 0.0,
        accel_sigma=_sigma(imu.accelerometer, dt) if white else 0.0,
        walk=int(walk), gyro_walk=root * imu.gyro.bias_walk,
        accel_walk=root * imu.accelerometer.bias_walk, quantise=int(quantise),
        count=2.0 * math.pi / counts if quantise else 1.0)


def _white(model: ImuModel) -> bool:
    """Whether a stochastic sample of the model adds white noise."""
    return model.imu.gyro.noise_density > 0.0 or model.imu.accelerometer.noise_density > 0.0


def _law_input(x: np.ndarray, x_dot: np.ndarray, wheel_angles: Any) -> np.ndarray:
    return np.concatenate([_check_state(x), _check_state(x_dot, "x_dot"),
                           np.asarray(wheel_angles, dtype=float).reshape(-1)])


def raw_reading(model: ImuModel, x: np.ndarray, x_dot: np.ndarray, wheel_angles: np.ndarray,
                *, gravity: float, gyro_bias: np.ndarray | None = None,
                accel_bias: np.ndarray | None = None,
                white: np.ndarray | None = None) -> np.ndarray:
    """The raw reading vector at one instant (:func:`raw_reading_names` order).

    Deterministic: the random parts are arguments. Runs the reading law
    (:func:`reading_definition`).

    Parameters
    ----------
    model : ImuModel
        With its sample period set (:meth:`ImuModel.resolved`) when it has white noise.
    x, x_dot : ndarray, shape (10,)
        True state and its derivative (``plant.dynamics`` with the torques acting).
    wheel_angles : ndarray, shape (n,)
        True wheel angles relative to the body [rad].
    gravity : float
        g [m/s^2].
    gyro_bias, accel_bias : ndarray, shape (3,), optional
        The biases now (default: the model's constant biases).
    white : ndarray, shape (6,), optional
        Standard normal draws of the white noise, gyro x, y, z then accelerometer x, y, z
        (default: none).

    Returns
    -------
    ndarray, shape (6 + n,)
    """
    y = _law_input(x, x_dot, wheel_angles)
    n = y.shape[0] - 2 * N_X
    draws = np.zeros(N_DRAWS)
    if white is not None:
        z = np.asarray(white, dtype=float)
        if z.shape != (N_INERTIAL,):
            raise ValueError(f"white must have shape ({N_INERTIAL},), got {z.shape}")
        draws[:N_INERTIAL] = z
    law = _reading_law(model, float(gravity), n, white is not None and _white(model))
    imu = model.imu
    law.state.gyro_bias[:] = np.asarray(imu.gyro.bias if gyro_bias is None else gyro_bias,
                                        dtype=float)
    law.state.accel_bias[:] = np.asarray(
        imu.accelerometer.bias if accel_bias is None else accel_bias, dtype=float)
    return law.step(y, draws)


@functools.lru_cache(maxsize=32)
def _reading_law(model: ImuModel, gravity: float, n: int, white: bool) -> Any:
    """A Python-target instance of the reading law without bias walk (its state is set before
    every step: :func:`raw_reading` keeps none between calls)."""
    return reading_definition(n).instance(reading_params(model, gravity, n, white=white,
                                                         walk=False))


class RawSensors:
    """The raw sensors of one run: biases that walk, noise from the run's generator.

    Built by :meth:`ImuModel.build`. Call :meth:`sample` once per IMU sample, in time order.
    Each sample is a step of the reading law (:func:`reading_definition`, Python target).

    Parameters
    ----------
    model : ImuModel
        With its sample period set when a sensor is stochastic.
    gravity : float
        g [m/s^2].
    rng : numpy.random.Generator
        Source of the noise (module docstring: 12 numbers per sample, in a fixed order).

    Attributes
    ----------
    gyro_bias, accel_bias : ndarray, shape (3,)
        The biases the next sample reads with.
    """

    def __init__(self, model: ImuModel, gravity: float, rng: np.random.Generator) -> None:
        if model.is_stochastic and model.sample_time is None:
            raise BallbotInputError("a noisy IMU needs its sample period: give imu.sample_time "
                                    "or resolve it from the controller's (ImuModel.resolved)")
        self.model = model
        self.gravity = float(gravity)
        self.rng = rng
        self._laws: dict[int, Any] = {}
        self.reset()

    def _law(self, n: int) -> Any:
        law = self._laws.get(n)
        if law is None:
            stochastic = self.model.is_stochastic
            law = reading_definition(n).instance(reading_params(
                self.model, self.gravity, n, white=stochastic and _white(self.model),
                walk=stochastic))
            self._laws[n] = law
        return law

    def law_params(self, n_wheels: int) -> Any:
        """The reading law's parameter record of these sensors with ``n_wheels`` encoders (what
        :meth:`sample` runs; the compiled loop prints the same law)."""
        return self._law(int(n_wheels)).params

    def reset(self) -> None:
        """Start a run: biases at their constant values."""
        self.gyro_bias = np.array(self.model.imu.gyro.bias, dtype=float)
        self.accel_bias = np.array(self.model.imu.accelerometer.bias, dtype=float)

    def sample(self, x: np.ndarray, x_dot: np.ndarray, wheel_angles: np.ndarray) -> np.ndarray:
        """One IMU sample: the raw reading (see :func:`raw_reading`); the biases then walk."""
        z = self.rng.standard_normal(N_DRAWS) if self.model.is_stochastic else np.zeros(N_DRAWS)
        y = _law_input(x, x_dot, wheel_angles)
        law = self._law(y.shape[0] - 2 * N_X)
        law.state.gyro_bias[:] = self.gyro_bias
        law.state.accel_bias[:] = self.accel_bias
        out = law.step(y, z)
        self.gyro_bias = law.state.gyro_bias.copy()
        self.accel_bias = law.state.accel_bias.copy()
        return out


__all__ = [
    "ACCEL_NAMES", "GYRO_NAMES", "ImuModel", "N_DRAWS", "RawSensors", "body_rate",
    "point_acceleration", "raw_reading", "raw_reading_names", "raw_reading_units",
    "reading_definition", "reading_params", "sensor_matrix", "specific_force",
]
