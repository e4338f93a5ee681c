"""Lotfiani et al.'s fuzzy online trajectory planner for one axis, in the law subset.

The design (sets, rules, inference) and its properties are documented in
:mod:`ballbot.controllers.fuzzy`, which evaluates these functions for analysis and plots; the
controller's law (:mod:`ballbot.controllers.laws.lotfiani`) calls :func:`plan` once per axis.

Inputs are normalised, ``z = e / error_scale`` or ``e_dot / rate_scale``, and fuzzified with
five sets NB, NS, Z, PS, PB (``k = 0..4``) peaking at ``z = k / 2 - 1``: with
``u = 2 (clip(z, -1, 1) + 1)`` set ``k`` has membership ``max(1 - |u - k|, 0)``; the clip makes
the outer two sets' shoulders. Rule (i, j) fires with ``mu_i(a) mu_j(b)`` and concludes the
output peak ``peaks[rules[5 i + j]]``; the output is the weighted average of the peaks.
"""

from __future__ import annotations

from ballbot.controllers.laws.common import clip
from ballbot.law.types import IntVector, Vector

N_SETS = 5
"""Input sets per input (NB, NS, Z, PS, PB)."""


def memberships(z: float, mu: Vector) -> None:
    """``mu[k]``: membership of the normalised input ``z`` in set ``k`` (nan stays nan)."""
    u = 2.0 * (clip(z, -1.0, 1.0) + 1.0)
    for k in range(N_SETS):
        # the value first: max returns it when it is nan, so a nan input gives a nan output
        mu[k] = max(1.0 - abs(u - k), 0.0)


def plan(e: float, e_dot: float, error_scale: float, rate_scale: float, peaks: Vector,
         rules: IntVector, mu_e: Vector, mu_r: Vector) -> float:
    """The commanded body angle [rad] for the sphere-angle error ``e`` [rad] and rate [rad/s].

    Parameters
    ----------
    e, e_dot : float
        Sphere-angle error (desired - actual) [rad] and its rate [rad/s].
    error_scale, rate_scale : float
        Where each input saturates [rad, rad/s].
    peaks : Vector
        The output sets' peaks [rad] (9).
    rules : IntVector
        The rule table, row-major (25): ``rules[5 i + j]`` is the output set concluded by
        error set ``i`` and rate set ``j``.
    mu_e, mu_r : Vector
        Scratch for the two inputs' memberships (5 each).
    """
    memberships(e / error_scale, mu_e)
    memberships(e_dot / rate_scale, mu_r)
    num = 0.0
    se = 0.0
    sr = 0.0
    for i in range(N_SETS):
        se += mu_e[i]
    # A rule whose weight is exactly 0 adds exactly 0 (memberships lie in [0, 1], or are nan,
    # which is not skipped): at most 2 x 2 of the 25 rules fire, and only they are summed.
    for j in range(N_SETS):
        mr = mu_r[j]
        sr += mr
        if mr != 0.0:
            acc = 0.0
            for i in range(N_SETS):
                me = mu_e[i]
                if me != 0.0:
                    acc += me * peaks[rules[N_SETS * i + j]]
            num += acc * mr
    return num / (se * sr)
