"""Fuzzy online trajectory planner of Lotfiani et al.: sphere-angle errors -> body angles.

A. Lotfiani, M. Keshmiri, M. Danesh, "Dynamic Analysis and Control Synthesis of a Spherical
Wheeled Robot (Ballbot)", section IV, Fig. 4-5 and Table 1. Per horizontal axis the planner
reads the sphere's angle error ``e`` [rad] and its rate ``e_dot`` [rad/s] and returns the body
angle the controller should hold [rad]. The paper gives five membership functions per input and
nine per output; its figure and rule table did not survive the text extraction, so the rule base
below is a design that follows the stated intent (a PD-like planner that tilts the body towards
where the ball must go and saturates smoothly), documented in ``docs/controller-lotfiani.md``.

Inference (zero-order Takagi-Sugeno; the law's functions, :mod:`ballbot.controllers.laws.
fuzzy`, which this module evaluates for analysis and plots):

1. normalise: ``a = e / error_scale``, ``b = e_dot / rate_scale``;
2. fuzzify each with five sets NB, NS, Z, PS, PB: triangles with peaks at -1, -0.5, 0, 0.5, 1
   on the normalised axis, the outer two trapezoidal shoulders that stay at 1 beyond +-1 (the
   memberships of any input sum to 1);
3. rule (i, j), i, j in -2..2 (NB..PB), fires with the product ``mu_i(a) mu_j(b)`` and
   concludes the output set ``k = i + j`` in -4..4 (NVB, NB, NM, NS, Z, PS, PM, PB, PVB;
   :data:`RULE_TABLE`);
4. defuzzify by the weighted average of the output sets' peaks ``output_limit c_k`` with
   ``c_k = sin(k pi / 8)`` (:data:`OUTPUT_CENTRES`): equally spaced in angle on a sine, so the
   gain falls off smoothly towards the limit.

Properties that follow (and are tested): the output is odd, ``F(-e, -e_dot) = -F(e, e_dot)``;
non-decreasing in each input; ``|F| <= output_limit`` for every input; continuous and piecewise
bilinear, with ``|dF/de| <= 2 sin(pi/8) output_limit / error_scale`` (and likewise for
``e_dot``), which is also the small-signal gain at the origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ballbot.controllers.laws import fuzzy as _law

INPUT_LABELS: tuple[str, ...] = ("NB", "NS", "Z", "PS", "PB")
"""Input sets, from negative big to positive big."""

OUTPUT_LABELS: tuple[str, ...] = ("NVB", "NB", "NM", "NS", "Z", "PS", "PM", "PB", "PVB")
"""Output sets, from negative very big to positive very big."""

INPUT_PEAKS: np.ndarray = np.arange(_law.N_SETS) / 2.0 - 1.0
"""Peaks of the input sets on the normalised axis (``e / error_scale``): -1, -0.5, 0, 0.5, 1
(the law's sets, :func:`ballbot.controllers.laws.fuzzy.memberships`)."""
INPUT_PEAKS.setflags(write=False)

OUTPUT_CENTRES: np.ndarray = np.sin(np.arange(-4, 5) * math.pi / 8.0)
"""Peaks of the output sets as fractions of ``output_limit``: ``sin(k pi / 8)``, k = -4..4."""
OUTPUT_CENTRES.setflags(write=False)

RULE_TABLE: np.ndarray = np.add.outer(np.arange(5), np.arange(5))
"""Index into :data:`OUTPUT_LABELS` concluded by rule (error set i, rate set j), shape (5, 5).

``RULE_TABLE[i, j] = i + j`` (0-based), i.e. the output set's signed index is the sum of the
inputs' signed indices: a Toeplitz (PD-like) table, NVB for (NB, NB), Z on the anti-diagonal,
PVB for (PB, PB).
"""
RULE_TABLE.setflags(write=False)

#: Default sphere-angle error at which the error input saturates [rad] (10 m of ball travel on a
#: 0.1 m ball).
DEFAULT_ERROR_SCALE = 100.0
#: Default sphere-rate error at which the rate input saturates [rad/s] (2.5 m/s on a 0.1 m ball).
DEFAULT_RATE_SCALE = 25.0
#: Default largest body angle the planner commands [rad] (5.7 deg).
DEFAULT_OUTPUT_LIMIT = 0.1


def input_memberships(z: np.ndarray | float) -> np.ndarray:
    """Memberships of a normalised input in NB, NS, Z, PS, PB (for plots of the sets).

    The law's own function (:func:`ballbot.controllers.laws.fuzzy.memberships`), evaluated
    point by point.

    Parameters
    ----------
    z : array_like
        Normalised input (``e / error_scale`` or ``e_dot / rate_scale``).

    Returns
    -------
    ndarray, shape ``z.shape + (5,)``
        Memberships; they sum to 1 at every finite point.
    """
    z = np.asarray(z, dtype=float)
    n = _law.N_SETS
    out = np.empty((z.size, n))
    mu = [0.0] * n
    for k, value in enumerate(z.ravel().tolist()):
        _law.memberships(value, mu)
        out[k] = mu
    return out.reshape(z.shape + (n,))


@dataclass(frozen=True)
class FuzzyPlanner:
    """The fuzzy PD-like planner for one axis (the same for both axes, as in the paper).

    Parameters
    ----------
    error_scale : float
        Sphere-angle error at which the error input saturates (the peak of PB) [rad], > 0.
    rate_scale : float
        Sphere-rate error at which the rate input saturates [rad/s], > 0.
    output_limit : float
        Largest commanded body angle, the peak of PVB [rad], in (0, pi/2).

    Notes
    -----
    Call it with arrays of any (matching or broadcastable) shape: ``planner(e, e_dot)``. The
    error is ``desired - actual`` sphere angle, so a positive error (the ball must roll further
    in the positive sense about that axis) commands a positive body angle about the same axis,
    which tilts the body towards where the ball must go.
    """

    error_scale: float = DEFAULT_ERROR_SCALE
    rate_scale: float = DEFAULT_RATE_SCALE
    output_limit: float = DEFAULT_OUTPUT_LIMIT

    def __post_init__(self) -> None:
        for name in ("error_scale", "rate_scale", "output_limit"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)
        if self.output_limit >= math.pi / 2:
            raise ValueError(f"output_limit must be < pi/2 rad, got {self.output_limit!r}")

    @property
    def output_peaks(self) -> np.ndarray:
        """Peaks of the nine output sets [rad], shape (9,)."""
        return self.output_limit * OUTPUT_CENTRES

    @property
    def small_signal_gains(self) -> tuple[float, float]:
        """(dF/de, dF/de_dot) at the origin [rad/rad, rad/(rad/s)]: the planner's PD gains."""
        g = 2.0 * float(OUTPUT_CENTRES[5]) * self.output_limit
        return g / self.error_scale, g / self.rate_scale

    @property
    def lipschitz_constants(self) -> tuple[float, float]:
        """Bounds on |dF/de| and |dF/de_dot| over every input (equal to the origin's gains).

        Along either input the output moves between neighbouring rules' peaks over half a unit
        of the normalised axis; the largest step between neighbouring peaks is the first,
        ``sin(pi/8)``, so each slope is at most ``2 sin(pi/8) output_limit / scale``.
        """
        return self.small_signal_gains

    def __call__(self, error: np.ndarray | float, rate: np.ndarray | float) -> np.ndarray:
        """Commanded body angle(s) [rad].

        Parameters
        ----------
        error : array_like
            Sphere-angle error, desired - actual [rad].
        rate : array_like
            Its rate [rad/s].

        Returns
        -------
        ndarray, broadcast shape of the inputs
            Body angle(s) in [-output_limit, output_limit] [rad]; nan where an input is nan.
        """
        e, r = np.broadcast_arrays(np.asarray(error, dtype=float),
                                   np.asarray(rate, dtype=float))
        # The law's planner (ballbot.controllers.laws.fuzzy.plan) point by point, with the
        # data the controller's parameter record holds (ballbot.controllers.lotfiani).
        peaks = self.output_peaks.tolist()
        rules = RULE_TABLE.ravel().tolist()
        mu_e = [0.0] * _law.N_SETS
        mu_r = [0.0] * _law.N_SETS
        es, rs = self.error_scale, self.rate_scale
        out = np.array([_law.plan(a, b, es, rs, peaks, rules, mu_e, mu_r)
                        for a, b in zip(e.ravel().tolist(), r.ravel().tolist(), strict=True)],
                       dtype=float)
        return out.reshape(e.shape)[()]

    def rule_table(self) -> list[list[str]]:
        """The rule table as labels: row = error set, column = rate set (NB..PB)."""
        return [[OUTPUT_LABELS[int(k)] for k in row] for row in RULE_TABLE]

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON: scales, sets and rules."""
        kp, kd = self.small_signal_gains
        return {
            "error_scale_rad": self.error_scale,
            "rate_scale_rad_per_s": self.rate_scale,
            "output_limit_rad": self.output_limit,
            "inference": "zero-order Takagi-Sugeno, product t-norm, weighted-average "
                         "defuzzification",
            "input_sets": list(INPUT_LABELS),
            "input_peaks_normalised": INPUT_PEAKS.tolist(),
            "output_sets": list(OUTPUT_LABELS),
            "output_peaks_rad": self.output_peaks.tolist(),
            "rule_table_rows_error_cols_rate": self.rule_table(),
            "small_signal_gain_error_rad_per_rad": kp,
            "small_signal_gain_rate_rad_per_rad_per_s": kd,
        }
