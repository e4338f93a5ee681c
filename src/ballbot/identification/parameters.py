"""The robot parameters an identification fits: robot-file paths, units, bounds and scales.

A free parameter is named by its path in the robot file (``docs/robot-file.md``):
``section.field`` (``body.com_height``, ``friction.ball_ground_viscous``) or, for a vector
field, ``section.field[i]`` (``body.inertia[1]``; ``body.inertia`` stands for all three). The
values are SI, as in :mod:`ballbot.params`; a robot with new values is a copy made with
:func:`dataclasses.replace` on the frozen parameter objects.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from ballbot.errors import BallbotInputError, did_you_mean, listing, short_path
from ballbot.params import MouseBallDrive, OmniwheelDrive, RobotParams


@dataclass(frozen=True)
class _FieldSpec:
    unit: str
    kind: str          # "positive", "nonnegative" or "any"
    size: int = 0      # 0: a scalar; 3: a vector of the robot file
    typical: float = 1.0   # the scale of a parameter whose value is 0 [SI]


_FIELDS: dict[str, _FieldSpec] = {
    "gravity": _FieldSpec("m/s^2", "positive"),
    "ball.mass": _FieldSpec("kg", "positive"),
    "ball.radius": _FieldSpec("m", "positive"),
    "ball.inertia": _FieldSpec("kg m^2", "positive"),
    "body.mass": _FieldSpec("kg", "positive"),
    "body.com_height": _FieldSpec("m", "positive"),
    "body.inertia": _FieldSpec("kg m^2", "positive", 3),
    "body.products_of_inertia": _FieldSpec("kg m^2", "any", 3, 0.01),
    "drive.wheel_radius": _FieldSpec("m", "positive"),
    "drive.wheel_inertia": _FieldSpec("kg m^2", "nonnegative", 0, 0.01),
    "drive.roller_radius": _FieldSpec("m", "positive"),
    "drive.roller_inertia": _FieldSpec("kg m^2", "nonnegative", 0, 0.001),
    "friction.ball_ground_viscous": _FieldSpec("N s/m", "nonnegative"),
    "friction.ball_ground_coulomb": _FieldSpec("N", "nonnegative"),
    "friction.ball_body_viscous": _FieldSpec("N m s/rad", "nonnegative", 0, 0.1),
    "friction.ball_body_coulomb": _FieldSpec("N m", "nonnegative", 0, 0.1),
    "motor.torque_constant": _FieldSpec("N m/A", "positive"),
    "motor.back_emf_constant": _FieldSpec("V s/rad", "positive"),
    "motor.resistance": _FieldSpec("ohm", "positive"),
    "motor.viscous_friction": _FieldSpec("N m s/rad", "nonnegative", 0, 1e-4),
    "motor.gear_ratio": _FieldSpec("1", "positive"),
}
"""Robot-file fields the identification can fit, with units, signs and the scale at 0."""

_PATH = re.compile(r"^(?P<field>[a-z_]+(?:\.[a-z_]+)?)(?:\[(?P<index>[0-9]+)\])?$")


def free_parameter_names() -> list[str]:
    """The robot-file paths ``--free`` accepts (vectors also as ``name[i]``)."""
    return list(_FIELDS)


@dataclass(frozen=True)
class FreeParameter:
    """One fitted robot parameter.

    Attributes
    ----------
    path : str
        Its robot-file path, ``section.field`` or ``section.field[i]`` for a vector entry.
    unit : str
        SI unit.
    base : float
        Its value in the base robot.
    scale : float
        ``s`` of ``p = base + s theta`` (> 0).
    lower, upper : float
        Bounds (the robot file's: masses > 0, friction >= 0, ...).
    """

    path: str
    unit: str
    base: float
    scale: float
    lower: float
    upper: float

    @property
    def field(self) -> str:
        """The robot-file field without the index."""
        return self.path.split("[", 1)[0]

    @property
    def index(self) -> int | None:
        """The vector index, or None."""
        m = _PATH.match(self.path)
        return None if m is None or m["index"] is None else int(m["index"])


def _owner(robot: RobotParams, section: str, where: str) -> Any:
    obj = getattr(robot, section)
    if obj is None:
        raise BallbotInputError(f"--free {where}: robot '{robot.name}' has no {section}: "
                                "section to fit")
    return obj


def get_value(robot: RobotParams, path: str) -> float:
    """The value of a robot-file path in a robot [SI]."""
    m = _PATH.match(path)
    if m is None:
        raise BallbotInputError(f"--free {path}: not a robot-file path (section.field)")
    parts = m["field"].split(".")
    if len(parts) > 1:
        _owner(robot, parts[0], path)
    value = get_field(robot, m["field"])
    return float(value if m["index"] is None else value[int(m["index"])])


def with_values(robot: RobotParams, values: dict[str, float]) -> RobotParams:
    """A copy of a robot with some robot-file paths set (``dataclasses.replace``)."""
    changes: dict[str, dict[str, Any]] = {}
    top: dict[str, Any] = {}
    for path, v in values.items():
        m = _PATH.match(path)
        assert m is not None, path
        parts = m["field"].split(".")
        if len(parts) == 1:
            top[parts[0]] = float(v)
            continue
        section, name = parts
        pending = changes.setdefault(section, {})
        if m["index"] is None:
            pending[name] = float(v)
        else:
            old = list(pending.get(name, getattr(getattr(robot, section), name)))
            old[int(m["index"])] = float(v)
            pending[name] = tuple(old)
    for section, fields in changes.items():
        top[section] = replace(getattr(robot, section), **fields)
    return replace(robot, **top)


def parse_free(spec: str | Sequence[str], robot: RobotParams) -> list[FreeParameter]:
    """The free parameters of ``--free body.mass,body.com_height,...`` for a robot.

    A vector field (``body.inertia``) stands for its three entries; ``body.inertia[1]`` is one.

    Raises
    ------
    BallbotInputError
        One line for an unknown path (with the closest name), a field the robot does not have
        (a drive of another kind, no motor section), an index out of range or a repeat.
    """
    items = [s.strip() for s in (spec.split(",") if isinstance(spec, str) else spec)]
    items = [s for s in items if s]
    if not items:
        raise BallbotInputError(f"--free: no parameter given (allowed: {listing(_FIELDS)})")
    drive = robot.drive
    own_drive = ({"drive.wheel_radius", "drive.wheel_inertia"} if isinstance(drive, OmniwheelDrive)
                 else {"drive.roller_radius", "drive.roller_inertia"}
                 if isinstance(drive, MouseBallDrive) else set())
    out: list[FreeParameter] = []
    for item in items:
        m = _PATH.match(item)
        name = m["field"] if m else item
        if m is None or name not in _FIELDS:
            raise BallbotInputError(f"--free {short_path(item, 60)}: not a parameter the "
                                    f"identification fits{did_you_mean(name, _FIELDS)} "
                                    f"(allowed: {listing(_FIELDS)})")
        spec_ = _FIELDS[name]
        if name.startswith("drive.") and name not in own_drive:
            raise BallbotInputError(f"--free {item}: robot '{robot.name}' has a {drive.kind} "
                                    f"drive without {name.split('.')[1]} (its fields: "
                                    f"{', '.join(sorted(own_drive)) or 'none'})")
        if spec_.size == 0 and m["index"] is not None:
            raise BallbotInputError(f"--free {item}: {name} is a number, not a vector")
        if spec_.size and m["index"] is not None and int(m["index"]) >= spec_.size:
            raise BallbotInputError(f"--free {item}: index {m['index']} out of range (0 to "
                                    f"{spec_.size - 1})")
        paths = ([f"{name}[{i}]" for i in range(spec_.size)]
                 if spec_.size and m["index"] is None else [item])
        for path in paths:
            if any(p.path == path for p in out):
                raise BallbotInputError(f"--free {path}: given twice")
            base = get_value(robot, path)
            scale = abs(base) if base != 0.0 else spec_.typical
            lower = {"positive": 1e-9 * scale, "nonnegative": 0.0}.get(spec_.kind, -math.inf)
            if path == "body.com_height":
                lower = max(lower, robot.ball.radius * (1.0 + 1e-9))
            out.append(FreeParameter(path=path, unit=spec_.unit, base=base, scale=scale,
                                     lower=lower, upper=math.inf))
    return out


def get_field(robot: RobotParams, field: str) -> Any:
    """A robot-file field's value (a number or a tuple) in a robot."""
    parts = field.split(".")
    owner: Any = robot if len(parts) == 1 else getattr(robot, parts[0])
    return getattr(owner, parts[-1])
