"""The environments' rewards, per period: one definition, compiled (numba), callable from Python.

Every task's reward is computed from the true state after the period (the simulator knows it;
the policy sees only the observation) and the torques applied over it:

* ``upright = 1 - (tilt / fall_tilt)^2``: 1 upright, 0 at the fall tilt;
* ``effort = effort_weight * mean((tau / tau_max)^2)``;
* balance: ``upright - position_weight * min(|p - p_hold|^2, 1 m^2) - effort``;
* velocity: ``upright - |v - v_cmd|^2 / v_scale^2 - yaw_weight (psi_dot - w_cmd)^2 - effort``;
* waypoints: ``upright + progress_weight * (d_before - d_after) + reach_bonus * reached - effort``
  (``d``: distance to the current waypoint [m]).

A period that ends in a fall (or a diverged or failed run) gives ``-fall_penalty`` instead.

:func:`period_reward` is the only code of these formulas: the environments' compiled
per-period bookkeeping (:mod:`ballbot.envs.compiled`) calls it for every environment, and it
can be called from Python as it is (a numba function) to inspect a reward.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass

import numpy as np
from numba import njit

BALANCE, VELOCITY, WAYPOINTS = 0, 1, 2
"""Task codes of the compiled code (:data:`TASK_CODES`)."""

TASK_CODES: dict[str, int] = {"balance": BALANCE, "velocity": VELOCITY, "waypoints": WAYPOINTS}
"""The tasks of :data:`ballbot.envs.spaces.TASKS` by code."""

W_EFFORT, W_POSITION, W_V_SCALE, W_YAW, W_PROGRESS, W_REACH, W_FALL = range(7)
"""Entries of :meth:`RewardWeights.as_array`, in the order of the fields."""


@dataclass(frozen=True)
class RewardWeights:
    """The rewards' constants (see the module docstring)."""

    effort_weight: float = 0.01
    position_weight: float = 0.1
    v_scale: float = 0.5
    yaw_weight: float = 0.1
    progress_weight: float = 10.0
    reach_bonus: float = 5.0
    fall_penalty: float = 10.0

    def as_array(self) -> np.ndarray:
        """The weights as the float array :func:`period_reward` reads (``W_*`` entries)."""
        return np.array(astuple(self), dtype=np.float64)


# no reference counting (_nrt=False): it allocates nothing, and the count's atomic updates of
# its six array arguments cost more than its arithmetic (see ballbot.envs.compiled)
@njit(cache=True, nogil=True, error_model="numpy", _nrt=False)
def period_reward(task, x, applied, fall_tilt, torque_scale, w, hold, command, progress,
                  reached, failed):
    """One environment's reward for one period (module docstring).

    Parameters
    ----------
    task : int
        ``BALANCE``, ``VELOCITY`` or ``WAYPOINTS``.
    x : ndarray, shape (10,)
        True state after the period.
    applied : ndarray, shape (n_u,)
        Torques applied over it [N m].
    fall_tilt : float
        Fall tilt [rad].
    torque_scale : ndarray, shape (n_u,)
        The torques' scale [N m].
    w : ndarray
        :meth:`RewardWeights.as_array`.
    hold : ndarray, shape (>= 2,)
        Balance: the position to hold [m] (its first two entries).
    command : ndarray, shape (3,)
        Velocity: ``(vx, vy, yaw_rate)`` commanded.
    progress : float
        Waypoints: distance gained towards the current waypoint [m].
    reached : bool
        Waypoints: a waypoint was reached this period.
    failed : bool
        The period ended in a fall (or diverged, failed).
    """
    if failed:
        return -w[W_FALL]
    c = math.cos(x[2]) * math.cos(x[3])
    tilt = math.acos(min(c, 1.0))  # |c| <= 1 but for rounding above 1
    r = 1.0 - (tilt / fall_tilt) ** 2
    n_u = applied.shape[0]
    zz = 0.0
    for i in range(n_u):
        z = applied[i] / torque_scale[i]
        zz += z * z
    r -= (w[W_EFFORT] / n_u) * zz
    if task == BALANCE:
        d2 = (x[0] - hold[0]) ** 2 + (x[1] - hold[1]) ** 2
        r -= w[W_POSITION] * min(d2, 1.0)
    elif task == VELOCITY:
        dv2 = (x[5] - command[0]) ** 2 + (x[6] - command[1]) ** 2
        r = r - dv2 / w[W_V_SCALE] ** 2 - w[W_YAW] * (x[9] - command[2]) ** 2
    else:
        r += w[W_PROGRESS] * progress + w[W_REACH] * (1.0 if reached else 0.0)
    return r
