"""Raw sensors and an estimator in the compiled loop: what is prepared in Python, and read back.

The kernel (``kernel/raw.py``) runs, at every IMU sample of the shared time grid
(:func:`ballbot.simulation.grid.time_grid` with ``imu_samples = m``), the raw reading law and
the estimator law, both printed from their one definitions (:func:`ballbot.imu.
reading_definition`, :func:`ballbot.estimators.estimator_definition`), in the order of the
reference loop's module docstring (:mod:`ballbot.simulation.loop`). Here, per run, the
reference's own :class:`ballbot.simulation.rawpath.RawPath` is built (the same checks, the
same estimator and reading parameter records), and the IMU's noise is drawn beforehand from
the run's Generator: the reference makes one call ``rng.standard_normal(12)`` per stochastic
sample and nothing else draws, so the ``K`` samples of a full run are
``rng.standard_normal((K, 12))`` row by row. A Generator passed in is left where the reference
leaves it (its draws for the samples the run really took).

The results are read back as the reference records them: per row the raw reading, the
estimate's error and the estimator's signals (``RawPath.row_signals``), and every IMU sample
(``SimResult.imu_samples``, ``RawPath.samples``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError
from ballbot.imu import N_DRAWS, reading_definition
from ballbot.models.states import N_X, STATE
from ballbot.sensors import make_rng
from ballbot.simulation.rawpath import (
    ESTIMATE_ERROR_SUFFIX,
    ESTIMATOR_PREFIX,
    RawPath,
    build_raw_path,
)


@dataclass
class RawTables:
    """The raw path of N runs: the kernel's tables and what reads its results.

    Attributes
    ----------
    paths : list of RawPath
        Each run's (the reference's, built by :func:`ballbot.simulation.rawpath.build_raw_path`).
    m : list of int
        IMU samples per controller period of each run.
    noise : ndarray, shape (N, K, 12)
        The draws of every IMU sample ((N, 1, 12) zeros when no IMU is stochastic).
    n_imu : ndarray of int, shape (N,)
        Written by the kernel: the IMU samples each run took.
    """

    paths: list[RawPath]
    m: list[int]
    noise: np.ndarray
    n_imu: np.ndarray
    _restore: list[tuple[int, np.random.Generator, dict[str, Any]]] = field(
        default_factory=list, repr=False)

    @property
    def n_reading(self) -> int:
        """Entries of the raw reading (6 + n_u)."""
        return len(self.paths[0].names)

    @property
    def n_est_signals(self) -> int:
        """Entries of the estimator's signal record."""
        return sum(f.size for f in self.paths[0].estimator.definition.signals.fields)

    @property
    def n_row(self) -> int:
        """Columns of a recorded row (``Record.raw``): reading, estimate, estimator signals."""
        return self.n_reading + N_X + self.n_est_signals

    @property
    def n_sample(self) -> int:
        """Columns of a recorded IMU sample (``Record.imu``): t, reading, held torques, truth."""
        return 1 + self.n_reading + self.paths[0].n_wheels + N_X

    def laws(self) -> Any:
        """The kernel's raw block (:func:`ballbot.fastsim.compiled.raw_laws`) of the batch's one
        estimator law."""
        from ballbot.fastsim.compiled import raw_laws

        blocks = [raw_laws(p.estimator.definition, reading_definition(p.n_wheels))
                  for p in self.paths]
        first = blocks[0]
        for b in blocks[1:]:
            if b.digest != first.digest or b.estimator.shapes() != first.estimator.shapes():
                raise BallbotInputError("all runs of a batch must have one estimator kind (one "
                                        "kernel variant per batch)")
        return first

    def kernel_tables(self, kernel: Any, laws: Any, rows: Sequence[int]) -> Any:
        """The kernel's ``raw`` (a :class:`ballbot.fastsim.layouts.Raw`); ``rows[q]`` is the run
        of law row q (a lane of a task)."""
        from ballbot.fastsim.compiled import law_records
        from ballbot.fastsim.layouts import Raw

        est = law_records(kernel, laws.estimator, [self.paths[r].estimator.params for r in rows])
        imu = law_records(kernel, laws.reading,
                          [self.paths[r].sensors.law_params(self.paths[r].n_wheels)
                           for r in rows])
        return Raw(est, imu, self.noise, self.n_imu)

    def finish(self) -> None:
        """Leave each Generator given as a seed where the reference leaves it."""
        for i, rng, state in self._restore:
            rng.bit_generator.state = state
            rng.standard_normal((int(self.n_imu[i]), N_DRAWS))

    def signals(self, i: int, rows: np.ndarray,
                states: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, str]]:
        """Run i's raw signals as the reference records them (``RawPath.row_signals``).

        Parameters
        ----------
        rows : ndarray, shape (n_rows, n_row)
            Its recorded rows (``Record.raw``).
        states : ndarray, shape (n_rows, 10)
            Its recorded true states.
        """
        path = self.paths[i]
        n_r = self.n_reading
        out = {name: rows[:, c].copy() for c, name in enumerate(path.names)}
        units = dict(zip(path.names, path.units, strict=True))
        est = rows[:, n_r:n_r + N_X]
        for c, sig in enumerate(STATE):
            name = sig.name + ESTIMATE_ERROR_SUFFIX
            out[name] = est[:, c] - states[:, c]
            units[name] = sig.unit
        for c, (key, unit) in enumerate(path.estimator.signal_units().items()):
            out[ESTIMATOR_PREFIX + key] = rows[:, n_r + N_X + c].copy()
            units[ESTIMATOR_PREFIX + key] = unit
        return out, units

    def estimates(self, rows: np.ndarray) -> np.ndarray:
        """The estimate columns of recorded rows."""
        return rows[:, self.n_reading:self.n_reading + N_X]

    def samples(self, i: int, rows: np.ndarray) -> dict[str, np.ndarray]:
        """Run i's IMU samples (``SimResult.imu_samples``, as ``RawPath.samples``)."""
        path = self.paths[i]
        k = int(self.n_imu[i])
        rows = rows[:k]
        n_r, n = self.n_reading, path.n_wheels
        out = {"t": rows[:, 0].copy()}
        out |= {name: rows[:, 1 + c].copy() for c, name in enumerate(path.names)}
        out |= {f"tau_{w + 1}": rows[:, 1 + n_r + w].copy() for w in range(n)}
        out |= {sig.name: rows[:, 1 + n_r + n + c].copy() for c, sig in enumerate(STATE)}
        return out

    def settings(self, i: int) -> dict[str, Any]:
        """Run i's entries of the reference's settings (``RawPath.describe``)."""
        return self.paths[i].describe()


def prepare_raw(plant: Any, robots: Sequence[Any] | None, imus: list[Any],
                estimators: list[Any], x0: np.ndarray, seeds: list[Any], samples: list[int],
                dt: float) -> RawTables | None:
    """The raw path of N runs, or None when no run has one.

    Parameters
    ----------
    plant : Ballbot3D
    robots : sequence of RobotParams, optional
        Per-run robots (the estimator's drive, ball radius and gravity); default the plant's.
    imus, estimators : list of N (ImuModel or None), (EstimatorSpec, LawEstimator or None)
    x0 : ndarray, shape (N, 10)
    seeds : list of N seeds
    samples : list of N int
        IMU samples of each run's full grid (``sum(ssample)``).
    dt : float
        The controller's sample period [s].
    """
    n = len(imus)
    if all(m is None for m in imus) and all(e is None for e in estimators):
        return None
    for m, e in zip(imus, estimators, strict=True):
        if (m is None) != (e is None):
            raise BallbotInputError("imu (the raw sensors) and estimator (what turns them into "
                                    "the state) are given together")
    if any(m is None for m in imus):
        raise BallbotInputError("a batch runs raw sensors and an estimator in every run or in "
                                "none (one kernel variant per batch)")
    robots = list(robots) if robots is not None else [plant.robot] * n
    paths, ms, stochastic, rngs = [], [], [], []
    for i in range(n):
        view = SimpleNamespace(robot=robots[i], name=plant.name, state=plant.state,
                               inputs=plant.inputs)
        rng = make_rng(seeds[i])
        path = build_raw_path(view, dt, imus[i], estimators[i], np.asarray(x0[i], float), rng)
        paths.append(path)
        ms.append(path.samples_per_period)
        stochastic.append(path.model.is_stochastic)
        rngs.append(rng)
    k_max = max(samples) if any(stochastic) else 1
    noise = np.zeros((n, k_max, N_DRAWS))
    tables = RawTables(paths, ms, noise, np.zeros(n, np.int64))
    for i in range(n):
        if not stochastic[i]:
            continue
        if isinstance(seeds[i], np.random.Generator):
            tables._restore.append((i, rngs[i], rngs[i].bit_generator.state))
        noise[i, :samples[i]] = rngs[i].standard_normal((samples[i], N_DRAWS))
    return tables


__all__ = ["RawTables", "prepare_raw"]
