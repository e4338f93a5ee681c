"""Robot files: a documented YAML format for one ballbot's parameters (docs/robot-file.md).

Built-in robots live in ``ballbot/data/robots``; anywhere a robot name is accepted, a path to a
user's robot file works too.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ballbot.builtins import builtin_names, resolve
from ballbot.errors import FieldError
from ballbot.params import (
    Ball,
    Body,
    DirectDrive,
    Drive,
    Friction,
    Motor,
    MouseBallDrive,
    OmniwheelDrive,
    RobotParams,
    Sensors,
)
from ballbot.yamlfields import Fields, load_yaml_mapping

DRIVE_KINDS = ("omniwheels", "mouse-ball", "direct")

MAX_ENCODER_COUNTS = 2**32
"""Largest ``sensors.encoder_counts_per_rev`` of a robot or scenario file."""


def builtin_robot_names() -> list[str]:
    """Names of the robots shipped with the package, sorted."""
    return builtin_names("robots")


def resolve_robot_path(name_or_path: str | Path) -> Path:
    """The file behind a built-in robot name or a path (one-line error if neither)."""
    return resolve("robots", name_or_path, "robot")


def load_robot(name_or_path: str | Path | RobotParams) -> RobotParams:
    """Load and validate a robot by built-in name or file path.

    Parameters
    ----------
    name_or_path : str, Path or RobotParams
        A built-in robot name (see :func:`builtin_robot_names`), a path to a robot file, or an
        already loaded :class:`RobotParams` (returned unchanged).

    Returns
    -------
    RobotParams
    """
    if isinstance(name_or_path, RobotParams):
        return name_or_path
    path = resolve_robot_path(name_or_path)
    return parse_robot(load_yaml_mapping(path), source=str(path))


def parse_robot(data: dict[str, Any], source: str = "<robot>") -> RobotParams:
    """Validate a parsed robot mapping and build :class:`RobotParams`.

    Parameters
    ----------
    data : dict
        The mapping, as from ``yaml.safe_load``.
    source : str
        Name used in error messages.
    """
    top = Fields(source, data)
    name = top.string("name")
    cite = top.string("source")
    top.raw("notes", "")
    gravity = top.number("gravity", 9.81, positive=True, unit="m/s^2")

    b = top.section("ball")
    ball = Ball(
        mass=b.number("mass", positive=True, unit="kg"),
        radius=b.number("radius", positive=True, unit="m"),
        inertia=b.number("inertia", positive=True, unit="kg m^2"),
    )
    b.finish()

    body = _parse_body(top.section("body"), ball)
    drive = _parse_drive(top.section("drive"), ball)
    friction = _parse_friction(top.section("friction", {}))
    motor = _parse_motor(top.section("motor")) if top.has("motor") else None
    top.raw("motor", None)
    sensors = _parse_sensors(top.section("sensors", {}))
    provenance = _parse_provenance(top, data)
    top.finish()
    return RobotParams(
        name=name, source=cite, gravity=gravity, ball=ball, body=body, drive=drive,
        friction=friction, motor=motor, sensors=sensors, provenance=provenance,
    )


def _parse_body(f: Fields, ball: Ball) -> Body:
    mass = f.number("mass", positive=True, unit="kg")
    com = f.number("com_height", positive=True, unit="m")
    if com <= ball.radius:
        raise f.error(
            "com_height", com,
            f"the body sits on the ball, so its centre of mass must lie outside it "
            f"(> ball.radius = {ball.radius:g} m)",
        )
    inertia = f.vector("inertia", 3, positive=True, unit="kg m^2")
    products = f.vector("products_of_inertia", 3, (0.0, 0.0, 0.0), unit="kg m^2")
    ix, iy, iz = inertia
    for a, b_, c, label in ((ix, iy, iz, "I_z"), (iy, iz, ix, "I_x"), (iz, ix, iy, "I_y")):
        if c > a + b_ + 1e-12 * (a + b_):
            raise f.error(
                "inertia", list(inertia),
                f"principal inertias must satisfy the triangle inequality ({label} = {c:g} > "
                f"{a + b_:g}, the sum of the other two)",
            )
    f.finish()
    return Body(mass=mass, com_height=com, inertia=inertia, products_of_inertia=products)


def _parse_azimuths(f: Fields, default: Any = None) -> tuple[float, ...]:
    az = f.vector("azimuths_deg", None, default, minimum=-360.0, maximum=360.0, unit="deg")
    wrapped = sorted(a % 360.0 for a in az)
    for a, b in zip(wrapped, wrapped[1:] + [wrapped[0] + 360.0], strict=True):
        if len(wrapped) > 1 and b - a < 1e-9:
            raise f.error("azimuths_deg", list(az), "azimuths must be distinct (mod 360 deg)")
    return tuple(math.radians(a) for a in az)


def _parse_drive(f: Fields, ball: Ball) -> Drive:
    kind = f.string("kind", choices=DRIVE_KINDS)
    drive: Drive
    if kind == "omniwheels":
        n = f.integer("wheels", minimum=3, maximum=12)
        zenith = f.number("zenith_angle_deg", minimum=0.0, maximum=90.0, unit="deg")
        if zenith <= 0.0 or zenith >= 90.0:
            raise f.error("zenith_angle_deg", zenith, "an angle strictly between 0 and 90 deg "
                          "is required (0: no tilting torque, 90: no yaw torque)")
        default_az = [360.0 * i / n for i in range(n)]
        az = _parse_azimuths(f, default_az)
        if len(az) != n:
            raise f.error("azimuths_deg", [math.degrees(a) for a in az],
                          f"one azimuth per wheel ({n}) is required")
        drive = OmniwheelDrive(
            zenith_angle=math.radians(zenith),
            azimuths=az,
            wheel_radius=f.number("wheel_radius", positive=True, unit="m"),
            wheel_inertia=f.number("wheel_inertia", 0.0, minimum=0.0, unit="kg m^2"),
            wheel_mass=f.number("wheel_mass", 0.0, minimum=0.0, unit="kg"),
        )
    elif kind == "mouse-ball":
        n = f.integer("rollers", 2, minimum=2, maximum=4)
        az = _parse_azimuths(f, [90.0 * i for i in range(n)])
        if len(az) != n:
            raise f.error("azimuths_deg", [math.degrees(a) for a in az],
                          f"one azimuth per roller ({n}) is required")
        drive = MouseBallDrive(
            azimuths=az,
            roller_radius=f.number("roller_radius", positive=True, unit="m"),
            roller_inertia=f.number("roller_inertia", 0.0, minimum=0.0, unit="kg m^2"),
        )
    else:
        drive = DirectDrive()
    f.finish()
    return drive


def _parse_friction(f: Fields) -> Friction:
    out = Friction(
        ball_ground_viscous=f.number("ball_ground_viscous", 0.0, minimum=0.0, unit="N s/m"),
        ball_ground_coulomb=f.number("ball_ground_coulomb", 0.0, minimum=0.0, unit="N"),
        ball_body_viscous=f.number("ball_body_viscous", 0.0, minimum=0.0, unit="N m s/rad"),
        ball_body_coulomb=f.number("ball_body_coulomb", 0.0, minimum=0.0, unit="N m"),
        smoothing_velocity=f.number("smoothing_velocity", 1e-3, positive=True,
                                    unit="m/s or rad/s"),
    )
    f.finish()
    return out


def _parse_motor(f: Fields) -> Motor:
    out = Motor(
        torque_constant=f.number("torque_constant", positive=True, unit="N m/A"),
        back_emf_constant=f.number("back_emf_constant", positive=True, unit="V s/rad"),
        resistance=f.number("resistance", positive=True, unit="ohm"),
        gear_ratio=f.number("gear_ratio", 1.0, positive=True),
        inductance=f.number("inductance", 0.0, minimum=0.0, unit="H"),
        viscous_friction=f.number("viscous_friction", 0.0, minimum=0.0, unit="N m s/rad"),
        voltage_limit=_limit(f, "voltage_limit", "V"),
        torque_limit=_limit(f, "torque_limit", "N m"),
        current_limit=_limit(f, "current_limit", "A"),
    )
    f.finish()
    return out


def _limit(f: Fields, key: str, unit: str) -> float:
    """An optional positive limit; absent or null means none (infinite)."""
    if f.raw(key, None) is None:
        return math.inf
    return f.number(key, positive=True, unit=unit)


def _parse_sensors(f: Fields) -> Sensors:
    out = Sensors(
        encoder_counts_per_rev=f.integer("encoder_counts_per_rev", 0, minimum=0,
                                         maximum=MAX_ENCODER_COUNTS),
        imu_angle_noise=math.radians(f.number("imu_angle_noise_deg", 0.0, minimum=0.0,
                                              unit="deg")),
        imu_rate_noise=math.radians(f.number("imu_rate_noise_deg_per_s", 0.0, minimum=0.0,
                                             unit="deg/s")),
    )
    f.finish()
    return out


def _parse_provenance(top: Fields, data: dict[str, Any]) -> dict[str, str]:
    raw = top.raw("provenance", {}) or {}
    if not isinstance(raw, dict):
        raise top.error("provenance", raw, "a mapping of 'section.field: note' is required")
    out: dict[str, str] = {}
    for key, note in raw.items():
        if not isinstance(note, str) or not isinstance(key, str):
            raise FieldError(top.source, f"provenance.{key}", note, "a string note is required")
        node: Any = data
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                raise FieldError(top.source, f"provenance.{key}", note,
                                 "the key must name a field present in this file")
            node = node[part]
        out[key] = note
    return out


def robot_to_dict(params: RobotParams) -> dict[str, Any]:
    """The parameters as plain data in SI units (angles in degrees with ``_deg`` keys)."""
    d = params.drive
    drive: dict[str, Any] = {"kind": d.kind}
    if isinstance(d, OmniwheelDrive):
        drive.update(
            wheels=d.n_actuators, zenith_angle_deg=math.degrees(d.zenith_angle),
            azimuths_deg=[math.degrees(a) for a in d.azimuths], wheel_radius=d.wheel_radius,
            wheel_inertia=d.wheel_inertia, wheel_mass=d.wheel_mass,
        )
    elif isinstance(d, MouseBallDrive):
        drive.update(
            rollers=d.n_actuators, azimuths_deg=[math.degrees(a) for a in d.azimuths],
            roller_radius=d.roller_radius, roller_inertia=d.roller_inertia,
        )
    out: dict[str, Any] = {
        "name": params.name,
        "source": params.source,
        "gravity": params.gravity,
        "ball": vars(params.ball).copy(),
        "body": {
            "mass": params.body.mass, "com_height": params.body.com_height,
            "inertia": list(params.body.inertia),
            "products_of_inertia": list(params.body.products_of_inertia),
        },
        "drive": drive,
        "friction": vars(params.friction).copy(),
        "motor": None if params.motor is None else {
            k: (None if v == math.inf else v) for k, v in vars(params.motor).items()
        },
        "sensors": {
            "encoder_counts_per_rev": params.sensors.encoder_counts_per_rev,
            "imu_angle_noise_deg": math.degrees(params.sensors.imu_angle_noise),
            "imu_rate_noise_deg_per_s": math.degrees(params.sensors.imu_rate_noise),
        },
        "provenance": dict(params.provenance),
    }
    return out
