"""The environments' per-period bookkeeping in compiled code (numba): one call before and one
after the stepper's period.

A period of N environments is three compiled calls from Python: :func:`before_period` (the
actions checked for finiteness, clipped to the action bound and written where the stepper reads
them; environments that do not step this period marked so the kernel skips them; the distance to
the waypoint), the stepper's period (:class:`ballbot.fastsim.stepper.PeriodStepper`), and
:func:`after_period` (step counts, waypoints reached, the reward of
:func:`ballbot.envs.rewards.period_reward`, terminations, the base controller's next reference
and the observations, all written into preallocated arrays). The same functions serve one
environment and thousands: the single env's step costs what the arithmetic costs plus a few
microseconds of argument passing (docs/environments.md, Throughput), not NumPy's per-call
overhead on length-1 arrays.

The environments' data are two named layouts, per environment in their first axis:
:data:`Episodes` (what an episode drew and where it is) and :data:`Outputs` (what a period
returns). The classes live in this importable module so that numba's on-disk cache can name
them.
"""

from __future__ import annotations

import math
from collections import namedtuple

from numba import njit

from ballbot.envs.rewards import VELOCITY, WAYPOINTS, period_reward

Episodes = namedtuple("Episodes", ["x0", "command", "waypoints", "wp_index", "n_waypoints",
                                   "steps", "fall", "scale", "d_before", "saved"])
"""Per environment: initial state ``x0`` (N, 10), velocity ``command`` (N, 3), ``waypoints``
(N, K, 2) [m] (K = max(1, number)), the current waypoint ``wp_index`` (N,), the number of
waypoints ``n_waypoints`` (N,), periods taken ``steps`` (N,), fall tilt ``fall`` (N,) [rad],
the torques' reward scale ``scale`` (N, n_u) [N m], and scratch: the distance to the waypoint
at the period's start ``d_before`` (N,) [m], the status of the environments that do not step
``saved`` (N,)."""

Outputs = namedtuple("Outputs", ["obs", "reward", "terminated", "truncated", "success"])
"""What a period returns per environment: ``obs`` (N, n_obs), ``reward`` (N,), and the bool
arrays ``terminated``, ``truncated`` and ``success`` (N,)."""

_JIT = dict(cache=True, nogil=True, error_model="numpy")
# Leaf functions (they allocate nothing): no reference counting. numba otherwise increments and
# decrements, atomically, the count of every array argument on each call, a named tuple's
# members included: observe and the reward took ~220 ns each per environment that way, against
# ~10 and ~85 ns of arithmetic (measured); as in the kernel's ``_JIT_NO_RC``.
_JIT_LEAF = dict(_JIT, _nrt=False)
_SKIP = -1
"""Status that makes the stepper's kernel skip an environment (not ``ok``, not an outcome)."""


@njit(**_JIT_LEAF)
def _waypoint_distance(e, x, ep):
    k = min(ep.wp_index[e], ep.n_waypoints[e] - 1)
    return math.hypot(ep.waypoints[e, k, 0] - x[e, 0], ep.waypoints[e, k, 1] - x[e, 1])


@njit(**_JIT_LEAF)
def set_reference(e, task, dt, ep, ref):
    """Environment e's base-controller reference ``[x, y, vx, vy, psi, psi_rate]`` at the
    period's start: hold the start, follow the velocity command, or go to the current
    waypoint."""
    x0 = ep.x0
    if task == VELOCITY:
        t = ep.steps[e] * dt
        cmd = ep.command[e]
        ref[e, 0] = x0[e, 0] + t * cmd[0]
        ref[e, 1] = x0[e, 1] + t * cmd[1]
        ref[e, 2] = cmd[0]
        ref[e, 3] = cmd[1]
        ref[e, 4] = x0[e, 4] + t * cmd[2]
        ref[e, 5] = cmd[2]
        return
    if task == WAYPOINTS:
        k = min(ep.wp_index[e], ep.n_waypoints[e] - 1)
        ref[e, 0] = ep.waypoints[e, k, 0]
        ref[e, 1] = ep.waypoints[e, k, 1]
    else:
        ref[e, 0] = x0[e, 0]
        ref[e, 1] = x0[e, 1]
    ref[e, 2] = 0.0
    ref[e, 3] = 0.0
    ref[e, 4] = x0[e, 4]
    ref[e, 5] = 0.0


@njit(**_JIT_LEAF)
def observe(e, task, privileged, meas, x, ep, out):
    """Environment e's observation into ``out`` (spaces.py: measurement, task entries, true
    state with ``privileged``)."""
    n_y = meas.shape[1]
    for i in range(n_y):
        out[i] = meas[e, i]
    m = n_y
    if task == VELOCITY:
        for i in range(3):
            out[m + i] = ep.command[e, i]
        m += 3
    elif task == WAYPOINTS:
        n_wp = ep.n_waypoints[e]
        k = min(ep.wp_index[e], n_wp - 1)
        out[m] = ep.waypoints[e, k, 0] - meas[e, 0]
        out[m + 1] = ep.waypoints[e, k, 1] - meas[e, 1]
        out[m + 2] = (n_wp - ep.wp_index[e]) / n_wp
        m += 3
    if privileged:
        for i in range(x.shape[1]):
            out[m + i] = x[e, i]


@njit(**_JIT)
def observe_rows(rows, task, privileged, meas, x, ep, out):
    """The observations of environments ``rows`` into ``out[k]`` for ``rows[k]``."""
    for k in range(rows.shape[0]):
        observe(rows[k], task, privileged, meas, x, ep, out[k])


@njit(**_JIT)
def before_period(actions, bound, active, task, x, status, action, ep):
    """Check, clip and place the period's actions; mark the environments that do not step.

    ``actions`` (N, n_u) go into ``action`` (the stepper's) clipped to ``[-bound, bound]``
    (0 where not ``active``); those not active get status -1 (kept in ``ep.saved``) so the
    stepper skips them; ``x``: the stepper's states. Returns -1, or the first environment
    whose action is not finite (then nothing is written).
    """
    n, n_u = actions.shape
    for e in range(n):
        for i in range(n_u):
            if not math.isfinite(actions[e, i]):
                return e
    for e in range(n):
        if active[e]:
            for i in range(n_u):
                action[e, i] = min(max(actions[e, i], -bound[i]), bound[i])
            if task == WAYPOINTS:
                ep.d_before[e] = _waypoint_distance(e, x, ep)
        else:
            for i in range(n_u):
                action[e, i] = 0.0
            ep.saved[e] = status[e]
            if status[e] == 0:
                status[e] = _SKIP
    return -1


@njit(**_JIT)
def after_period(active, task, privileged, dt, max_steps, radius, w, meas, x, status, applied,
                 ref, ep, out):
    """After the stepper's period: statuses restored, steps counted, waypoints reached, the
    reward, terminations, the next reference and the observations (into ``out``); ``meas``,
    ``x``, ``status``, ``applied``, ``ref``: the stepper's measurements, states, statuses,
    applied torques and base-controller references.

    An environment that did not step (not ``active``) gets reward 0, no termination, and its
    current observation.
    """
    for e in range(x.shape[0]):
        out.reward[e] = 0.0
        out.terminated[e] = False
        out.truncated[e] = False
        out.success[e] = False
        if not active[e]:
            status[e] = ep.saved[e]
            observe(e, task, privileged, meas, x, ep, out.obs[e])
            continue
        ep.steps[e] += 1
        failed = status[e] != 0
        progress = 0.0
        reached = False
        done_wp = False
        if task == WAYPOINTS:
            d_after = _waypoint_distance(e, x, ep)
            progress = ep.d_before[e] - d_after
            reached = d_after < radius and not failed
            if reached:
                ep.wp_index[e] += 1
            done_wp = ep.wp_index[e] >= ep.n_waypoints[e]
        out.reward[e] = period_reward(task, x[e], applied[e], ep.fall[e], ep.scale[e], w,
                                      ep.x0[e], ep.command[e], progress, reached, failed)
        terminated = failed or done_wp
        truncated = ep.steps[e] >= max_steps and not terminated
        out.terminated[e] = terminated
        out.truncated[e] = truncated
        out.success[e] = truncated or (done_wp and not failed)
        if task == VELOCITY or reached:
            set_reference(e, task, dt, ep, ref)
        observe(e, task, privileged, meas, x, ep, out.obs[e])
