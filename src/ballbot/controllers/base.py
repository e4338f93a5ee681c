"""The interface every controller implements."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np


@dataclass(frozen=True)
class ReferenceSample:
    """What the robot should do at one instant.

    Attributes
    ----------
    position : ndarray, shape (2,)
        Desired ball centre (x, y) in world axes [m].
    velocity : ndarray, shape (2,)
        Desired ball velocity [m/s].
    yaw : float
        Desired body yaw psi [rad].
    yaw_rate : float
        Desired yaw rate [rad/s].
    """

    position: np.ndarray = field(default_factory=lambda: np.zeros(2))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    yaw: float = 0.0
    yaw_rate: float = 0.0


REFERENCE_VECTOR = ("x_ref", "y_ref", "vx_ref", "vy_ref", "psi_ref", "psi_rate_ref")
"""The entries of the reference vector every law reads, in order (SI: m, m/s, rad, rad/s)."""


def reference_vector(reference: ReferenceSample) -> np.ndarray:
    """``r = [x_ref, y_ref, vx_ref, vy_ref, psi_ref, psi_rate_ref]``, shape (6,)."""
    pos = np.asarray(reference.position, dtype=float).reshape(2)
    vel = np.asarray(reference.velocity, dtype=float).reshape(2)
    return np.array([pos[0], pos[1], vel[0], vel[1], float(reference.yaw),
                     float(reference.yaw_rate)])


def controller_torque_limit(robot: Any, torque_limit: float | None) -> float:
    """A controller's own torque limit [N m]: the one given, else the robot motor's, else inf.

    Raises
    ------
    ValueError
        Unless the limit is > 0.
    """
    if torque_limit is None:
        motor = getattr(robot, "motor", None)
        torque_limit = motor.torque_limit if motor is not None else math.inf
    if not torque_limit > 0.0:
        raise ValueError(f"torque_limit must be > 0 [N m], got {torque_limit}")
    return float(torque_limit)


class Controller(Protocol):
    """A discrete-time controller run with zero-order hold.

    Attributes
    ----------
    dt : float
        Sample period [s].
    n_outputs : int
        Number of actuator torques it returns.
    """

    dt: float
    n_outputs: int

    def reset(self) -> None:
        """Clear integrators and any other internal state."""
        ...

    def step(
        self, t: float, measurement: np.ndarray, reference: ReferenceSample
    ) -> np.ndarray:
        """Actuator torques [N m], shape (n_outputs,), to hold until the next sample.

        Parameters
        ----------
        t : float
            Sample time [s].
        measurement : ndarray, shape (10,)
            Measured state in the order of :data:`ballbot.models.states.STATE_NAMES`.
        reference : ReferenceSample
            The reference at time ``t``.
        """
        ...

    def signals(self) -> dict[str, float]:
        """Internal signals of the last step (virtual torques, integrators, ...) for logging.

        Keys are ``name [unit]``-free names; units are given by :meth:`signal_units`.
        """
        ...

    def signal_units(self) -> dict[str, str]:
        """Unit of each key of :meth:`signals`."""
        ...
