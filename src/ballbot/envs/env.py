"""The single Gymnasium environments: balance, velocity tracking, waypoints (one lane).

:class:`BallbotEnv` is one environment of :class:`ballbot.envs.core.EnvCore`, stepped through
the compiled stepper (one lane): Pham's ball segway on the 3D model by default, observing what
its sensors measure, acting with wheel torques held over the control period. Registered as
``ballbot/Balance-v0``, ``ballbot/Velocity-v0`` and ``ballbot/Waypoints-v0``
(:mod:`ballbot.envs`). docs/environments.md documents observations, actions, rewards and
terminations.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ballbot.envs.core import EnvCore
from ballbot.envs.spaces import action_space, observation_names, observation_space
from ballbot.errors import BallbotInputError


class BallbotEnv(gym.Env):
    """A ballbot learning environment (one episode at a time).

    Parameters
    ----------
    task : {"balance", "velocity", "waypoints"}
        Balance from a random tilt; track a commanded ball velocity and yaw rate (drawn per
        episode); reach waypoints in turn.
    robot : str, Path or RobotParams
        The robot (default Pham's ball segway); with ``randomization`` and ``robot=None``, the
        sweep's.
    controller : str
        The built-in controller whose sample period is the control period, and the base
        controller of residual mode (a linear kind: ``pham-double-loop``, ``lqr``, ...).
    dt : float, optional
        Control period [s] (default: the controller's, 15 ms for Pham's double loop).
    step : float
        Largest RK4 step of the plant [s].
    episode_seconds : float
        Episode length before truncation [s].
    sensors : "robot", SensorModel or None
        What the robot measures: the robot file's sensors (encoders, IMU noise), a sensor model,
        or None (the true state).
    privileged : bool
        Append the true state to the observation.
    action : {"torque", "voltage"}
        Wheel torques [N m] or motor voltages [V] (the robot's motor model).
    residual : bool
        The action is added to the base controller's command (bounded by ``residual_scale``
        times the torque limit).
    torque_limit : float, optional
        Actuator torque limit [N m] (default: the robot motor's, else 30 N m).
    fall_tilt : float
        Tilt that ends the episode [rad].
    max_tilt : float, optional
        Largest initial tilt [rad] (default 5 deg for balance, 1 deg otherwise).
    randomization : str, Path or SweepSpec, optional
        A sweep spec whose distributions are drawn per episode (:mod:`ballbot.envs.
        randomization`).
    math_mode : {"exact", "fast"}
        The compiled plant's ``sin``, ``cos``, ``tanh``: libm (default) or the vectorised
        functions with a tested error bound (docs/performance.md, "Math modes").
    render_mode : None
        No rendering.
    **options
        Further :class:`~ballbot.envs.core.EnvCore` settings (``max_speed``, ``max_yaw_rate``,
        ``n_waypoints``, ``waypoint_radius``, ``weights``, ``residual_scale``).
    """

    metadata = {"render_modes": []}

    def __init__(self, task: str = "balance", *, render_mode: str | None = None,
                 **options: Any) -> None:
        if render_mode is not None:
            raise BallbotInputError(f"the ballbot environments do not render, got "
                                    f"render_mode={render_mode!r}")
        self.core = EnvCore(task, 1, **options)
        self.render_mode = None
        self.observation_space = observation_space(task, self.core.privileged)
        self.action_space = action_space(self.core.bound)
        self.observation_names = observation_names(task, self.core.privileged)
        self.dt = self.core.dt
        self._done = True

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.core.reset(0, self.np_random)
        self._done = False
        return self.core.observations()[0], self.core.info(0)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise BallbotInputError("the episode has ended: call reset() before step()")
        obs, r, term, trunc, success = self.core.step(action)
        terminated = bool(term[0])
        truncated = bool(trunc[0])
        self._done = terminated or truncated
        info = self.core.info(0)
        if self._done:
            info["success"] = bool(success[0])
        return obs[0].copy(), float(r[0]), terminated, truncated, info

    def close(self) -> None:
        self.core.close()


__all__ = ["BallbotEnv"]
