"""What an environment observes and takes: observation layouts, spaces, action checks.

Observation (float64, SI units, in this order):

* the measurement: what the robot's controller receives (the 10 states of
  :mod:`ballbot.models.states`, through the sensor model: noisy IMU angles and rates, encoder
  odometry and wheel-speed velocities, delays), or the true state without a sensor model;
* the task's entries (:data:`TASK_OBSERVATIONS`): the velocity command, or the current
  waypoint relative to the measured position and the share of waypoints left;
* with ``privileged=True``: the true state (10), for critics or teachers that may see it.

Actions: wheel torques [N m] (``action="torque"``) or motor voltages [V] (``"voltage"``, through
the L = 0 motor law of :class:`ballbot.motors.MotorModel` at the wheel speeds of the period's
start), one per actuator, held over the control period. An action outside the action space is
clipped to it; a non-finite action or one of the wrong shape raises :class:`ActionError`
(:func:`action_array` checks the shape, the compiled step the rest).
"""

from __future__ import annotations

import numpy as np

from ballbot.errors import BallbotInputError
from ballbot.models.states import STATE_NAMES

TASKS: tuple[str, ...] = ("balance", "velocity", "waypoints")
"""The environments' tasks."""

TASK_OBSERVATIONS: dict[str, tuple[str, ...]] = {
    "balance": (),
    "velocity": ("vx_cmd", "vy_cmd", "yaw_rate_cmd"),
    "waypoints": ("waypoint_dx", "waypoint_dy", "waypoints_left"),
}
"""Observation entries each task adds after the measurement."""


class ActionError(BallbotInputError):
    """An action is not finite or has the wrong shape."""


def observation_names(task: str, privileged: bool) -> tuple[str, ...]:
    """Names of the observation's entries, in order."""
    names = tuple(f"{s}_meas" for s in STATE_NAMES) + TASK_OBSERVATIONS[task]
    if privileged:
        names += tuple(f"{s}_true" for s in STATE_NAMES)
    return names


def observation_space(task: str, privileged: bool):  # noqa: ANN201 - gymnasium type
    """The observation space: unbounded float64 entries (:func:`observation_names`)."""
    from gymnasium import spaces

    n = len(observation_names(task, privileged))
    return spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)


def action_space(bound: np.ndarray):  # noqa: ANN201
    """The action space: each actuator in ``[-bound, bound]`` (float64)."""
    from gymnasium import spaces

    bound = np.asarray(bound, dtype=np.float64)
    return spaces.Box(-bound, bound, dtype=np.float64)


def action_array(actions: object, n: int, n_u: int) -> np.ndarray:
    """The actions of n environments as a C-contiguous float64 (n, n_u) array (a view where
    it can be: the compiled step is called with one array type).

    Finiteness and clipping are checked where the actions are placed, in compiled code
    (:func:`ballbot.envs.compiled.before_period`).

    Raises
    ------
    ActionError
        For the wrong shape, or entries that are not numbers.
    """
    a = actions
    if type(a) is not np.ndarray or a.dtype != np.float64:
        try:
            a = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError):
            raise ActionError(f"action must be {n_u} numbers per environment, got "
                              f"{actions!r}") from None
    shape = a.shape
    if shape != (n, n_u) and not (n == 1 and shape == (n_u,)):
        want = f"({n_u},)" if n == 1 else f"({n}, {n_u})"
        raise ActionError(f"action must have shape {want}, got shape {shape}")
    return np.ascontiguousarray(a.reshape(n, n_u))


def non_finite_error(actions: np.ndarray, e: int) -> ActionError:
    """The error for environment e's non-finite action (of ``actions``, shape (n, n_u))."""
    where = f" (environment {e})" if actions.shape[0] > 1 else ""
    return ActionError(f"action must be finite, got {actions[e].tolist()}{where}")
