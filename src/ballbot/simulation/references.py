"""Reference trajectories: what the ball should do, as a function of time.

A reference is any object with a ``name`` and a method ``sample(t) -> ReferenceSample`` (see
:class:`ballbot.controllers.base.ReferenceSample`). The simulator samples it at every controller
sample and records the result as the six reference columns of a
:class:`~ballbot.simulation.result.SimResult` (``x_ref, y_ref, vx_ref, vy_ref, psi_ref,
psi_rate_ref``).

Every reference here may also command yaw: ``psi_ref(t) = yaw + yaw_rate * t``, with
``psi_rate_ref = yaw_rate`` (a constant heading by default). Positions are in metres in the world
frame, speeds in m/s, angles in radians.

Invalid values raise :class:`ballbot.errors.BallbotInputError` (a ``ValueError``) with a
one-line message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ballbot.controllers.base import ReferenceSample
from ballbot.errors import BallbotInputError, show_value

_NEGLIGIBLE_LENGTH = 1e-12
"""Path lengths at or below this [m] are treated as no motion."""


class Reference(Protocol):
    """Anything that can be sampled as a reference."""

    name: str

    def sample(self, t: float) -> ReferenceSample:
        """The reference at time ``t`` [s]."""
        ...


def _array(value: object) -> np.ndarray:
    """``value`` as a float array; an array of nan for what numpy cannot read as one (a ragged
    list, a string, an integer beyond the float range), so that the caller's check fails."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        return np.array([math.nan])


def _point(value: object, what: str) -> tuple[float, float]:
    """A finite 2-vector as a tuple of floats, or a one-line error."""
    arr = _array(value)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise BallbotInputError(f"{what} must be two finite numbers (x, y) [m], got "
                                f"{show_value(value)}")
    return float(arr[0]), float(arr[1])


def _finite(value: object, what: str) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        raise BallbotInputError(f"{what} must be a finite number, got {show_value(value)}") \
            from None
    if not math.isfinite(v):
        raise BallbotInputError(f"{what} must be finite, got {show_value(value)}")
    return v


def _positive(value: object, what: str) -> float:
    v = _finite(value, what)
    if v <= 0.0:
        raise BallbotInputError(f"{what} must be > 0, got {show_value(value)}")
    return v


@dataclass(frozen=True, kw_only=True)
class _Yaw:
    """Yaw part shared by the references: psi_ref = yaw + yaw_rate * t."""

    yaw: float = 0.0
    yaw_rate: float = 0.0

    def _check_yaw(self) -> None:
        object.__setattr__(self, "yaw", _finite(self.yaw, "yaw [rad]"))
        object.__setattr__(self, "yaw_rate", _finite(self.yaw_rate, "yaw_rate [rad/s]"))

    def _sample(self, t: float, position: np.ndarray, velocity: np.ndarray) -> ReferenceSample:
        return ReferenceSample(
            position=position,
            velocity=velocity,
            yaw=self.yaw + self.yaw_rate * t,
            yaw_rate=self.yaw_rate,
        )


@dataclass(frozen=True)
class Hold(_Yaw):
    """Stay at one point.

    Parameters
    ----------
    position : tuple of float, shape (2,)
        Ball centre (x, y) to hold [m].
    yaw : float
        Heading psi at t = 0 [rad].
    yaw_rate : float
        Constant yaw rate [rad/s] (0: hold the heading).
    """

    position: tuple[float, float] = (0.0, 0.0)
    name: str = field(default="hold", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _point(self.position, "Hold position"))
        self._check_yaw()

    def sample(self, t: float) -> ReferenceSample:
        """The held point with zero velocity."""
        return self._sample(t, np.array(self.position), np.zeros(2))


@dataclass(frozen=True)
class Step(_Yaw):
    """Jump from ``start`` to ``target`` at ``time``.

    Parameters
    ----------
    target : tuple of float, shape (2,)
        Position after the step [m].
    time : float
        Step time [s]; the reference is ``target`` for t >= time.
    start : tuple of float, shape (2,)
        Position before the step [m].
    yaw, yaw_rate : float
        See :class:`Hold`.
    """

    target: tuple[float, float] = (0.0, 0.0)
    time: float = 0.0
    start: tuple[float, float] = (0.0, 0.0)
    name: str = field(default="step", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "target", _point(self.target, "Step target"))
        object.__setattr__(self, "start", _point(self.start, "Step start"))
        object.__setattr__(self, "time", _finite(self.time, "Step time [s]"))
        self._check_yaw()

    def sample(self, t: float) -> ReferenceSample:
        """``start`` before ``time``, ``target`` from then on; zero velocity."""
        p = self.target if t >= self.time else self.start
        return self._sample(t, np.array(p), np.zeros(2))


@dataclass(frozen=True)
class Ramp(_Yaw):
    """Move in a straight line from ``start`` to ``target`` at constant speed, then hold.

    The motion starts at ``t0`` and lasts ``|target - start| / speed``. The reported velocity is
    the path velocity (``speed`` along the line on ``[t0, t_arrival)``, zero before and after),
    so a controller can use it as feedforward.

    Parameters
    ----------
    target : tuple of float, shape (2,)
        End point [m].
    speed : float
        Speed along the line [m/s], > 0.
    start : tuple of float, shape (2,)
        Start point [m].
    t0 : float
        Time the motion starts [s].
    yaw, yaw_rate : float
        See :class:`Hold`.
    """

    target: tuple[float, float] = (0.0, 0.0)
    speed: float = 1.0
    start: tuple[float, float] = (0.0, 0.0)
    t0: float = 0.0
    name: str = field(default="ramp", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "target", _point(self.target, "Ramp target"))
        object.__setattr__(self, "start", _point(self.start, "Ramp start"))
        object.__setattr__(self, "speed", _positive(self.speed, "Ramp speed [m/s]"))
        object.__setattr__(self, "t0", _finite(self.t0, "Ramp t0 [s]"))
        self._check_yaw()

    @property
    def duration(self) -> float:
        """Time the motion takes [s]."""
        return math.dist(self.start, self.target) / self.speed

    @property
    def t_arrival(self) -> float:
        """Time the reference reaches ``target`` [s]."""
        return self.t0 + self.duration

    def sample(self, t: float) -> ReferenceSample:
        """Position on the line and the path velocity at time ``t``."""
        start, target = np.array(self.start), np.array(self.target)
        length = float(np.linalg.norm(target - start))
        # A move far below any physical scale (1e-12 m) is no move: its direction is noise.
        if t < self.t0 or length <= _NEGLIGIBLE_LENGTH:
            return self._sample(t, start if t < self.t0 else target, np.zeros(2))
        if t >= self.t_arrival:
            return self._sample(t, target, np.zeros(2))
        direction = (target - start) / length
        s = self.speed * (t - self.t0)
        return self._sample(t, start + s * direction, self.speed * direction)


@dataclass(frozen=True)
class Waypoints(_Yaw):
    """Piecewise-linear path through points at constant speed, then hold at the last one.

    The reference starts at ``points[0]`` at ``t0`` and moves along each segment in turn at
    ``speed`` (velocity reported on ``[t0, t_arrival)``); it holds the last point from
    ``t_arrival = t0 + length / speed`` on.

    Parameters
    ----------
    points : array_like, shape (k, 2)
        The waypoints (x, y) [m], k >= 1.
    speed : float
        Speed along the path [m/s], > 0.
    t0 : float
        Time the motion starts [s].
    yaw, yaw_rate : float
        See :class:`Hold`.
    """

    points: tuple[tuple[float, float], ...] = ((0.0, 0.0),)
    speed: float = 1.0
    t0: float = 0.0
    name: str = field(default="waypoints", init=False)

    def __post_init__(self) -> None:
        arr = _array(self.points)
        if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 1 or not np.all(
            np.isfinite(arr)
        ):
            raise BallbotInputError(
                f"Waypoints points must be a (k, 2) array of finite (x, y) [m] with k >= 1, "
                f"got shape {arr.shape}"
            )
        object.__setattr__(self, "points", tuple((float(a), float(b)) for a, b in arr))
        object.__setattr__(self, "speed", _positive(self.speed, "Waypoints speed [m/s]"))
        object.__setattr__(self, "t0", _finite(self.t0, "Waypoints t0 [s]"))
        self._check_yaw()

    @property
    def cumulative_length(self) -> np.ndarray:
        """Path length from the first point to each point, shape (k,) [m]."""
        seg = np.linalg.norm(np.diff(np.array(self.points), axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(seg)])

    @property
    def length(self) -> float:
        """Total path length [m]."""
        return float(self.cumulative_length[-1])

    @property
    def t_arrival(self) -> float:
        """Time the reference reaches the last point [s]."""
        return self.t0 + self.length / self.speed

    def sample(self, t: float) -> ReferenceSample:
        """Position on the path and the path velocity at time ``t``."""
        pts = np.array(self.points)
        cum = self.cumulative_length
        s = self.speed * (t - self.t0)
        if s < 0.0:
            return self._sample(t, pts[0].copy(), np.zeros(2))
        if s >= cum[-1]:
            return self._sample(t, pts[-1].copy(), np.zeros(2))
        # Segment i holds cum[i] <= s < cum[i + 1]; zero-length segments are skipped.
        i = int(np.searchsorted(cum, s, side="right")) - 1
        seg_len = cum[i + 1] - cum[i]
        direction = (pts[i + 1] - pts[i]) / seg_len
        return self._sample(t, pts[i] + (s - cum[i]) * direction, self.speed * direction)


@dataclass(frozen=True)
class StepSequence(_Yaw):
    """Jump to each target at its time (point-to-point moves), holding in between.

    Parameters
    ----------
    targets : array_like, shape (k, 2)
        Targets (x, y) [m].
    times : array_like, shape (k,)
        Time each target takes effect [s], increasing.
    start : tuple of float, shape (2,)
        Position held before the first time [m].
    yaw, yaw_rate : float
        See :class:`Hold`.
    """

    targets: tuple[tuple[float, float], ...] = ((0.0, 0.0),)
    times: tuple[float, ...] = (0.0,)
    start: tuple[float, float] = (0.0, 0.0)
    name: str = field(default="steps", init=False)

    def __post_init__(self) -> None:
        arr = _array(self.targets)
        times = _array(self.times)
        if (arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 1
                or times.shape != (arr.shape[0],) or not np.all(np.isfinite(arr))
                or not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0.0)):
            raise BallbotInputError(
                "StepSequence needs k targets (x, y) [m] and k increasing finite times [s], "
                f"got targets of shape {arr.shape} and times {times.tolist()}")
        object.__setattr__(self, "targets", tuple((float(a), float(b)) for a, b in arr))
        object.__setattr__(self, "times", tuple(float(v) for v in times))
        object.__setattr__(self, "start", _point(self.start, "StepSequence start"))
        self._check_yaw()

    def sample(self, t: float) -> ReferenceSample:
        """The latest target whose time has come (zero velocity)."""
        i = int(np.searchsorted(np.array(self.times), t, side="right")) - 1
        p = np.array(self.start) if i < 0 else np.array(self.targets[i])
        return self._sample(t, p, np.zeros(2))


@dataclass(frozen=True)
class Line(_Yaw):
    """Uniform motion along a straight line: p(t) = start + velocity (t - t0) for t >= t0.

    Lotfiani et al.'s straight line x = y = r t is ``Line(velocity=(r, r))``.

    Parameters
    ----------
    velocity : tuple of float, shape (2,)
        Constant velocity [m/s].
    start : tuple of float, shape (2,)
        Position at ``t0`` (and before) [m].
    t0 : float
        Time the motion starts [s].
    yaw, yaw_rate : float
        See :class:`Hold`.
    """

    velocity: tuple[float, float] = (0.0, 0.0)
    start: tuple[float, float] = (0.0, 0.0)
    t0: float = 0.0
    name: str = field(default="line", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity", _point(self.velocity, "Line velocity"))
        object.__setattr__(self, "start", _point(self.start, "Line start"))
        object.__setattr__(self, "t0", _finite(self.t0, "Line t0 [s]"))
        self._check_yaw()

    def sample(self, t: float) -> ReferenceSample:
        """Position and velocity at time ``t``."""
        v = np.array(self.velocity)
        if t < self.t0:
            return self._sample(t, np.array(self.start), np.zeros(2))
        return self._sample(t, np.array(self.start) + v * (t - self.t0), v)


@dataclass(frozen=True)
class Circle(_Yaw):
    """Uniform motion on a circle: x = c_x + R sin(w t + a), y = c_y + R cos(w t + a).

    Lotfiani et al.'s circle x = 2 sin(0.05 t), y = 2 cos(0.05 t) is
    ``Circle(radius=2, omega=0.05)``.

    Parameters
    ----------
    radius : float
        Radius R [m], > 0.
    omega : float
        Angular rate w [rad/s] (> 0: clockwise seen from above, as the paper's parametrisation).
    center : tuple of float, shape (2,)
        Centre (c_x, c_y) [m].
    phase : float
        Phase a [rad].
    yaw, yaw_rate : float
        See :class:`Hold`.
    """

    radius: float = 1.0
    omega: float = 0.1
    center: tuple[float, float] = (0.0, 0.0)
    phase: float = 0.0
    name: str = field(default="circle", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _positive(self.radius, "Circle radius [m]"))
        object.__setattr__(self, "omega", _finite(self.omega, "Circle omega [rad/s]"))
        object.__setattr__(self, "center", _point(self.center, "Circle center"))
        object.__setattr__(self, "phase", _finite(self.phase, "Circle phase [rad]"))
        self._check_yaw()

    def sample(self, t: float) -> ReferenceSample:
        """Position and velocity at time ``t``."""
        a = self.omega * t + self.phase
        c = np.array(self.center)
        pos = c + self.radius * np.array([math.sin(a), math.cos(a)])
        vel = self.radius * self.omega * np.array([math.cos(a), -math.sin(a)])
        return self._sample(t, pos, vel)


@dataclass(frozen=True)
class JoystickVelocity(_Yaw):
    """Joystick-style velocity commands, ramped, integrated to a position and heading.

    Pham et al. 2018 drive the ball segway with a wireless joystick whose velocity command "is
    ramped to reduce the initial tilt angles of the body". Here the stick holds command j (ball
    velocity ``velocities[j]`` and yaw rate ``yaw_rates[j]``) from ``times[j]`` until the next
    time, and zero before ``times[0]``. Each component of the reference then follows its stick
    value through a rate limiter: it moves towards it at ``acceleration`` [m/s^2] (the yaw rate
    at ``yaw_acceleration`` [rad/s^2]) and stays there once reached. The reference position and
    yaw are the exact integrals of the ramped velocity and yaw rate, from ``start`` and ``yaw``
    at t = 0 (a constant ``yaw_rate`` is added as for every reference).

    Parameters
    ----------
    times : tuple of float, shape (k,)
        Time each stick command starts [s], >= 0 and increasing.
    velocities : tuple of (float, float), shape (k, 2)
        Commanded ball velocity (v_x, v_y) in world axes [m/s].
    yaw_rates : tuple of float, shape (k,), optional
        Commanded yaw rate [rad/s]; default zeros.
    acceleration : float
        Ramp of each velocity component [m/s^2], > 0.
    yaw_acceleration : float
        Ramp of the yaw rate [rad/s^2], > 0.
    start : tuple of float, shape (2,)
        Position at t = 0 [m].
    yaw, yaw_rate : float
        See :class:`Hold`.
    """

    times: tuple[float, ...] = (0.0,)
    velocities: tuple[tuple[float, float], ...] = ((0.0, 0.0),)
    yaw_rates: tuple[float, ...] | None = None
    acceleration: float = 0.5
    yaw_acceleration: float = 0.5
    start: tuple[float, float] = (0.0, 0.0)
    name: str = field(default="joystick", init=False)

    def __post_init__(self) -> None:
        times = _array(self.times).reshape(-1)
        vel = _array(self.velocities)
        k = times.size
        rates = (np.zeros(k) if self.yaw_rates is None
                 else _array(self.yaw_rates).reshape(-1))
        if (k < 1 or vel.shape != (k, 2) or rates.shape != (k,)
                or not np.all(np.isfinite(times)) or not np.all(np.isfinite(vel))
                or not np.all(np.isfinite(rates)) or times[0] < 0.0
                or np.any(np.diff(times) <= 0.0)):
            raise BallbotInputError(
                "JoystickVelocity needs k >= 1 increasing times >= 0 [s], k velocities (v_x, v_y) "
                f"[m/s] and k yaw rates [rad/s], all finite; got times {times.tolist()}, "
                f"velocities of shape {vel.shape}, yaw rates of shape {rates.shape}")
        object.__setattr__(self, "times", tuple(float(v) for v in times))
        object.__setattr__(self, "velocities", tuple((float(a), float(b)) for a, b in vel))
        object.__setattr__(self, "yaw_rates", tuple(float(v) for v in rates))
        object.__setattr__(self, "acceleration",
                           _positive(self.acceleration, "JoystickVelocity acceleration [m/s^2]"))
        object.__setattr__(self, "yaw_acceleration", _positive(
            self.yaw_acceleration, "JoystickVelocity yaw_acceleration [rad/s^2]"))
        object.__setattr__(self, "start", _point(self.start, "JoystickVelocity start"))
        self._check_yaw()

    @staticmethod
    def _advance(v: float, target: float, a: float, h: float) -> tuple[float, float]:
        """Rate-limited move of ``v`` towards ``target`` for ``h`` s: (new value, integral)."""
        d = target - v
        t_reach = abs(d) / a
        sign = math.copysign(1.0, d)
        if h <= t_reach:
            return v + sign * a * h, v * h + 0.5 * sign * a * h * h
        ramp = v * t_reach + 0.5 * sign * a * t_reach * t_reach
        return target, ramp + target * (h - t_reach)

    def ramped(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Ramped (v_x, v_y, yaw rate) at ``t`` and their integrals from 0 to ``t``, shape (3,)."""
        value, integral = np.zeros(3), np.zeros(3)
        if t <= 0.0:
            return value, integral
        targets = [(0.0, 0.0, 0.0)] + [
            (vx, vy, r) for (vx, vy), r in zip(self.velocities, self.yaw_rates, strict=True)]
        starts = (0.0,) + self.times
        ends = self.times + (math.inf,)
        rates = (self.acceleration, self.acceleration, self.yaw_acceleration)
        for s0, s1, target in zip(starts, ends, targets, strict=True):
            if s0 >= t:
                break
            h = min(s1, t) - s0
            if h <= 0.0:
                continue
            for c in range(3):
                value[c], dp = self._advance(value[c], target[c], rates[c], h)
                integral[c] += dp
        return value, integral

    def sample(self, t: float) -> ReferenceSample:
        """Ramped velocity and yaw rate at ``t`` with their integrals as position and yaw."""
        value, integral = self.ramped(t)
        return ReferenceSample(
            position=np.array(self.start) + integral[:2],
            velocity=value[:2].copy(),
            yaw=self.yaw + self.yaw_rate * t + float(integral[2]),
            yaw_rate=self.yaw_rate + float(value[2]),
        )
