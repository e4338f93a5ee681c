"""Physical parameters of one ballbot, as frozen, validated objects.

All values are SI: kg, m, kg m^2, N, N m, s, rad. Angles are stored in radians; robot files give
them in degrees with ``_deg`` in the key name (see ``docs/robot-file.md``). Derived quantities are
properties computed from the stored fields, never stored copies.

Frames and signs (used by every model, drive and controller of the package):

* World frame: x, y horizontal, z up. Gravity acts along -z.
* Body frame: origin at the ball centre; z along the body axis from the ball centre towards the
  body's centre of mass; x and y complete a right-handed frame. At the upright equilibrium the
  body frame coincides with the world frame.
* Body attitude: Tait-Bryan angles, R = Rz(psi) Ry(theta) Rx(phi) maps body to world
  coordinates. ``phi`` (roll, about x) > 0 tilts the body's top towards -y; ``theta`` (pitch,
  about y) > 0 tilts it towards +x; ``psi`` (yaw, about z) > 0 turns it counter-clockwise seen
  from above.
* Drive torque: the torque that the drive exerts on the ball (and, reversed, on the body),
  resolved in the body frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Ball:
    """The ball (spherical wheel).

    Attributes
    ----------
    mass : float
        Mass [kg].
    radius : float
        Radius [m].
    inertia : float
        Moment of inertia about any axis through its centre [kg m^2].
    """

    mass: float
    radius: float
    inertia: float


@dataclass(frozen=True)
class Body:
    """The body (everything above the ball that moves with the body frame).

    Attributes
    ----------
    mass : float
        Mass [kg], including the drive's motors and wheels unless they are given separately.
    com_height : float
        Distance from the ball centre to the body's centre of mass along body z [m].
    inertia : tuple of float
        Principal moments of inertia (I_x, I_y, I_z) about the body's centre of mass, along the
        body axes [kg m^2].
    products_of_inertia : tuple of float
        (I_xy, I_xz, I_yz) about the centre of mass [kg m^2]; the inertia tensor is
        [[I_x, -I_xy, -I_xz], [-I_xy, I_y, -I_yz], [-I_xz, -I_yz, I_z]].
    """

    mass: float
    com_height: float
    inertia: tuple[float, float, float]
    products_of_inertia: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def inertia_tensor(self) -> np.ndarray:
        """Inertia tensor about the centre of mass in body axes, shape (3, 3) [kg m^2]."""
        ix, iy, iz = self.inertia
        ixy, ixz, iyz = self.products_of_inertia
        return np.array([[ix, -ixy, -ixz], [-ixy, iy, -iyz], [-ixz, -iyz, iz]])


@dataclass(frozen=True)
class OmniwheelDrive:
    """Omniwheels pressing on the ball from above.

    Wheel i touches the ball at P_i = r_k [sin(a) cos(b_i), sin(a) sin(b_i), cos(a)] (body frame,
    a = zenith angle, b_i = azimuth) and drives the ball's surface along the horizontal tangent
    u_i = [-sin(b_i), cos(b_i), 0] (Pham et al. 2018, eq. 3-4, generalised to any a and b_i).

    Attributes
    ----------
    zenith_angle : float
        Angle between body z and the line from the ball centre to each contact point [rad].
    azimuths : tuple of float
        Azimuth of each wheel's contact point about body z, from body x [rad].
    wheel_radius : float
        Omniwheel radius [m].
    wheel_inertia : float
        Moment of inertia of one wheel (with what spins with it) about its axle [kg m^2].
    wheel_mass : float
        Mass of one wheel [kg] (informational: it is part of the body mass).
    """

    zenith_angle: float
    azimuths: tuple[float, ...]
    wheel_radius: float
    wheel_inertia: float = 0.0
    wheel_mass: float = 0.0
    kind: str = field(default="omniwheels", init=False)

    @property
    def n_actuators(self) -> int:
        """Number of motors."""
        return len(self.azimuths)

    @property
    def actuator_radius(self) -> float:
        """Radius of the driving element (the omniwheel) [m]."""
        return self.wheel_radius

    @property
    def actuator_inertia(self) -> float:
        """Axle inertia of one driving element [kg m^2]."""
        return self.wheel_inertia


@dataclass(frozen=True)
class MouseBallDrive:
    """Inverse mouse-ball drive: rollers driving the ball along meridians (Lotfiani et al.).

    Roller i touches the ball at azimuth b_i and drives its surface along the downward meridian,
    which turns the ball about the horizontal axis [-sin(b_i), cos(b_i), 0]. The drive exerts no
    torque about body z.

    Attributes
    ----------
    azimuths : tuple of float
        Azimuth of each driving roller's contact point [rad].
    roller_radius : float
        Radius of the driving rollers [m].
    roller_inertia : float
        Axle inertia of one roller [kg m^2].
    """

    azimuths: tuple[float, ...]
    roller_radius: float
    roller_inertia: float = 0.0
    kind: str = field(default="mouse-ball", init=False)

    @property
    def n_actuators(self) -> int:
        """Number of motors."""
        return len(self.azimuths)

    @property
    def actuator_radius(self) -> float:
        """Radius of the driving element (the roller) [m]."""
        return self.roller_radius

    @property
    def actuator_inertia(self) -> float:
        """Axle inertia of one driving element [kg m^2]."""
        return self.roller_inertia


@dataclass(frozen=True)
class DirectDrive:
    """Torques applied directly between body and ball, about the three body axes (ideal drive)."""

    kind: str = field(default="direct", init=False)

    @property
    def n_actuators(self) -> int:
        """Number of inputs (torque about body x, y, z)."""
        return 3

    @property
    def actuator_inertia(self) -> float:
        """No driving element spins: 0."""
        return 0.0


Drive = OmniwheelDrive | MouseBallDrive | DirectDrive


@dataclass(frozen=True)
class Friction:
    """Friction at the two contacts; all zero by default.

    Attributes
    ----------
    ball_ground_viscous : float
        Viscous rolling resistance on the ball's horizontal velocity [N s/m].
    ball_ground_coulomb : float
        Coulomb rolling resistance force [N].
    ball_body_viscous : float
        Viscous torque on the ball's angular velocity relative to the body [N m s/rad].
    ball_body_coulomb : float
        Coulomb torque between ball and body [N m].
    smoothing_velocity : float
        Velocity scale v_s of the smoothed Coulomb law F = F_c tanh(v / v_s) [m/s for the
        ground, rad/s for ball-body].
    """

    ball_ground_viscous: float = 0.0
    ball_ground_coulomb: float = 0.0
    ball_body_viscous: float = 0.0
    ball_body_coulomb: float = 0.0
    smoothing_velocity: float = 1e-3

    @property
    def is_frictionless(self) -> bool:
        """Whether every coefficient is zero."""
        return not any(
            (self.ball_ground_viscous, self.ball_ground_coulomb, self.ball_body_viscous,
             self.ball_body_coulomb)
        )


@dataclass(frozen=True)
class Motor:
    """DC motor driving one wheel or roller through a gearbox (Pham et al. 2018, eq. 21-26).

    Attributes
    ----------
    torque_constant : float
        k_t [N m/A] at the motor shaft.
    back_emf_constant : float
        k_e [V s/rad] at the motor shaft.
    resistance : float
        Armature resistance R [ohm].
    inductance : float
        Armature inductance L [H]; 0 neglects the electrical time constant.
    viscous_friction : float
        k_f [N m s/rad] at the motor shaft.
    gear_ratio : float
        Motor speed / wheel speed (>= 1 for a reduction).
    voltage_limit : float
        Largest |V| the driver can apply [V].
    torque_limit : float
        Largest |torque| at the wheel axle [N m]; ``inf`` for none.
    current_limit : float
        Largest |current| [A]; ``inf`` for none.
    """

    torque_constant: float
    back_emf_constant: float
    resistance: float
    gear_ratio: float = 1.0
    inductance: float = 0.0
    viscous_friction: float = 0.0
    voltage_limit: float = math.inf
    torque_limit: float = math.inf
    current_limit: float = math.inf


@dataclass(frozen=True)
class Sensors:
    """Sensor characteristics (all optional; zero noise and infinite resolution by default).

    Attributes
    ----------
    encoder_counts_per_rev : int
        Encoder counts per revolution of the wheel (0: ideal).
    imu_angle_noise : float
        Standard deviation of the IMU angle noise [rad].
    imu_rate_noise : float
        Standard deviation of the IMU rate noise [rad/s].
    """

    encoder_counts_per_rev: int = 0
    imu_angle_noise: float = 0.0
    imu_rate_noise: float = 0.0


@dataclass(frozen=True)
class InertialSensor:
    """The errors of one three-axis inertial sensor (gyro or accelerometer) of an IMU.

    Units are those of the quantity measured, ``U``: rad/s for a gyro, m/s^2 for an
    accelerometer (the model and its equations are in :mod:`ballbot.imu`).

    Attributes
    ----------
    noise_density : float
        White noise density [U/sqrt(Hz)], >= 0 (the datasheet's "noise density" or, for a gyro,
        "angle random walk"); sampled at period dt its per-sample standard deviation is
        ``noise_density / sqrt(dt)``.
    bias : tuple of float, shape (3,)
        Constant bias, sensor axes [U].
    bias_walk : float
        Bias random walk density [U/s/sqrt(Hz)] = [U/sqrt(s)], >= 0: the bias changes by
        ``bias_walk * sqrt(dt) * N(0, 1)`` per axis and sample.
    scale_error : tuple of float, shape (3,)
        Scale factor error per sensor axis [1] (0.001: reads 0.1 % high), each > -1.
    misalignment : tuple of float, shape (3,)
        Rotation vector [rad] of the sensor's axes relative to the body axes (their directions
        are those of the body axes turned by this rotation).
    """

    noise_density: float = 0.0
    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    bias_walk: float = 0.0
    scale_error: tuple[float, float, float] = (0.0, 0.0, 0.0)
    misalignment: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def is_ideal(self) -> bool:
        """No noise, bias, bias walk, scale error or misalignment."""
        return (self.noise_density == 0.0 and self.bias_walk == 0.0 and not any(self.bias)
                and not any(self.scale_error) and not any(self.misalignment))

    @property
    def is_stochastic(self) -> bool:
        """Whether the sensor draws random numbers (white noise or bias walk)."""
        return self.noise_density > 0.0 or self.bias_walk > 0.0


@dataclass(frozen=True)
class Imu:
    """An inertial measurement unit on the body: where it sits, how often and how well it reads.

    Attributes
    ----------
    position : tuple of float, shape (3,)
        Mounting point of the accelerometer in body axes from the body frame's origin, the ball
        centre [m].
    sample_time : float or None
        Sample period [s] (None: the controller's sample period).
    gyro, accelerometer : InertialSensor
        Their errors.
    """

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sample_time: float | None = None
    gyro: InertialSensor = InertialSensor()
    accelerometer: InertialSensor = InertialSensor()


@dataclass(frozen=True)
class RobotParams:
    """All physical parameters of one ballbot.

    Attributes
    ----------
    name : str
        Short name, e.g. ``pham-ball-segway``.
    source : str
        Citation of where the values come from.
    gravity : float
        Gravitational acceleration [m/s^2].
    ball, body, drive, friction : see the classes of the same names.
    motor : Motor or None
        Motor model, if known.
    sensors : Sensors
        Sensor model.
    imu : Imu
        The raw IMU (gyro and accelerometer, :mod:`ballbot.imu`); ideal by default.
    provenance : dict
        Dotted field path -> note, for every value that is not taken from the cited source.
    """

    name: str
    source: str
    gravity: float
    ball: Ball
    body: Body
    drive: Drive
    friction: Friction = Friction()
    motor: Motor | None = None
    sensors: Sensors = Sensors()
    imu: Imu = Imu()
    provenance: dict[str, str] = field(default_factory=dict, compare=False, hash=False)

    @property
    def total_mass(self) -> float:
        """Ball plus body mass [kg]."""
        return self.ball.mass + self.body.mass

    @property
    def body_inertia_about_ball_centre(self) -> np.ndarray:
        """Body inertia tensor about the ball centre, body axes, shape (3, 3) [kg m^2]."""
        lever = np.array([0.0, 0.0, self.body.com_height])
        return self.body.inertia_tensor + self.body.mass * (
            lever @ lever * np.eye(3) - np.outer(lever, lever)
        )

    @property
    def inertia_about_contact(self) -> np.ndarray:
        """Inertia of ball and body about the ground contact point, upright, shape (3, 3).

        The tilting (x, y) entries are those of the planar pendulum about the contact point with
        the ball rolling; [kg m^2].
        """
        r = self.ball.radius
        ball = (self.ball.inertia + self.ball.mass * r**2) * np.diag([1.0, 1.0, 0.0])
        ball[2, 2] = self.ball.inertia
        lever = np.array([0.0, 0.0, r + self.body.com_height])
        body = self.body.inertia_tensor + self.body.mass * (
            lever @ lever * np.eye(3) - np.outer(lever, lever)
        )
        return ball + body

    def with_changes(self, **changes: object) -> RobotParams:
        """A copy with some top-level fields replaced (``dataclasses.replace``)."""
        from dataclasses import replace

        return replace(self, **changes)
