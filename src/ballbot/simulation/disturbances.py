"""External disturbances on the body: force pulses ("kicks") and torque pulses.

Each disturbance is active on the half-open interval ``[start, start + duration)`` and constant
while active. The simulator splits its integration intervals at every start and end time, so a
pulse is integrated exactly: its impulse is ``force * duration`` [N s] whatever the controller's
sample period. It turns a disturbance into generalised forces with the plant's
:meth:`~ballbot.models.base.Plant.external_generalized_force` and passes their sum as ``q_ext``.

Invalid values raise :class:`ballbot.errors.BallbotInputError` (a ``ValueError``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ballbot.errors import BallbotInputError, show_value
from ballbot.models.base import Plant


class Disturbance(Protocol):
    """What the simulator needs of a disturbance."""

    start: float
    duration: float

    @property
    def end(self) -> float:
        """First instant after the pulse [s]."""
        ...

    def active(self, t: float) -> bool:
        """Whether the pulse acts at time ``t``."""
        ...

    def generalized_force(self, plant: Plant, x: np.ndarray) -> np.ndarray:
        """Generalised forces, shape (5,), while active."""
        ...


def _vector3(value: object, what: str) -> tuple[float, float, float]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        arr = np.array([math.nan])
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise BallbotInputError(f"{what} must be three finite numbers (world x, y, z), got "
                                f"{show_value(value)}")
    return float(arr[0]), float(arr[1]), float(arr[2])


def _check_timing(start: object, duration: object, kind: str) -> tuple[float, float]:
    try:
        s, d = float(start), float(duration)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        raise BallbotInputError(
            f"{kind} start and duration must be numbers [s], got {show_value(start)}, "
            f"{show_value(duration)}"
        ) from None
    if not (math.isfinite(s) and s >= 0.0):
        raise BallbotInputError(f"{kind} start must be finite and >= 0 [s], got "
                                f"{show_value(start)}")
    if not (math.isfinite(d) and d > 0.0):
        raise BallbotInputError(f"{kind} duration must be finite and > 0 [s], got "
                                f"{show_value(duration)}")
    return s, d


@dataclass(frozen=True)
class _Pulse:
    start: float
    duration: float

    @property
    def end(self) -> float:
        """First instant after the pulse, ``start + duration`` [s]."""
        return self.start + self.duration

    def active(self, t: float) -> bool:
        """Whether the pulse acts at time ``t``: ``start <= t < end``."""
        return self.start <= t < self.end


@dataclass(frozen=True)
class ForceImpulse(_Pulse):
    """A constant force on the body for a short time (a push or kick).

    Parameters
    ----------
    start : float
        Time the force starts [s], >= 0.
    duration : float
        How long it acts [s], > 0.
    force : tuple of float, shape (3,)
        Force in world axes [N].
    height : float
        Point of application above the ball centre along the body's z axis [m].
    """

    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    height: float = 0.0
    kind: str = field(default="force", init=False)

    def __post_init__(self) -> None:
        s, d = _check_timing(self.start, self.duration, "ForceImpulse")
        object.__setattr__(self, "start", s)
        object.__setattr__(self, "duration", d)
        object.__setattr__(self, "force", _vector3(self.force, "ForceImpulse force [N]"))
        try:
            h = float(self.height)
        except (TypeError, ValueError, OverflowError):
            h = math.nan
        if not math.isfinite(h):
            raise BallbotInputError(f"ForceImpulse height must be finite [m], got "
                                    f"{show_value(self.height)}")
        object.__setattr__(self, "height", h)

    @property
    def impulse(self) -> np.ndarray:
        """Linear impulse ``force * duration``, shape (3,) [N s]."""
        return np.array(self.force) * self.duration

    def generalized_force(self, plant: Plant, x: np.ndarray) -> np.ndarray:
        """Generalised forces of the force at the current state, shape (5,)."""
        return np.asarray(
            plant.external_generalized_force(x, np.array(self.force), self.height, np.zeros(3)),
            dtype=float,
        )


@dataclass(frozen=True)
class TorquePulse(_Pulse):
    """A constant pure torque on the body for a short time.

    Parameters
    ----------
    start : float
        Time the torque starts [s], >= 0.
    duration : float
        How long it acts [s], > 0.
    torque : tuple of float, shape (3,)
        Torque in world axes [N m].
    """

    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kind: str = field(default="torque", init=False)

    def __post_init__(self) -> None:
        s, d = _check_timing(self.start, self.duration, "TorquePulse")
        object.__setattr__(self, "start", s)
        object.__setattr__(self, "duration", d)
        object.__setattr__(self, "torque", _vector3(self.torque, "TorquePulse torque [N m]"))

    @property
    def angular_impulse(self) -> np.ndarray:
        """Angular impulse ``torque * duration``, shape (3,) [N m s]."""
        return np.array(self.torque) * self.duration

    def generalized_force(self, plant: Plant, x: np.ndarray) -> np.ndarray:
        """Generalised forces of the torque at the current state, shape (5,)."""
        return np.asarray(
            plant.external_generalized_force(x, np.zeros(3), 0.0, np.array(self.torque)),
            dtype=float,
        )


def breakpoints(disturbances: Iterable[Disturbance]) -> list[float]:
    """Sorted distinct start and end times of the disturbances [s]."""
    times: set[float] = set()
    for d in disturbances:
        times.add(float(d.start))
        times.add(float(d.end))
    return sorted(times)


def describe(disturbance: Disturbance) -> dict[str, object]:
    """A JSON-ready description of a disturbance (SI units in the key names)."""
    if isinstance(disturbance, ForceImpulse):
        return {
            "kind": "force",
            "start_s": disturbance.start,
            "duration_s": disturbance.duration,
            "force_N": list(disturbance.force),
            "height_m": disturbance.height,
        }
    if isinstance(disturbance, TorquePulse):
        return {
            "kind": "torque",
            "start_s": disturbance.start,
            "duration_s": disturbance.duration,
            "torque_Nm": list(disturbance.torque),
        }
    return {
        "kind": type(disturbance).__name__,
        "start_s": float(disturbance.start),
        "duration_s": float(disturbance.duration),
    }
