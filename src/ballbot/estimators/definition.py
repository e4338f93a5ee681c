"""The estimators' definitions: their tuning as data, their records, and what runs them.

An estimator is one law (:mod:`ballbot.law.definition`) run once per IMU sample:

* measurement ports: the raw reading vector of :mod:`ballbot.imu` (``gyro_x..z [rad/s]``,
  ``acc_x..z [m/s^2]``, ``enc_1..enc_n [rad]``);
* reference ports: the last command, ``tau_1..tau_n [N m]`` (held over the last IMU period;
  these estimators do not use it, a model-based one could);
* command ports: the 10-state estimate in the order of :mod:`ballbot.models.states`.

Kinds (:data:`ESTIMATOR_KINDS`; equations and tuning in ``docs/estimation.md``):

* ``complementary``: complementary filter of tilt, yaw from the integrated gyro
  (:mod:`ballbot.estimators.laws.complementary`);
* ``ekf``: extended Kalman filter of attitude and gyro bias (:mod:`ballbot.estimators.laws.ekf`).

Both estimate the ball's velocity and position from the encoders through the drive kinematics
with the estimated attitude and the gyro's body rate (:mod:`ballbot.estimators.laws.odometry`),
so each gives the whole state. :func:`estimator_law` turns an :class:`EstimatorSpec` (the
scenario file's ``estimator:`` section, :func:`parse_estimator`) into the law's definition and
parameter record; :class:`LawEstimator` runs it (Python target, or a C build from
:func:`ballbot.targets.c.c_library` through :class:`ballbot.targets.sil.CLaw`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ballbot.controllers.law_controller import LawRunner
from ballbot.controllers.laws import common as _common
from ballbot.controllers.lti import MEASUREMENT_PORTS, command_ports
from ballbot.drives import ball_angular_velocity_from_wheel_speeds
from ballbot.errors import BallbotInputError
from ballbot.estimators.laws import attitude as _attitude
from ballbot.estimators.laws import complementary as _complementary
from ballbot.estimators.laws import ekf as _ekf
from ballbot.estimators.laws import kinematics as _kinematics
from ballbot.estimators.laws import odometry as _odometry
from ballbot.imu import raw_reading_docs, raw_reading_names, raw_reading_units
from ballbot.law.definition import LawDefinition, ports_from
from ballbot.law.layout import Field, Layout
from ballbot.models.states import N_X
from ballbot.params import Imu, RobotParams

ESTIMATOR_KINDS: tuple[str, ...] = ("complementary", "ekf")
"""The estimators, by the name a scenario's ``estimator.kind`` gives."""

KINEMATICS: tuple[str, ...] = ("3d", "planar")
"""Drive kinematics of the odometry: the 3D model's or the planar model's (``ballbot.sensors``)."""

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class EstimatorSpec:
    """An estimator and its tuning (SI units; the scenario file's ``estimator:`` section).

    Attributes
    ----------
    kind : str
        One of :data:`ESTIMATOR_KINDS`.
    initial_attitude : tuple of float or None
        ``(phi, theta, psi)`` [rad] the filter starts from; None (default): roll and pitch from
        the first accelerometer sample, yaw the run's initial yaw (there is no heading sensor).
    accel_gate : float
        The accelerometer corrects the attitude only where ``| |f| - g | <= accel_gate``
        [m/s^2] (``inf``, default: always).
    compensate_rotation : bool
        Remove the acceleration of the mounting point ``r_b`` about the ball centre,
        ``alpha x r_b + Omega x (Omega x r_b)`` (from the gyro and the IMU's position), before
        taking the specific force for gravity.
    compensate_ball : bool
        Remove the ball centre's acceleration too, the change of the odometry's velocity over
        the last period (lags by about one period; noisy with coarse encoders).
    velocity_time_constant : float
        Time constant of the first-order low-pass of the ball velocity from the encoders [s]
        (0: none).
    time_constant : float
        ``complementary``: the filter's time constant tau [s]: below ``1 / (2 pi tau)`` the
        tilt follows the accelerometer, above it the gyro.
    gyro_bias : tuple of float, shape (3,)
        ``complementary``: the gyro bias subtracted [rad/s] (a calibration); ``ekf``: the
        initial bias estimate.
    gyro_noise : float
        ``ekf``: gyro white-noise density N_g [rad/s/sqrt(Hz)] (process noise of the angles).
    bias_walk : float
        ``ekf``: gyro bias random-walk density N_b [rad/s/sqrt(s)] (process noise of the bias).
    accel_noise : float
        ``ekf``: standard deviation of each accelerometer axis as a gravity measurement
        [m/s^2]: the sensor's noise plus the accelerations the filter does not model.
    attitude_std : tuple of float, shape (3,)
        ``ekf``: initial standard deviation of roll, pitch, yaw [rad].
    bias_std : float
        ``ekf``: initial standard deviation of each gyro bias [rad/s].
    """

    kind: str = "ekf"
    initial_attitude: tuple[float, float, float] | None = None
    accel_gate: float = math.inf
    compensate_rotation: bool = True
    compensate_ball: bool = True
    velocity_time_constant: float = 0.0
    time_constant: float = 1.0
    gyro_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gyro_noise: float = 0.01 * _DEG
    bias_walk: float = 1e-4
    accel_noise: float = 0.5
    attitude_std: tuple[float, float, float] = (5.0 * _DEG, 5.0 * _DEG, 1.0 * _DEG)
    bias_std: float = 0.5 * _DEG

    def __post_init__(self) -> None:
        if self.kind not in ESTIMATOR_KINDS:
            raise BallbotInputError(f"estimator kind {self.kind!r:.40}: allowed "
                                    f"{', '.join(ESTIMATOR_KINDS)}")
        for name in ("accel_gate", "time_constant", "velocity_time_constant", "gyro_noise",
                     "bias_walk", "accel_noise", "bias_std"):
            v = float(getattr(self, name))
            if math.isnan(v) or v < 0.0 or (math.isinf(v) and name != "accel_gate"):
                raise BallbotInputError(f"estimator {name} must be finite and >= 0, got {v!r}")
            object.__setattr__(self, name, v)
        if self.accel_noise <= 0.0:
            raise BallbotInputError(f"estimator accel_noise must be > 0 [m/s^2], got "
                                    f"{self.accel_noise!r}")
        for name in ("gyro_bias", "attitude_std") + (
                ("initial_attitude",) if self.initial_attitude is not None else ()):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise BallbotInputError(f"estimator {name} must be three finite numbers, got "
                                        f"{getattr(self, name)!r:.80}")
            object.__setattr__(self, name, tuple(float(v) for v in arr))
        if min(self.attitude_std) < 0.0:
            raise BallbotInputError("estimator attitude_std must be >= 0 [rad]")
        for name in ("compensate_rotation", "compensate_ball"):
            object.__setattr__(self, name, bool(getattr(self, name)))

    def with_changes(self, **changes: Any) -> EstimatorSpec:
        """A copy with some fields replaced."""
        return replace(self, **changes)

    def describe(self) -> dict[str, Any]:
        """JSON-ready description (SI units in the key names; only the kind's own tuning)."""
        out: dict[str, Any] = {
            "kind": self.kind,
            "initial_attitude_rad": (None if self.initial_attitude is None
                                     else list(self.initial_attitude)),
            "accel_gate_m_per_s2": None if math.isinf(self.accel_gate) else self.accel_gate,
            "compensate_rotation": self.compensate_rotation,
            "compensate_ball": self.compensate_ball,
            "velocity_time_constant_s": self.velocity_time_constant,
            "gyro_bias_rad_per_s": list(self.gyro_bias),
        }
        if self.kind == "complementary":
            out["time_constant_s"] = self.time_constant
        else:
            out.update(gyro_noise_rad_per_s_per_sqrt_hz=self.gyro_noise,
                       bias_walk_rad_per_s_per_sqrt_s=self.bias_walk,
                       accel_noise_m_per_s2=self.accel_noise,
                       attitude_std_rad=list(self.attitude_std), bias_std_rad_per_s=self.bias_std)
        return out


# --------------------------------------------------------------------------- the records
_ENTRY = {"complementary": _complementary, "ekf": _ekf}
_DOC = {
    "complementary": "complementary filter of tilt (accelerometer gravity direction and "
                     "integrated gyro), gyro yaw, ball velocity and position from the encoders",
    "ekf": "extended Kalman filter of attitude and gyro bias (gyro prediction, accelerometer "
           "gravity update), ball velocity and position from the encoders",
}
_EKF_NAMES = ("phi", "theta", "psi", "b_x", "b_y", "b_z")
_EKF_UNITS = ("rad^2",) * 3 + ("rad^2/s^2",) * 3


@functools.lru_cache(maxsize=32)
def estimator_definition(kind: str, n_wheels: int, dt: float) -> LawDefinition:
    """The law of an estimator kind for ``n_wheels`` encoders, run every ``dt`` [s]."""
    if kind not in _ENTRY:
        raise BallbotInputError(f"estimator kind {kind!r:.40}: allowed "
                                f"{', '.join(ESTIMATOR_KINDS)}")
    n = int(n_wheels)
    ekf = kind == "ekf"
    params = [
        Field("dt", (), "s", "IMU sample period"),
        Field("gravity", (), "m/s^2", "g"),
        Field("init_from_accel", (), "1", "1: initial roll and pitch from the accelerometer",
              dtype="int"),
        Field("attitude0", (3,), "rad", "initial (phi, theta, psi); with init_from_accel the "
              "yaw only"),
        Field("accel_gate", (), "m/s^2", "accelerometer used where | |f| - g | <= this"),
        Field("compensate_rotation", (), "1", "1: acceleration of the mounting point about the "
              "ball centre removed", dtype="int"),
        Field("compensate_ball", (), "1", "1: acceleration of the ball centre (odometry) "
              "removed", dtype="int"),
        Field("imu_position", (3,), "m", "accelerometer position, body axes from the ball "
              "centre"),
        Field("J", (3, n), "rad per rad", "pinv(W): ball rotation relative to the body per "
              "wheel rotation (drive kinematics)"),
        Field("ball_radius", (), "m", "r"),
        Field("velocity_time_constant", (), "s", "low-pass of the ball velocity (0: none)"),
        Field("position0", (2,), "m", "initial ball position (x, y)"),
        Field("planar", (), "1", "1: planar-model kinematics (R = E = I)", dtype="int"),
        Field("gyro_bias", (3,), "rad/s",
              "initial gyro bias estimate" if ekf else "gyro bias subtracted"),
    ]
    if ekf:
        params += [
            Field("gyro_noise", (), "rad/s/sqrt(Hz)", "gyro white-noise density N_g"),
            Field("bias_walk", (), "rad/s/sqrt(s)", "gyro bias random-walk density N_b"),
            Field("accel_noise", (), "m/s^2", "accelerometer standard deviation as a gravity "
                  "measurement"),
            Field("initial_std", (6,), "rad, rad/s", "initial standard deviations of "
                  "(phi, theta, psi, b_x, b_y, b_z)"),
        ]
    else:
        params.append(Field("time_constant", (), "s", "complementary filter time constant"))
    state = [
        Field("started", (1,), "1", "0 until the first sample after a reset", dtype="int"),
        Field("att", (3,), "rad", "attitude estimate (phi, theta, psi)"),
        Field("gyro_prev", (3,), "rad/s", "last gyro reading"),
        Field("odo_started", (1,), "1", "samples the odometry has seen (0, 1, 2: two or more)",
              dtype="int"),
        Field("enc_prev", (n,), "rad", "last encoder reading"),
        Field("att_prev", (3,), "rad", "attitude estimate of the last sample"),
        Field("omega_prev", (3,), "rad/s", "body rate of the last sample"),
        Field("wb_prev", (3,), "rad/s", "body rate in world axes of the last sample"),
        Field("vraw_prev", (2,), "m/s", "unfiltered ball velocity of the last sample"),
        Field("position", (2,), "m", "ball position estimate"),
        Field("velocity", (2,), "m/s", "ball velocity estimate"),
    ]
    work = [
        Field("omega", (3,), "rad/s", "body rate (gyro less bias)"),
        Field("rates", (3,), "rad/s", "Euler-angle rates"),
        Field("f", (3,), "m/s^2", "specific force taken for gravity"),
        Field("rel", (3,), "rad", "ball rotation relative to the body over the last sample"),
        Field("wb", (3,), "rad/s", "body rate in world axes (planar: Euler-angle rates)"),
        Field("dball", (3,), "rad", "ball turn over the last period, world axes"),
        Field("vraw", (2,), "m/s", "unfiltered ball velocity (middle of the last period)"),
        Field("acc_c", (2,), "m/s^2", "ball acceleration (change of vraw per second)"),
    ]
    signals = [Field("accel_used", (1,), "1", "1 where the accelerometer corrected the "
                     "attitude")]
    if ekf:
        state += [Field("bias", (3,), "rad/s", "gyro bias estimate"),
                  Field("P", (6, 6), "rad, rad/s products", "covariance of the filter state")]
        work += [Field("F", (3, 6), "1", "transition Jacobian (its attitude rows)"),
                 Field("T", (3, 3), "1", "Euler-rate map of the body rate"),
                 Field("FP", (6, 6), "", "scratch product"),
                 Field("Paa", (3, 3), "rad^2", "attitude block of the predicted covariance"),
                 Field("H", (3, 6), "m/s^2 per rad", "measurement Jacobian"),
                 Field("PHt", (6, 3), "", "P H^T"),
                 Field("S", (3, 3), "m^2/s^4", "innovation covariance"),
                 Field("Si", (3, 3), "s^4/m^2", "its inverse"),
                 Field("K", (6, 3), "", "gain")]
        signals += [
            Field("bias", (3,), "rad/s", "gyro bias estimate",
                  names=("gyro_bias_x", "gyro_bias_y", "gyro_bias_z")),
            Field("P_diag", (6,), "rad^2, rad^2/s^2", "covariance diagonal",
                  names=tuple(f"P_{n_}" for n_ in _EKF_NAMES), units=_EKF_UNITS),
            Field("innovation", (3,), "m/s^2", "accelerometer innovation f - h",
                  names=("innovation_x", "innovation_y", "innovation_z")),
        ]
    else:
        signals.append(Field("tilt_acc", (2,), "rad", "roll and pitch of the accelerometer",
                             names=("phi_acc", "theta_acc")))
    names = raw_reading_names(n)
    return LawDefinition(
        name=f"estimator_{kind}",
        modules=(_ENTRY[kind], _attitude, _odometry, _kinematics, _common),
        params=Layout(f"Estimator{kind.title()}Params", "params", params),
        state=Layout(f"Estimator{kind.title()}State", "state", state),
        work=Layout(f"Estimator{kind.title()}Work", "work", work),
        signals=Layout(f"Estimator{kind.title()}Signals", "signals", signals),
        measurement=ports_from(names, raw_reading_units(n), raw_reading_docs(n)),
        reference=command_ports(n),
        command=MEASUREMENT_PORTS,
        dt=float(dt), doc=_DOC[kind], reset_name="estimator_reset",
    )


def estimator_law(spec: EstimatorSpec, robot: RobotParams, dt: float, *,
                  imu: Imu | None = None, kinematics: str = "3d",
                  x0: Any = None) -> tuple[LawDefinition, Any]:
    """The definition and parameter record of an estimator for a robot.

    Parameters
    ----------
    spec : EstimatorSpec
    robot : RobotParams
        Its drive (the encoders' kinematics, ``pinv(W)``), ball radius and gravity.
    dt : float
        IMU sample period [s].
    imu : Imu, optional
        The IMU whose readings it gets (its mounting point; default: the robot's ``imu``, a
        scenario's is ``scenario.imu.imu``).
    kinematics : {"3d", "planar"}
        The odometry's kinematics (the plant's, for ideal sensors to give the true state).
    x0 : array_like, shape (10,), optional
        The run's initial state: the odometry starts at its position, the yaw at its yaw
        (default: the origin, heading 0).

    Returns
    -------
    definition : LawDefinition
    params : named tuple
    """
    if kinematics not in KINEMATICS:
        raise BallbotInputError(f"estimator kinematics {kinematics!r:.40}: allowed "
                                f"{', '.join(KINEMATICS)}")
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise BallbotInputError(f"estimator sample period must be finite and > 0 [s], got {dt!r}")
    x0 = np.zeros(N_X) if x0 is None else np.asarray(x0, dtype=float)
    if x0.shape != (N_X,):
        raise ValueError(f"x0 must have shape ({N_X},), got {x0.shape}")
    n = robot.drive.n_actuators
    d = estimator_definition(spec.kind, n, dt)
    j = ball_angular_velocity_from_wheel_speeds(robot.drive, robot.ball.radius, np.eye(n))
    position = (robot.imu if imu is None else imu).position
    given = spec.initial_attitude
    values: dict[str, Any] = dict(
        dt=dt, gravity=robot.gravity, init_from_accel=int(given is None),
        attitude0=[0.0, 0.0, float(x0[4])] if given is None else list(given),
        accel_gate=spec.accel_gate, compensate_rotation=int(spec.compensate_rotation),
        compensate_ball=int(spec.compensate_ball),
        imu_position=np.asarray(position, dtype=float), J=j, ball_radius=robot.ball.radius,
        velocity_time_constant=spec.velocity_time_constant, position0=x0[:2],
        planar=int(kinematics == "planar"), gyro_bias=spec.gyro_bias,
    )
    if spec.kind == "ekf":
        values.update(gyro_noise=spec.gyro_noise, bias_walk=spec.bias_walk,
                      accel_noise=spec.accel_noise,
                      initial_std=[*spec.attitude_std, *(3 * [spec.bias_std])])
    else:
        values["time_constant"] = spec.time_constant
    return d, d.params.make(values)


# --------------------------------------------------------------------------- running one
class LawEstimator:
    """An estimator defined by a law, run once per IMU sample.

    Parameters
    ----------
    definition : LawDefinition
    params : named tuple
    name : str
        The estimator kind.
    spec : EstimatorSpec, optional
        The tuning it was built from.
    runner : LawRunner, optional
        Default: the Python target, ``definition.instance(params)``.

    Attributes
    ----------
    dt : float
        IMU sample period [s].
    n_wheels : int
        Number of encoders (and of torques in the previous command).
    """

    def __init__(self, definition: LawDefinition, params: Any, *, name: str,
                 spec: EstimatorSpec | None = None,
                 runner: LawRunner | None = None) -> None:
        self.definition = definition
        self.params = params
        self.name = name
        self.spec = spec
        self.dt = definition.dt
        self.n_wheels = definition.n_r
        self.runner: LawRunner = definition.instance(params) if runner is None else runner

    @classmethod
    def build(cls, spec: EstimatorSpec, robot: RobotParams, dt: float,
              **options: Any) -> LawEstimator:
        """The estimator of ``spec`` for a robot (options of :func:`estimator_law`)."""
        d, params = estimator_law(spec, robot, dt, **options)
        return cls(d, params, name=spec.kind, spec=spec)

    def with_runner(self, runner: LawRunner) -> LawEstimator:
        """The same estimator run by another runner (e.g. its C build)."""
        return LawEstimator(self.definition, self.params, name=self.name, spec=self.spec,
                            runner=runner)

    def reset(self) -> None:
        """Start over (the next sample initialises the filter)."""
        self.runner.reset()

    def step(self, reading: np.ndarray, last_command: np.ndarray | None = None) -> np.ndarray:
        """One IMU sample: the 10-state estimate for a raw reading.

        Parameters
        ----------
        reading : ndarray, shape (6 + n,)
            The raw reading (:func:`ballbot.imu.raw_reading_names` order).
        last_command : ndarray, shape (n,), optional
            The torques held over the last IMU period [N m] (default zero).
        """
        r = np.zeros(self.n_wheels) if last_command is None else last_command
        return self.runner.step(np.asarray(reading, dtype=float), np.asarray(r, dtype=float))

    def signals(self) -> dict[str, float]:
        """The law's signals of the last step (one float per entry)."""
        return self.runner.signal_values()

    def signal_units(self) -> dict[str, str]:
        """Unit of each key of :meth:`signals`."""
        return {name: unit for f in self.definition.signals.fields
                for name, unit in zip(f.entry_names(), f.entry_units(), strict=True)}

    def run(self, readings: np.ndarray, commands: np.ndarray | None = None) -> np.ndarray:
        """Reset, then the estimates of a sequence of readings, shape (K, 10)."""
        readings = np.asarray(readings, dtype=float)
        self.reset()
        out = np.empty((readings.shape[0], N_X))
        for k, y in enumerate(readings):
            out[k] = self.step(y, None if commands is None else commands[k])
        return out
