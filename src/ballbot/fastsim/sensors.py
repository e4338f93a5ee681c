"""Sensor models and computation delay in the compiled loop: what is prepared in Python.

The compiled loop (``kernel/hardware.py``) has the real-robot effects of
:func:`ballbot.simulation.simulate` except the actuator models:

* the wheel angles, integrated with the plant (the ODE state augmented by one state per
  wheel, ``d(angle_i)/dt = psi_dot_i``, zero at t = 0; with RK45 they are part of the
  error-controlled state, as in the reference, so that the step sequence is the same);
* the sensor model of :class:`ballbot.sensors.SensorSuite` (IMU noise and bias, encoder
  quantisation, wheel speeds by backward difference or exact, ball velocity through pinv(W),
  odometry by the midpoint rule, measurement delay), with either kinematics: its law
  (:func:`ballbot.sensors.sensing_definition`), printed into the kernel, on the parameter
  record the reference builds (:meth:`~ballbot.sensors.SensorSuite.law_params`);
* the computation delay (``delay_steps``: the command of sample k applied from sample
  k + d on, zeros before).

The IMU noise is drawn here, before the run, from the run's own
:class:`numpy.random.Generator` (:func:`ballbot.sensors.make_rng` of its seed) in the order
in which the reference draws it (:func:`ballbot.sensors.noise_draws`): per sample
``standard_normal(3)`` for the angles then for the rates, each only where its standard deviation
is positive, so one ``standard_normal((S, k))`` gives the same numbers; the kernel hands the
sample's row to the law. A Generator passed in is left in the state the reference leaves it in
(its draws for the samples the run really took).
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError
from ballbot.models.states import STATE
from ballbot.sensors import (
    MEASUREMENT_SUFFIX,
    N_DRAWS,
    SensorModel,
    SensorSuite,
    make_rng,
)

# Columns of the kernel's per-run flags (H_* of kernel/hardware.py).
_H_AUG, _H_SENS, _H_CDELAY = range(3)
_N_INT = 3


def _per_run(value: Any, n: int, what: str) -> list[Any]:
    """A per-run sequence of length n, or one value repeated."""
    if isinstance(value, (list, tuple)):
        if len(value) != n:
            raise BallbotInputError(f"{what} must be one value or {n} values (one per run), got "
                                    f"{len(value)}")
        return list(value)
    return [value] * n


def _delay(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise BallbotInputError(f"{what} must be an integer >= 0, got {value!r}")
    return int(value)


def _seed_setting(seed: Any) -> Any:
    """The ``seed`` entry of the reference's settings."""
    if seed is None:
        return None
    return int(seed) if isinstance(seed, numbers.Integral) else "numpy Generator"


@dataclass
class Hardware:
    """The per-run tables of the kernel and what is needed to read its results.

    Attributes
    ----------
    on : bool
        Some run has sensors or a computation delay (the kernel then does that work).
    h_int, h_noise : ndarray
        The kernel's flags (N, 3) and standard normal draws (N, S, 6).
    sens_params : list
        Each run's parameter record of the sensor law (a placeholder for a run without a
        sensor model), for a delay ring of ``ring_rows``.
    ring_rows : int
        The longest measurement delay of the runs, + 1.
    aug : ndarray of bool, shape (N,)
        Runs with wheel angles and the extra signals (a sensor model or a delay), as the
        reference's ``_Hardware``.
    sensors : list of SensorModel or None
    delay_steps : list of int
    seeds : list
        The seeds as given (for the settings).
    n_u : int
        Wheels.
    """

    on: bool
    h_int: np.ndarray
    h_noise: np.ndarray
    sens_params: list[Any]
    ring_rows: int
    aug: np.ndarray
    sensors: list[SensorModel | None]
    delay_steps: list[int]
    seeds: list[Any]
    n_u: int
    _restore: list[tuple[int, np.random.Generator, dict[str, Any], int]] = field(
        default_factory=list, repr=False)

    @property
    def n_signals(self) -> int:
        """Columns of the recorded signal rows: measurement, 4 per wheel, limit flag."""
        return len(STATE) + 4 * self.n_u + 1

    def sensor_law(self, ring_rows: int | None = None) -> Any:
        """The kernel's sensor law (:func:`ballbot.fastsim.compiled.sensor_law`) of these runs'
        wheels and delay ring (or a ring of ``ring_rows``)."""
        from ballbot.fastsim.compiled import sensor_law

        return sensor_law(self.n_u, self.ring_rows if ring_rows is None else ring_rows)

    def kernel_tables(self, n_samples: np.ndarray, kernel: Any,
                      rows: Sequence[int]) -> Any:
        """The kernel's ``hw`` (a :class:`ballbot.fastsim.layouts.Hardware`), or None when no run
        has sensors or a delay (the kernel variant without that code).

        Parameters
        ----------
        n_samples : ndarray of int, shape (N,)
            Written by the kernel: the controller samples each run took.
        kernel : module
            The kernel module the records are for.
        rows : sequence of int
            ``rows[q]`` is the run of law row q (a lane of a task), as the controller's.
        """
        from ballbot.fastsim.compiled import law_records
        from ballbot.fastsim.layouts import Hardware as HardwareTables

        if not self.on:
            return None
        sens = law_records(kernel, self.sensor_law(), [self.sens_params[r] for r in rows])
        return HardwareTables(self.h_int, self.h_noise, sens, n_samples)

    def write_run(self, tables: Any, e: int) -> None:
        """Put this preparation's one run into row ``e`` of kernel tables of another size (the
        environments' stepper: one row per environment, a delay ring at least as long)."""
        tables.flags[e] = self.h_int[0]
        tables.noise[e] = self.h_noise[0] if self.h_noise.shape[1:] == tables.noise.shape[1:] \
            else 0.0
        params = self.sens_params[0]
        for f in self.sensor_law().params.fields:
            getattr(tables.sens.params, f.name)[e] = getattr(params, f.name)

    def finish(self, n_samples: np.ndarray) -> None:
        """Leave each Generator given as a seed where the reference leaves it.

        Parameters
        ----------
        n_samples : ndarray of int, shape (N,)
            Controller samples each run took (the kernel's ``o_nsamp``).
        """
        for i, rng, state, k in self._restore:
            rng.bit_generator.state = state
            rng.standard_normal(int(n_samples[i]) * k)

    def signals(self, i: int, rows: np.ndarray) -> tuple[dict[str, np.ndarray],
                                                          dict[str, str]]:
        """Run i's signals as the reference records them, from its recorded rows.

        Parameters
        ----------
        i : int
            Run.
        rows : ndarray, shape (n_rows, n_signals)
            Its recorded rows of the hardware signals (``Record.hw``).
        """
        if not self.aug[i]:
            return {}, {}
        n_y, n_u = len(STATE), self.n_u
        # (name, unit, column) in the reference's order (simulate's _Hardware.record)
        cols = [(s.name + MEASUREMENT_SUFFIX, s.unit, c) for c, s in enumerate(STATE)]
        for w in range(n_u):
            cols += [(f"wheel_angle_{w + 1}", "rad", n_y + w),
                     (f"wheel_speed_{w + 1}", "rad/s", n_y + n_u + w)]
        if self.sensors[i] is not None:
            for w in range(n_u):
                cols += [(f"wheel_speed_meas_{w + 1}", "rad/s", n_y + 2 * n_u + w),
                         (f"encoder_angle_{w + 1}", "rad", n_y + 3 * n_u + w)]
        cols.append(("actuator_limited", "1", n_y + 4 * n_u))
        return ({name: rows[:, c].copy() for name, _, c in cols},
                {name: unit for name, unit, _ in cols})

    def settings(self, i: int) -> dict[str, Any]:
        """Run i's entries of the reference's settings (none for a run without them)."""
        if not self.aug[i]:
            return {}
        model = self.sensors[i]
        return {"sensors": None if model is None else model.describe(), "actuators": None,
                "delay_steps": self.delay_steps[i], "seed": _seed_setting(self.seeds[i])}


def prepare_hardware(plant: Any, robots: Sequence[Any] | None, sensors: Any, delay_steps: Any,
                     seed: Any, n: int, n_samples: int, dt: float,
                     raw: Sequence[bool] | None = None, x0: Any = None) -> Hardware:
    """The kernel's tables for N runs.

    Parameters
    ----------
    plant : Ballbot3D
    robots : sequence of RobotParams, optional
        Per-run robots (their drive and ball radius); default the plant's.
    sensors : SensorModel, None, or a sequence of N of them
    delay_steps : int or sequence of N ints
        Computation delay [samples].
    seed : int, numpy Generator, None, or a sequence of N of them
        Seed of each run's sensor noise (one value: each run seeded with it, as N calls of the
        reference with that seed; a Generator can only serve one run).
    n : int
        Runs.
    n_samples : int
        Controller samples of a full run.
    dt : float
        Sample period [s].
    raw : sequence of N bool, optional
        Runs with raw sensors and an estimator (:mod:`ballbot.fastsim.rawpath`): they have
        wheel angles and the hardware's signals too; no sensor model with them.
    x0 : ndarray, shape (N, 10), optional
        Initial states (the odometry starts at their positions; default zeros).
    """
    models = _per_run(sensors, n, "sensors")
    raw = [False] * n if raw is None else list(raw)
    if any(r and m is not None for r, m in zip(raw, models, strict=True)):
        raise BallbotInputError("give either sensors (filtered angles and odometry) or imu with "
                                "estimator (raw sensors), not both")
    for m in models:
        if m is not None and not isinstance(m, SensorModel):
            raise BallbotInputError(f"sensors must be a SensorModel or None, got {m!r}")
    delays = [_delay(d, "delay_steps") for d in _per_run(delay_steps, n, "delay_steps")]
    seeds = _per_run(seed, n, "seed")
    gens = [s for s in seeds if isinstance(s, np.random.Generator)]
    if len({id(g) for g in gens}) < len(gens):
        raise BallbotInputError("a numpy Generator can seed only one run: its draws would "
                                "depend on how long the runs before it last; give one seed "
                                "per run")
    n_u = len(plant.inputs)
    robots = list(robots) if robots is not None else [plant.robot] * n
    aug = np.array([m is not None or d > 0 or w for m, d, w in zip(models, delays, raw,
                                                                   strict=True)], dtype=bool)
    h_int = np.zeros((n, _N_INT), dtype=np.int64)
    noisy = any(m is not None and (m.imu_angle_noise > 0.0 or m.imu_rate_noise > 0.0)
                for m in models)
    h_noise = np.zeros((n, n_samples if noisy else 1, N_DRAWS))
    ring_rows = 1 + max((m.delay_steps for m in models if m is not None), default=0)
    hw = Hardware(on=bool(aug.any()), h_int=h_int, h_noise=h_noise, sens_params=[],
                  ring_rows=ring_rows, aug=aug, sensors=models, delay_steps=delays, seeds=seeds,
                  n_u=n_u)
    h_int[:, _H_AUG] = aug
    h_int[:, _H_CDELAY] = delays
    x0 = np.zeros((n, 2)) if x0 is None else np.asarray(x0, dtype=float).reshape(n, -1)
    suites: dict[tuple[int, SensorModel], SensorSuite] = {}
    for i, model in enumerate(models):
        # one suite per robot and model (it validates and gives the reference's parameters)
        key = (id(robots[i]), SensorModel() if model is None else model)
        suite = suites.get(key)
        if suite is None:
            view = SimpleNamespace(robot=robots[i], name=plant.name, state=plant.state)
            suite = suites[key] = SensorSuite(key[1], view, dt, make_rng(0))
        if model is None:  # never read: the kernel hands such a run the true state
            hw.sens_params.append(suite.law_params(ring_rows=ring_rows))
            continue
        h_int[i, _H_SENS] = 1
        hw.sens_params.append(suite.law_params(x0[i], ring_rows))
        _draw_noise(hw, i, model, make_rng(seeds[i]), n_samples)
    return hw

def _draw_noise(hw: Hardware, i: int, model: SensorModel, rng: np.random.Generator,
                n_samples: int) -> None:
    """Run i's IMU noise for every sample, in the reference's order of draws."""
    scales = [s for s in (model.imu_angle_noise, model.imu_rate_noise) if s > 0.0]
    if not scales:
        return
    if isinstance(hw.seeds[i], np.random.Generator):
        hw._restore.append((i, rng, rng.bit_generator.state, 3 * len(scales)))
    z = rng.standard_normal((n_samples, 3 * len(scales)))
    col = 0
    for c, s in ((0, model.imu_angle_noise), (3, model.imu_rate_noise)):
        if s > 0.0:
            hw.h_noise[i, :, c:c + 3] = z[:, col:col + 3]
            col += 3


__all__ = ["Hardware", "prepare_hardware"]
