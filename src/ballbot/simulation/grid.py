"""The time grid and the run statuses: what the reference loop and the compiled loop share.

Both loops (:func:`ballbot.simulation.simulate` and :mod:`ballbot.fastsim`) sample the controller
and integrate the plant on the grid built here, so that they agree to rounding:

* control intervals ``[t_k, t_{k+1}]`` with ``t_k = k * dt`` (a product per interval, so the grid
  does not drift); the last one ends at ``t_final`` and may be shorter;
  ``n = max(1, ceil(t_final / dt - 1e-9))`` of them (:func:`interval_count`);
* each interval cut at the disturbances' start and end times strictly inside it (breakpoints
  within ``1e-12 max(1, |b|)`` of a cut are merged with it: :func:`split`), so that a pulse acts
  on exactly its own time;
* with raw sensors sampled ``m`` times per interval (``imu_samples``, :mod:`ballbot.imu`), each
  interval first cut at the IMU's sample instants ``t_k + j * (dt / m)``, ``j = 1 .. m - 1``
  (those more than the merge tolerance before the interval's end), then each piece at the
  disturbances; a segment that starts at an IMU sample is flagged (``ssample``). With
  ``m = 1`` the grid is the one without raw sensors;
* a segment of length ``s`` integrated with ``max(1, ceil(rk4_substeps * s / dt - 1e-9))`` RK4
  steps (:func:`rk4_steps`; the error-controlled integrators choose their own).

The ``1e-9`` slack keeps a count that is a whole number up to rounding (``0.3 / 0.1``) from
gaining one more interval or step.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

STATUSES: tuple[str, ...] = ("ok", "fell", "diverged", "failed")
"""How a run ended, in the order of the compiled loop's status codes (0, 1, 2, 3):

``"ok"``: reached ``t_final``; ``"fell"``: the tilt exceeded the fall limit; ``"diverged"``: the
state (or its derivative) became non-finite; ``"failed"``: the integrator gave up or the
controller returned non-finite torques.
"""

MERGE_REL = 1e-12
"""Breakpoints closer than this to a cut (relative to ``max(1, |t|)``) are merged with it."""

COUNT_SLACK = 1e-9
"""Subtracted before rounding a count up (intervals, RK4 steps), see the module docstring."""


def ceil_count(x: float) -> int:
    """``max(1, ceil(x - COUNT_SLACK))``: a number of intervals or steps for a ratio ``x``."""
    return max(1, math.ceil(x - COUNT_SLACK))


def interval_count(t_final: float, dt: float) -> int:
    """Number of control intervals of a run of ``t_final`` seconds sampled every ``dt``."""
    return ceil_count(t_final / dt)


def split(t0: float, t1: float, breakpoints: Sequence[float]) -> list[tuple[float, float]]:
    """``[t0, t1]`` cut at the breakpoints strictly inside it (near-coincident ones merged).

    Parameters
    ----------
    t0, t1 : float
        The interval [s].
    breakpoints : sequence of float
        Sorted times [s] (:func:`ballbot.simulation.disturbances.breakpoints`).
    """
    cuts = [t0]
    for b in breakpoints:
        tol = MERGE_REL * max(1.0, abs(b))
        if t0 + tol < b < t1 - tol and b - cuts[-1] > tol:
            cuts.append(b)
    cuts.append(t1)
    return list(zip(cuts[:-1], cuts[1:], strict=True))


def rk4_steps(rk4_substeps: int, length: np.ndarray | float, dt: float) -> np.ndarray:
    """RK4 steps of segments of ``length`` [s]: ``max(1, ceil(rk4_substeps * length / dt - 1e-9))``.

    Elementwise over an array (the same IEEE operations as the scalar formula).
    """
    n = np.ceil(rk4_substeps * np.asarray(length, dtype=np.float64) / dt - COUNT_SLACK)
    return np.maximum(1, n).astype(np.int64)


@dataclass(frozen=True, eq=False)
class TimeGrid:
    """The control intervals of a run and their integration segments.

    Attributes
    ----------
    it0, it1 : ndarray, shape (n,)
        Interval bounds [s]; ``it0[k] = k * dt``, ``it1[k] = it0[k + 1]``, the last is
        ``t_final``.
    iseg0, iseg1 : ndarray of int, shape (n,)
        Interval ``k``'s segments are ``iseg0[k]:iseg1[k]``.
    st0, st1 : ndarray, shape (m,)
        Segment bounds [s].
    sn : ndarray of int, shape (m,)
        RK4 steps of each segment (:func:`rk4_steps`).
    ssample : ndarray of bool, shape (m,)
        Whether the raw sensors sample at the segment's start (every interval's first segment,
        and with ``imu_samples > 1`` the IMU's instants inside it).
    imu_dt : float
        The IMU's sample period ``dt / imu_samples`` [s].
    """

    it0: np.ndarray
    it1: np.ndarray
    iseg0: np.ndarray
    iseg1: np.ndarray
    st0: np.ndarray
    st1: np.ndarray
    sn: np.ndarray
    ssample: np.ndarray | None = None
    imu_dt: float = 0.0

    @property
    def n_intervals(self) -> int:
        """Number of control intervals."""
        return int(self.it0.shape[0])

    def segments(self, k: int) -> Iterator[tuple[float, float, int]]:
        """``(s0, s1, rk4_steps)`` of interval ``k``'s segments, in order."""
        for g in range(int(self.iseg0[k]), int(self.iseg1[k])):
            yield float(self.st0[g]), float(self.st1[g]), int(self.sn[g])

    def sampled_segments(self, k: int) -> Iterator[tuple[float, float, int, bool]]:
        """``(s0, s1, rk4_steps, imu_sample_at_s0)`` of interval ``k``'s segments, in order."""
        first = int(self.iseg0[k])
        for g in range(first, int(self.iseg1[k])):
            sample = g == first or (self.ssample is not None and bool(self.ssample[g]))
            yield float(self.st0[g]), float(self.st1[g]), int(self.sn[g]), sample


def imu_cuts(t0: float, t1: float, imu_dt: float, imu_samples: int) -> list[float]:
    """The IMU's sample instants ``t0 + j * imu_dt`` inside ``(t0, t1)``, ``0 < j < m``, that lie
    more than the merge tolerance before ``t1`` (:data:`MERGE_REL`)."""
    out = []
    for j in range(1, int(imu_samples)):
        tau = t0 + j * imu_dt
        if tau < t1 - MERGE_REL * max(1.0, abs(tau)):
            out.append(tau)
    return out


def time_grid(dt: float, t_final: float, breakpoints: Sequence[float],
              rk4_substeps: int = 1, imu_samples: int = 1) -> TimeGrid:
    """The grid of a run (module docstring).

    Parameters
    ----------
    dt : float
        Sample period [s].
    t_final : float
        End time [s].
    breakpoints : sequence of float
        Sorted disturbance start and end times [s].
    rk4_substeps : int
        RK4 steps per sample period (only ``sn`` depends on it).
    imu_samples : int
        Raw-sensor samples per interval ``m >= 1`` (module docstring).
    """
    n_int = interval_count(t_final, dt)
    m = int(imu_samples)
    imu_dt = dt / m
    it0 = np.arange(n_int, dtype=np.float64) * dt
    it1 = np.append(it0[1:], t_final)
    if not breakpoints and m == 1:  # one segment per interval
        idx = np.arange(n_int, dtype=np.int64)
        return TimeGrid(it0, it1, idx, idx + 1, it0.copy(), it1.copy(),
                        rk4_steps(rk4_substeps, it1 - it0, dt), np.ones(n_int, bool), imu_dt)
    iseg0, iseg1, st0, st1, sample = [], [], [], [], []
    for k in range(n_int):
        iseg0.append(len(st0))
        t0, t1 = float(it0[k]), float(it1[k])
        cuts = [t0, *imu_cuts(t0, t1, imu_dt, m), t1]
        for a0, a1 in zip(cuts[:-1], cuts[1:], strict=True):
            for i, (s0, s1) in enumerate(split(a0, a1, breakpoints)):
                st0.append(s0)
                st1.append(s1)
                sample.append(i == 0)
        iseg1.append(len(st0))
    st0a, st1a = np.array(st0, np.float64), np.array(st1, np.float64)
    return TimeGrid(it0, it1, np.array(iseg0, np.int64), np.array(iseg1, np.int64), st0a, st1a,
                    rk4_steps(rk4_substeps, st1a - st0a, dt), np.array(sample, bool), imu_dt)
