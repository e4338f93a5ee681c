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

import ballbot.envs.compiled as compiled
from ballbot.envs.rewards import TASK_CODES, WAYPOINTS, RewardWeights
from ballbot.envs.spaces import TASKS, action_array, non_finite_error, observation_names
from ballbot.errors import BallbotInputError
from ballbot.fastsim.compiled import STATUS_NAMES
from ballbot.fastsim.stepper import compiled_entry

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
                 weights: RewardWeights | None = None, threads: int = 1,
                 math_mode: str = "exact") -> None:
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
        self._w = self.weights.as_array()
        self._task = TASK_CODES[task]
        n_push = 0 if self.randomizer is None else len(self.randomizer.spec.base.disturbances)
        self.stepper = PeriodStepper(self.plant, self.controller, self.n, step=step,
                                     max_samples=self.max_steps + 1, max_pushes=max(1, n_push),
                                     threads=threads, math_mode=math_mode)
        n = self.n
        # per-environment data of the compiled bookkeeping (envs/compiled.py), allocated once
        self.ep = compiled.Episodes(
            x0=np.zeros((n, 10)), command=np.zeros((n, 3)),
            waypoints=np.zeros((n, max(1, self.n_waypoints), 2)),
            wp_index=np.zeros(n, np.int64), n_waypoints=np.full(n, max(1, self.n_waypoints)),
            steps=np.zeros(n, np.int64), fall=np.full(n, self.fall_tilt),
            scale=np.full((n, n_u), self.torque_limit), d_before=np.zeros(n),
            saved=np.zeros(n, np.int64))
        n_obs = len(observation_names(task, self.privileged))
        self.out = compiled.Outputs(obs=np.zeros((n, n_obs)), reward=np.zeros(n),
                                    terminated=np.zeros(n, bool), truncated=np.zeros(n, bool),
                                    success=np.zeros(n, bool))
        self._all = np.ones(n, bool)
        self._before = _Compiled(compiled.before_period)
        self._after = _Compiled(compiled.after_period)
        self.draws: list[Any] = [None] * n

    # the episode arrays by their former names (read by tests, examples and the envs)
    steps = property(lambda self: self.ep.steps)
    x0 = property(lambda self: self.ep.x0)
    command = property(lambda self: self.ep.command)
    waypoints = property(lambda self: self.ep.waypoints)
    wp_index = property(lambda self: self.ep.wp_index)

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
        self.ep.x0[e] = x0
        self.ep.steps[e] = 0
        self.ep.scale[e] = limit
        if self.task == "velocity":
            speed = ep.uniform(0.0, self.max_speed)
            heading = ep.uniform(-math.pi, math.pi)
            self.ep.command[e] = (speed * math.cos(heading), speed * math.sin(heading),
                                  ep.uniform(-self.max_yaw_rate, self.max_yaw_rate))
        elif self.task == "waypoints":
            p = np.zeros(2)
            for k in range(self.n_waypoints):
                d = ep.uniform(0.3, 1.0)
                a = ep.uniform(-math.pi, math.pi)
                p = p + d * np.array([math.cos(a), math.sin(a)])
                self.ep.waypoints[e, k] = p
            self.ep.wp_index[e] = 0
        self.stepper.reset(e, x0, robot=robot, torque_limit=limit, fall_tilt=self.fall_tilt,
                           sensors=sensors, delay_steps=delay, seed=noise_seed, pushes=pushes,
                           residual=self.residual)
        compiled.set_reference(e, self._task, self.dt, self.ep, self.stepper.env.ref)

    def observations(self, idx: Any = slice(None)) -> np.ndarray:
        """The observations of environments ``idx`` (docs/environments.md), a new array."""
        rows = np.arange(self.n)[idx]
        one = rows.ndim == 0
        rows = np.atleast_1d(rows)
        out = np.empty((rows.shape[0], self.out.obs.shape[1]))
        st = self.stepper
        compiled.observe_rows(rows, self._task, self.privileged, st.measurement, st.env.x,
                              self.ep, out)
        return out[0] if one else out

    # ------------------------------------------------------------------ stepping
    def step(self, actions: Any, active: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """One period of every environment (``active``: those that step; the others keep
        their state and get reward 0).

        Returns
        -------
        obs, reward, terminated, truncated, success : ndarray
            Per environment, views of arrays the next step overwrites (copy what you keep);
            ``success``: the episode ended without a fall (truncated, or all waypoints
            reached).
        """
        a = action_array(actions, self.n, self.n_u)
        st = self.stepper
        env = st.env
        act = self._all if active is None else np.ascontiguousarray(active, dtype=bool)
        bad = self._before(a, self.bound, act, self._task, env.x, env.status, env.action,
                           self.ep)
        if bad >= 0:
            raise non_finite_error(a, bad)
        if self.motor is not None:
            env.action[:] = self.motor.torque_from_voltage(env.action, st.wheel_speeds)
        st.step()
        out = self.out
        self._after(act, self._task, self.privileged, self.dt, self.max_steps,
                    self.waypoint_radius, self._w, st.measurement, env.x, env.status,
                    env.applied, env.ref, self.ep, out)
        return out.obs, out.reward, out.terminated, out.truncated, out.success

    def info(self, e: int) -> dict[str, Any]:
        """Environment e's diagnostics: status, time, true state, applied torques."""
        env = self.stepper.env
        out = {"status": STATUS_NAMES[env.status[e]], "t": int(self.ep.steps[e]) * self.dt,
               "state": env.x[e].copy(), "applied_torque": env.applied[e].copy(),
               "base_torque": env.base[e].copy()}
        if self._task == WAYPOINTS:
            out["waypoints_reached"] = int(self.ep.wp_index[e])
        if self.draws[e] is not None:
            out["randomized"] = dict(self.draws[e].values)
        return out

    def close(self) -> None:
        self.stepper.close()


class _Compiled:
    """A numba function called through its compiled entry point after its first call (as the
    stepper calls its kernel: :func:`ballbot.fastsim.stepper.compiled_entry`): the
    dispatcher's typing of ~30 arguments would cost more than the bookkeeping itself. One
    instance per EnvCore, whose arrays keep their types from call to call."""

    def __init__(self, fn: Any) -> None:
        self.fn = fn
        self.call: Any = None

    def __call__(self, *args: Any) -> Any:
        if self.call is not None:
            return self.call(*args)
        result = self.fn(*args)
        self.call = compiled_entry(self.fn) or self.fn
        return result
