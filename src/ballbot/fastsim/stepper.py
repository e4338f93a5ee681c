"""The compiled loop one control period at a time: N environments, the caller's torques.

The compiled loop (:mod:`ballbot.fastsim.batch`) runs whole rollouts under its own controller.
Learning environments need the other way round: the caller chooses the torques every period.
:class:`PeriodStepper` holds N environments' states, robots, sensors and pushes in the arrays
the kernel reads (:class:`ballbot.fastsim.layouts.EnvBatch` and the loop's Hardware, LaneMemory
and Disturbances layouts) and advances them together by one control period in compiled code
(``kernel/stepper.py``): RK4 at the plant's step with the torques held, wheel angles integrated
with the plant, the sensor model and computation delay of the compiled loop, fall and
divergence per environment. Environments run in blocks of :data:`~ballbot.fastsim.compiled.
LANES` (the model's arithmetic vectorised across the block, bit for bit what one environment
alone computes), split over threads (the kernel releases the GIL).

Residual mode: the kernel module carries a linear controller's law (the LTI law printed from
its one definition, :func:`ballbot.controllers.lti.lti_law`); an environment in residual mode
adds the caller's torques to that law's command for its measurement and reference.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from ballbot.controllers.lti import lti_law
from ballbot.errors import BallbotInputError
from ballbot.fastsim.batch import _cos_fall, _robot_arrays
from ballbot.fastsim.compiled import (
    LANES,
    STATUS_NAMES,
    check_math_mode,
    check_plant,
    kernel_law,
    law_records,
    load_kernel,
    rk4_substeps_for,
)
from ballbot.fastsim.layouts import Disturbances, EnvBatch, Hardware, lane_memory
from ballbot.fastsim.linear_controller import to_linear_controller
from ballbot.fastsim.sensors import prepare_hardware
from ballbot.models.states import N_X

N_Y = 10
"""Entries of a measurement (the 10 states of :mod:`ballbot.models.states`)."""


class PeriodStepper:
    """N environments of the 3D model stepped together, one control period per :meth:`step`.

    Parameters
    ----------
    plant : Ballbot3D
        The model structure and the default robot.
    controller : linear controller, its design or LinearController
        The base controller of residual mode (its law is compiled into the kernel); its
        sample period is the control period.
    n : int
        Environments.
    step : float
        Largest RK4 step [s] (``ceil(dt / step)`` steps per period).
    max_samples : int
        Measurements an episode may take (its length in periods, plus one): the size of the
        pre-drawn sensor noise.
    max_delay : int
        Largest measurement or computation delay [samples] an episode may have.
    max_pushes : int
        Largest number of pushes an episode may have.
    threads : int
        Worker threads of :meth:`step`.
    math_mode : {"exact", "fast"}
        The plant's ``sin``, ``cos``, ``tanh``: libm (default) or the vectorised functions of
        :mod:`ballbot.fastsim.vecmath` (docs/performance.md, "Math modes").
    """

    def __init__(self, plant: Any, controller: Any, n: int, *, step: float = 1e-3,
                 max_samples: int = 1001, max_delay: int = 4, max_pushes: int = 2,
                 threads: int = 1, math_mode: str = "exact") -> None:
        check_plant(plant)
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise BallbotInputError(f"the number of environments must be an integer >= 1, "
                                    f"got {n!r}")
        self.plant = plant
        self.n = n = int(n)
        self.n_u = n_u = len(plant.inputs)
        self.n_x = n_x = len(plant.state)
        if n_x != N_X:
            raise BallbotInputError(f"the environments need the {N_X}-state 3D model, not "
                                    f"{n_x} states (ball_spin)")
        self.form = to_linear_controller(controller, plant.robot)
        self.dt = float(self.form.dt)
        self.n_sub = rk4_substeps_for(self.dt, step, None)
        self.h = self.dt / self.n_sub
        definition, params = lti_law(self.form)
        self._law = kernel_law(definition)
        self.math_mode = check_math_mode(math_mode)
        self.kernel = load_kernel(plant.options, self._law, math_mode=self.math_mode)
        self.law = law_records(self.kernel, self._law, [params] * n)
        self.max_samples = int(max_samples)
        self.max_delay = int(max_delay)
        n_px = self.kernel.N_PX
        self.env = EnvBatch(
            x=np.zeros((n, n_x)), status=np.zeros(n, np.int64), t=np.zeros(n),
            params=np.tile(plant.parameters, (n, 1)), px=np.zeros((n, n_px)),
            # C order for every n (tile of the transposed matrix is F order for n = 1): the
            # kernel's one compiled signature serves all steppers (compiled_entry)
            wheels=np.ascontiguousarray(np.tile(plant.wheel_speed_matrix.T, (n, 1, 1))),
            limit=np.full((n, n_u), np.inf), cos_fall=np.full(n, -2.0), x0=np.zeros((n, n_x)),
            ref=np.zeros((n, 6)), action=np.zeros((n, n_u)), residual=np.zeros(n, np.int64),
            base=np.zeros((n, n_u)), applied=np.zeros((n, n_u)))
        d = self.max_delay + 1
        # the sensor law's rows, each set by reset (a ring for the longest delay)
        none = prepare_hardware(plant, None, None, 0, None, 1, 1, self.dt)
        self.hw = Hardware(flags=np.zeros((n, 3), np.int64),
                           noise=np.zeros((n, self.max_samples, 6)),
                           sens=law_records(self.kernel, none.sensor_law(d),
                                            [none.sens_params[0]] * n),
                           n_samples=np.zeros(n, np.int64))
        self.mem = lane_memory(n, n_u, N_X, N_Y, self.max_delay)
        k = max(1, int(max_pushes))
        self.dist = Disturbances(n=np.zeros(n, np.int64), start=np.zeros((n, k)),
                                 end=np.zeros((n, k)), force=np.zeros((n, k, 3)),
                                 height=np.zeros((n, k)), torque=np.zeros((n, k, 3)))
        self.threads = max(1, int(threads))
        self._chunks = _chunks(n, self.threads)
        self._scratch = [np.empty(self.kernel.W_ROWS * LANES) for _ in self._chunks]
        self._entry: Any = None
        self._pool = (ThreadPoolExecutor(max_workers=len(self._chunks))
                      if len(self._chunks) > 1 else None)

    # ------------------------------------------------------------------ episodes
    def reset(self, e: int, x0: np.ndarray, *, robot: Any = None, torque_limit: Any = None,
              fall_tilt: float | None = math.radians(30), sensors: Any = None,
              delay_steps: int = 0, seed: Any = None, pushes: Any = None,
              residual: bool = False) -> None:
        """Start environment ``e``'s episode.

        Parameters
        ----------
        e : int
            Environment.
        x0 : ndarray, shape (n_x,)
            Initial state.
        robot : RobotParams, optional
            Its robot (parameters and drive; default the plant's).
        torque_limit : float or ndarray, optional
            Actuator torque limit [N m] (None: none).
        fall_tilt : float or None
            Tilt that ends the episode as a fall [rad].
        sensors : SensorModel, optional
            What the robot measures (None: the true state).
        delay_steps : int
            Computation delay [samples].
        seed : int or numpy Generator
            The sensor noise's seed (:func:`ballbot.fastsim.sensors.prepare_hardware`).
        pushes : sequence of ForceImpulse or TorquePulse, optional
            At most ``max_pushes``, each over whole periods (start and end rounded to the
            period grid, at least one period long).
        residual : bool
            Add the caller's torques to the base controller's command.
        """
        from ballbot.fastsim.batch import _limits

        env = self.env
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (self.n_x,) or not np.all(np.isfinite(x0)):
            raise BallbotInputError(f"x0 must be {self.n_x} finite numbers, got {x0!r}")
        params, wheels, _ = _robot_arrays(self.plant, None if robot is None else [robot], None,
                                          1)
        env.params[e] = params[0]
        env.wheels[e] = wheels[0]
        env.limit[e] = _limits(torque_limit, 1, self.n_u)[0]
        env.cos_fall[e] = _cos_fall(fall_tilt)
        env.x0[e] = x0
        env.residual[e] = bool(residual)
        model_delay = 0 if sensors is None else sensors.delay_steps
        if max(int(delay_steps), model_delay) > self.max_delay:
            raise BallbotInputError(f"delays must be <= {self.max_delay} samples (max_delay), "
                                    f"got {max(int(delay_steps), model_delay)}")
        hw = prepare_hardware(self.plant, None if robot is None else [robot], sensors,
                              delay_steps, seed, 1, self.max_samples, self.dt, x0=x0[None])
        hw.write_run(self.hw, e)
        self._set_pushes(e, () if pushes is None else tuple(pushes))
        self.kernel.env_reset(e, env, self.law, self.hw, self.mem)

    # ------------------------------------------------------------------ stepping
    def _set_pushes(self, e: int, pushes: tuple[Any, ...]) -> None:
        from ballbot.fastsim.batch import _disturbance_arrays

        d = self.dist
        if len(pushes) > d.start.shape[1]:
            raise BallbotInputError(f"at most {d.start.shape[1]} pushes per episode "
                                    f"(max_pushes), got {len(pushes)}")
        d.n[e] = len(pushes)
        if not pushes:
            return
        arr = _disturbance_arrays([pushes])
        dt = self.dt
        for k in range(len(pushes)):
            start = round(float(arr.start[0, k]) / dt) * dt
            end = max(start + dt, round(float(arr.end[0, k]) / dt) * dt)
            d.start[e, k] = start  # on the grid: the kernel tests each period's midpoint
            d.end[e, k] = end
            d.force[e, k] = arr.force[0, k]
            d.height[e, k] = arr.height[0, k]
            d.torque[e, k] = arr.torque[0, k]

    def step(self) -> None:
        """Advance every ``ok`` environment by one period with the torques in ``env.action``
        (and ``env.ref`` the base controller's reference)."""
        if self._pool is None:
            self._run(0)
            return
        for _ in self._pool.map(self._run, range(len(self._chunks))):
            pass

    def _run(self, k: int) -> None:
        e0, e1 = self._chunks[k]
        args = (e0, e1, self.n_sub, self.h, self.dt, self.env, self.law, self.hw, self.mem,
                self.dist, self._scratch[k])
        if self._entry is not None:
            self._entry(*args)
            return
        fn = self.kernel.env_step_range
        fn(*args)
        self._entry = compiled_entry(fn)

    @property
    def measurement(self) -> np.ndarray:
        """What each environment's controller receives now, shape (n, 10) (a view)."""
        return self.mem.meas

    @property
    def wheel_speeds(self) -> np.ndarray:
        """True wheel speeds at each environment's last sample [rad/s], shape (n, n_u)."""
        return self.mem.true_speeds

    def status_name(self, e: int) -> str:
        """Environment e's status (``ok``, ``fell``, ``diverged``, ``failed``)."""
        return STATUS_NAMES[int(self.env.status[e])]

    def close(self) -> None:
        """Stop the worker threads."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None


def compiled_entry(dispatcher: Any) -> Any:
    """The compiled function a numba dispatcher has (one signature), or None.

    A call through the dispatcher types every argument in Python first: for the stepper's
    named tuples of ~70 arrays that took ~100 us a call, five times the period's arithmetic of
    one environment (measured); the compiled overload's own entry point unboxes them in ~15 us.
    The arguments keep their types from call to call (the same arrays), so the one overload is
    the one the dispatcher would pick. ``overloads`` and ``entry_point`` are numba's
    attributes, not its documented API: without them the dispatcher is used.
    """
    try:
        (cres,) = dispatcher.overloads.values()
        return cres.entry_point
    except (AttributeError, ValueError):
        return None


def _chunks(n: int, threads: int) -> list[tuple[int, int]]:
    """Contiguous shares of n environments for the threads, split at whole blocks."""
    blocks = -(-n // LANES)
    k = max(1, min(threads, blocks))
    out = []
    for i in range(k):
        b0 = i * blocks // k
        b1 = (i + 1) * blocks // k
        out.append((b0 * LANES, min(n, b1 * LANES)))
    return out


__all__ = ["N_Y", "PeriodStepper", "compiled_entry"]
