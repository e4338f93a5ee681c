"""N episodes of one task on the compiled stepper: what the single and the vector env share.

:class:`EnvCore` owns a :class:`ballbot.fastsim.stepper.PeriodStepper` of N environments and
each environment's episode: its generator, its task (initial state, goal), its randomised robot,
sensors and pushes. The single environment is an EnvCore of one, the vector environment one of
N, so that both compute the same numbers for the same seeds and actions (the stepper's lanes are
bit for bit a lone environment's).

Episodes (docs/environments.md): the initial state is a random tilt (uniform in
``[0, max_tilt]``, uniform direction) and a uniform yaw at rest at the origin; an episode
terminates when the simulator's status is no longer ``ok`` (fell: the tilt exceeded the fall
tilt; diverged; failed: the base controller gave a non-finite command), or when the waypoint
task's last waypoint is reached; it is truncated after ``episode_seconds``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ballbot.envs.rewards import RewardWeights, reward
from ballbot.envs.spaces import TASKS, check_actions
from ballbot.errors import BallbotInputError

DEFAULT_TORQUE_LIMIT = 30.0
"""Actuator torque limit of a robot without a motor limit [N m] (the action bound)."""


def _draw_x0(rng: np.random.Generator, max_tilt: float) -> np.ndarray:
    """At rest at the origin, tilted by a uniform tilt towards a uniform direction, uniform
    yaw."""
    from ballbot.sweep.spec import tilt_to_angles

    tilt = rng.uniform(0.0, max_tilt)
    direction = rng.uniform(-math.pi, math.pi)
    psi = rng.uniform(-math.pi, math.pi)
    x0 = np.zeros(10)
    x0[2], x0[3] = tilt_to_angles(tilt, direction)
    x0[4] = psi
    return x0


class EnvCore:
    """N episodes of a task (see the module docstring and :class:`ballbot.envs.BallbotEnv` for
    the parameters)."""

    def __init__(self, task: str, n: int, *, robot: Any = "pham-ball-segway",
                 controller: str = "pham-double-loop", dt: float | None = None,
                 step: float = 1e-3, episode_seconds: float = 10.0, sensors: Any = "robot",
                 privileged: bool = False, action: str = "torque", residual: bool = False,
                 residual_scale: float = 0.25, torque_limit: float | None = None,
                 fall_tilt: float = math.radians(30.0), max_tilt: float | None = None,
                 max_speed: float = 0.5, max_yaw_rate: float = 0.5, n_waypoints: int = 3,
                 waypoint_radius: float = 0.15, randomization: Any = None,
                 weights: RewardWeights | None = None, threads: int = 1) -> None:
        import ballbot as bb
        from ballbot.envs.randomization import DomainRandomizer
        from ballbot.fastsim.stepper import PeriodStepper
        from ballbot.sensors import SensorModel

        if task not in TASKS:
            raise BallbotInputError(f"task must be one of {', '.join(TASKS)}, got {task!r}")
        if action not in ("torque", "voltage"):
            raise BallbotInputError(f"action must be 'torque' or 'voltage', got {action!r}")
        if action == "voltage" and residual:
            raise BallbotInputError("residual mode adds torques: use action='torque'")
        self.randomizer = None if randomization is None else DomainRandomizer(randomization)
        if robot is None and self.randomizer is not None:
            robot = self.randomizer.robot
        self.robot = bb.load_robot(robot)
        self.task = task
        self.n = int(n)
        self.plant = bb.make_plant(self.robot, "3d")
        self.controller = bb.make_controller(self.robot, controller, dt=dt)
        self.dt = float(self.controller.dt)
        self.max_steps = max(1, round(float(episode_seconds) / self.dt))
        if sensors == "robot":
            sensors = SensorModel.from_robot(self.robot)
        self.sensors = sensors
        self.privileged = bool(privileged)
        self.action_kind = action
        self.residual = bool(residual)
        motor = self.robot.motor
        if torque_limit is None:
            torque_limit = (motor.torque_limit if motor is not None
                            and math.isfinite(motor.torque_limit) else DEFAULT_TORQUE_LIMIT)
        self.torque_limit = float(torque_limit)
        n_u = len(self.plant.inputs)
        self.n_u = n_u
        if action == "voltage":
            if motor is None or not math.isfinite(motor.voltage_limit):
                raise BallbotInputError(f"robot '{self.robot.name}' has no motor with a voltage "
                                        "limit: action='voltage' needs one")
            from ballbot.motors import MotorModel

            self.motor = MotorModel(motor)
            self.bound = np.full(n_u, float(motor.voltage_limit))
        else:
            self.motor = None
            scale = float(residual_scale) if residual else 1.0
            self.bound = np.full(n_u, self.torque_limit * scale)
        self.fall_tilt = float(fall_tilt)
        self.max_tilt = (math.radians(5.0) if task == "balance" else math.radians(1.0)) \
            if max_tilt is None else float(max_tilt)
        self.max_speed = float(max_speed)
        self.max_yaw_rate = float(max_yaw_rate)
        self.n_waypoints = int(n_waypoints)
        self.waypoint_radius = float(waypoint_radius)
        self.weights = weights or RewardWeights()
        n_push = 0 if self.randomizer is None else len(self.randomizer.spec.base.disturbances)
        self.stepper = PeriodStepper(self.plant, self.controller, self.n, step=step,
                                     max_samples=self.max_steps + 1, max_pushes=max(1, n_push),
                                     threads=threads)
        n = self.n
        self.steps = np.zeros(n, np.int64)
        self.x0 = np.zeros((n, 10))
        self.command = np.zeros((n, 3))
        self.waypoints = np.zeros((n, max(1, self.n_waypoints), 2))
        self.wp_index = np.zeros(n, np.int64)
        self.fall = np.full(n, self.fall_tilt)
        self.scale = np.full((n, n_u), self.torque_limit)
        self.draws: list[Any] = [None] * n

    # ------------------------------------------------------------------ episodes
    def reset(self, e: int, rng: np.random.Generator) -> None:
        """Start environment e's episode with draws from ``rng`` (its generator)."""
        seed = int(rng.integers(0, 2**63 - 1))
        ep = np.random.default_rng(seed)
        x0 = _draw_x0(ep, self.max_tilt)
        robot, sensors, delay, pushes, limit = (self.robot, self.sensors, 0, (),
                                                self.torque_limit)
        noise_seed = int(ep.integers(0, 2**63 - 1))
        draw = None
        if self.randomizer is not None:
            draw = self.randomizer.draw(ep)
            robot = draw.robot
            sensors = draw.sensors if draw.sensors is not None else sensors
            delay = draw.delay_steps
            pushes = draw.pushes
            limit = draw.torque_limit if draw.torque_limit is not None else limit
            noise_seed = draw.noise_seed if draw.noise_seed is not None else noise_seed
        self.draws[e] = draw
        self.x0[e] = x0
        self.steps[e] = 0
        self.scale[e] = limit
        if self.task == "velocity":
            speed = ep.uniform(0.0, self.max_speed)
            heading = ep.uniform(-math.pi, math.pi)
            self.command[e] = (speed * math.cos(heading), speed * math.sin(heading),
                               ep.uniform(-self.max_yaw_rate, self.max_yaw_rate))
        elif self.task == "waypoints":
            p = np.zeros(2)
            for k in range(self.n_waypoints):
                d = ep.uniform(0.3, 1.0)
                a = ep.uniform(-math.pi, math.pi)
                p = p + d * np.array([math.cos(a), math.sin(a)])
                self.waypoints[e, k] = p
            self.wp_index[e] = 0
        self.stepper.reset(e, x0, robot=robot, torque_limit=limit, fall_tilt=self.fall_tilt,
                           sensors=sensors, delay_steps=delay, seed=noise_seed, pushes=pushes,
                           residual=self.residual)
        self._set_reference(np.array([e]))

    def _set_reference(self, idx: Any) -> None:
        """The base controller's reference ``[x, y, vx, vy, psi, psi_rate]`` at the period's
        start: hold the start, follow the velocity command, or go to the current waypoint."""
        ref = self.stepper.env.ref
        x0 = self.x0[idx]
        if self.task == "balance":
            ref[idx, :2] = x0[:, :2]
            ref[idx, 2:4] = 0.0
            ref[idx, 4] = x0[:, 4]
            ref[idx, 5] = 0.0
        elif self.task == "velocity":
            t = self.steps[idx] * self.dt
            cmd = self.command[idx]
            ref[idx, 0] = x0[:, 0] + t * cmd[:, 0]
            ref[idx, 1] = x0[:, 1] + t * cmd[:, 1]
            ref[idx, 2:4] = cmd[:, :2]
            ref[idx, 4] = x0[:, 4] + t * cmd[:, 2]
            ref[idx, 5] = cmd[:, 2]
        else:
            k = np.minimum(self.wp_index[idx], self.n_waypoints - 1)
            ref[idx, :2] = self.waypoints[idx, k]
            ref[idx, 2:4] = 0.0
            ref[idx, 4] = x0[:, 4]
            ref[idx, 5] = 0.0

    def observations(self, idx: Any = slice(None)) -> np.ndarray:
        """The observations of environments ``idx`` (docs/environments.md)."""
        meas = self.stepper.measurement[idx]
        parts = [meas]
        if self.task == "velocity":
            parts.append(self.command[idx])
        elif self.task == "waypoints":
            k = np.minimum(self.wp_index[idx], self.n_waypoints - 1)
            rows = np.arange(self.n)[idx]
            wp = self.waypoints[rows, k]
            left = (self.n_waypoints - self.wp_index[idx]) / self.n_waypoints
            parts += [wp - meas[..., :2], np.atleast_1d(left)[..., None]]
        if self.privileged:
            parts.append(self.stepper.env.x[idx])
        return np.concatenate(parts, axis=-1)

    # ------------------------------------------------------------------ stepping
    def step(self, actions: Any, active: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """One period of every environment (``active``: those that step; the others keep
        their state and get reward 0).

        Returns
        -------
        obs, reward, terminated, truncated, success : ndarray
            Per environment; ``success``: the episode ended without a fall (truncated, or all
            waypoints reached).
        """
        a = check_actions(actions, self.n, self.n_u, self.bound)
        st = self.stepper
        env = st.env
        if active is not None:
            a = np.where(active[:, None], a, 0.0)
        if self.motor is not None:
            a = self.motor.torque_from_voltage(a, st.wheel_speeds)
        env.action[:] = a
        d_before = self._waypoint_distance() if self.task == "waypoints" else None
        if active is not None:
            # environments that do not step this period: marked so the kernel skips them
            saved = env.status.copy()
            env.status[~active] = np.where(saved[~active] == 0, -1, saved[~active])
        st.step()
        if active is not None:
            env.status[~active] = saved[~active]
            self.steps[active] += 1
        else:
            self.steps += 1
        failed = env.status != 0
        reached = np.zeros(self.n, bool)
        progress = np.zeros(self.n)
        if self.task == "waypoints":
            d_after = self._waypoint_distance()
            progress = d_before - d_after
            reached = (d_after < self.waypoint_radius) & ~failed
            self.wp_index += reached
        r = reward(self.task, env.x, env.applied, self.fall, self.scale, self.weights,
                      hold=self.x0[:, :2], command=self.command, progress=progress,
                      reached=reached, failed=failed)
        done_wp = self.wp_index >= self.n_waypoints if self.task == "waypoints" else reached
        terminated = failed | done_wp
        truncated = (self.steps >= self.max_steps) & ~terminated
        success = truncated | (done_wp & ~failed)
        if self.task == "velocity":
            self._set_reference(slice(None))
        elif self.task == "waypoints" and reached.any():
            self._set_reference(np.flatnonzero(reached))
        obs = self.observations()
        if active is not None:
            r = np.where(active, r, 0.0)
            terminated &= active
            truncated &= active
            success &= active
        return obs, r, terminated, truncated, success

    def _waypoint_distance(self) -> np.ndarray:
        x = self.stepper.env.x
        k = np.minimum(self.wp_index, self.n_waypoints - 1)
        wp = self.waypoints[np.arange(self.n), k]
        return np.hypot(wp[:, 0] - x[:, 0], wp[:, 1] - x[:, 1])

    def info(self, e: int) -> dict[str, Any]:
        """Environment e's diagnostics: status, time, true state, applied torques."""
        env = self.stepper.env
        out = {"status": self.stepper.status_name(e), "t": float(self.steps[e] * self.dt),
               "state": env.x[e].copy(), "applied_torque": env.applied[e].copy(),
               "base_torque": env.base[e].copy()}
        if self.task == "waypoints":
            out["waypoints_reached"] = int(self.wp_index[e])
        if self.draws[e] is not None:
            out["randomized"] = dict(self.draws[e].values)
        return out

    def close(self) -> None:
        self.stepper.close()
