"""The environments' rewards, per period, for N environments at once (NumPy).

Every task's reward is computed from the true state after the period (the simulator knows it;
the policy sees only the observation) and the torques applied over it:

* ``upright = 1 - (tilt / fall_tilt)^2``: 1 upright, 0 at the fall tilt;
* ``effort = effort_weight * mean((tau / tau_max)^2)``;
* balance: ``upright - position_weight * min(|p - p_hold|^2, 1 m^2) - effort``;
* velocity: ``upright - |v - v_cmd|^2 / v_scale^2 - yaw_weight (psi_dot - w_cmd)^2 - effort``;
* waypoints: ``upright + progress_weight * (d_before - d_after) + reach_bonus * reached - effort``
  (``d``: distance to the current waypoint [m]).

A period that ends in a fall (or a diverged or failed run) gives ``-fall_penalty`` instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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


def tilt(x: np.ndarray) -> np.ndarray:
    """Tilt ``arccos(cos(phi) cos(theta))`` of states (..., 10) [rad]."""
    c = np.cos(x[..., 2]) * np.cos(x[..., 3])
    return np.arccos(np.minimum(c, 1.0))  # |c| <= 1 but for rounding above 1


def upright(x: np.ndarray, fall_tilt: np.ndarray) -> np.ndarray:
    """``1 - (tilt / fall_tilt)^2``."""
    return 1.0 - (tilt(x) / fall_tilt) ** 2


def effort(applied: np.ndarray, torque_scale: np.ndarray, w: RewardWeights) -> np.ndarray:
    """``effort_weight * mean((tau / tau_max)^2)`` per environment."""
    z = applied / torque_scale
    return (w.effort_weight / z.shape[-1]) * np.einsum("...i,...i->...", z, z)


def reward(task: str, x: np.ndarray, applied: np.ndarray, fall_tilt: np.ndarray,
           torque_scale: np.ndarray, w: RewardWeights, *, hold: np.ndarray | None = None,
           command: np.ndarray | None = None, progress: np.ndarray | None = None,
           reached: np.ndarray | None = None, failed: np.ndarray | None = None) -> np.ndarray:
    """The period's reward of N environments (module docstring).

    Parameters
    ----------
    task : str
    x : ndarray, shape (N, 10)
        True states after the period.
    applied : ndarray, shape (N, n_u)
        Torques applied over it [N m].
    fall_tilt : ndarray, shape (N,)
        Fall tilt [rad].
    torque_scale : ndarray, shape (N, n_u) or (n_u,)
        The torques' scale [N m].
    hold : ndarray, shape (N, 2), optional
        Balance: the position to hold [m].
    command : ndarray, shape (N, 3), optional
        Velocity: ``(vx, vy, yaw_rate)`` commanded.
    progress, reached : ndarray, shape (N,), optional
        Waypoints: distance gained [m] and whether a waypoint was reached this period.
    failed : ndarray of bool, shape (N,), optional
        The period ended in a fall (or diverged, failed).
    """
    r = upright(x, fall_tilt) - effort(applied, torque_scale, w)
    if task == "balance":
        d2 = np.sum((x[:, :2] - hold) ** 2, axis=1)
        r = r - w.position_weight * np.minimum(d2, 1.0)
    elif task == "velocity":
        dv2 = np.sum((x[:, 5:7] - command[:, :2]) ** 2, axis=1)
        r = r - dv2 / w.v_scale ** 2 - w.yaw_weight * (x[:, 9] - command[:, 2]) ** 2
    else:
        r = r + w.progress_weight * progress + w.reach_bonus * reached
    if failed is not None:
        r = np.where(failed, -w.fall_penalty, r)
    return r
