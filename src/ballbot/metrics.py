"""Performance metrics of one simulation: pure functions of a :class:`SimResult`.

Every function reads only the recorded rows (controller samples plus the final time), returns SI
values (radians, metres, seconds, N m) unless its name says otherwise, and returns ``nan`` where
the metric is undefined (no actuators, a run that stopped early for a settling time, ...).

Settling time
-------------
For a signal s sampled at t_0 < ... < t_{N-1} and a target value s_f (by default the final value
s_{N-1}), with e_i = |s_i - s_f| and the peak deviation E = max_i e_i over the samples with
t_i >= ``start``, the settling time is ``t_j - start`` for the earliest sample j such that
e_i <= band * E for every i >= j ("2 % settling time" for band = 0.02; the same convention as
MATLAB's ``stepinfo``, which also measures the band relative to the peak deviation). It is 0 if
E = 0, and ``nan`` when the signal does not settle within the run: the run did not end with
status ``"ok"``, e_{N-1} > band * E (possible with an explicit target), or only the last
sample lies inside the band. The resolution is the controller sample period.

Time integrals
--------------
Row i's torques (and, with an actuator model, voltages) are held on ``[t_i, t_{i+1})``
(zero-order hold), so integrals of held quantities are left Riemann sums, exact for the held
signal; integrals that involve a state (wheel speed, current) use the trapezoidal rule.

Torque limits and saturation
----------------------------
A result records the simulation's torque limit (``settings["torque_limit_Nm"]``) and the
controller's own (``settings["controller_torque_limit_Nm"]``: the built-in controllers clip
their output before the loop sees it). :func:`saturation_fraction` counts the time during
which a torque sits at the smaller of the two (or an actuator model reports a limit); the
controller's output alone cannot show it, since a controller that clips returns the limit.

Real-robot signals
------------------
Runs with a sensor or actuator model (:func:`ballbot.simulation.simulate` with ``sensors`` /
``actuators``) record what the controller received (``<state>_meas``), wheel speeds
(``wheel_speed_i``), voltages (``voltage_i``, ``voltage_cmd_i``) and currents (``current_i``).
The metrics that need them return ``nan`` without them, and :func:`summary_metrics` adds their
keys only when the data exist. Papers plot what their robot measured (IMU angles, encoder
odometry), so the ``*_measured`` metrics are the ones to set beside experimental figures.

Estimation errors
-----------------
Runs with raw sensors and an estimator (``imu`` + ``estimator``) record the estimate's error per
state, ``<state>_est_err`` = estimate minus truth. The estimation metrics take every row but the
last (which sets the truth at ``t_end`` against the last sample's estimate) and combine the
planes: the **tilt error** ``hypot(phi_err, theta_err)``, the **rate error**
``|(phi_dot, theta_dot, psi_dot)_err|``, the **velocity error** ``hypot(x_dot_err, y_dot_err)``
and the **position error** ``hypot(x_err, y_err)``, each as RMS and peak. The **convergence
time** (:func:`estimator_convergence_time`) is the first row time after which the tilt error
stays at or below :data:`CONVERGED_TILT` (0.1 deg) to the end: 0 if it always does, ``nan`` if
the last row's is above it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ballbot.simulation.result import SimResult

DEFAULT_BAND = 0.02
"""Default settling band: 2 % of the peak deviation."""


# --------------------------------------------------------------------------- tilt
def peak_tilt(result: SimResult) -> float:
    """Largest tilt ``arccos(cos(phi) cos(theta))`` over the run [rad]."""
    return float(np.max(result.tilt()))


def final_tilt(result: SimResult) -> float:
    """Tilt ``arccos(cos(phi) cos(theta))`` at ``t_end`` [rad]: is the body upright at the end."""
    return float(result.tilt()[-1])


# --------------------------------------------------------------------------- settling
def settling_time_from_error(
    time: np.ndarray, error: np.ndarray, band: float = DEFAULT_BAND, *, start: float = 0.0
) -> float:
    """Settling time of a non-negative error signal (see the module docstring) [s].

    Parameters
    ----------
    time : ndarray, shape (N,)
        Sample times [s], increasing.
    error : ndarray, shape (N,)
        Deviation from the target, >= 0 (any unit).
    band : float
        Band as a fraction of the peak error, in (0, 1).
    start : float
        Only samples with ``time >= start`` count; the result is measured from ``start`` [s].

    Returns
    -------
    float
        Settling time [s], or ``nan`` if the error does not settle within the samples.
    """
    if not 0.0 < band < 1.0:
        raise ValueError(f"band must be in (0, 1), got {band!r}")
    time = np.asarray(time, dtype=float)
    error = np.abs(np.asarray(error, dtype=float))
    keep = time >= start
    t, e = time[keep], error[keep]
    if t.size == 0 or not np.all(np.isfinite(e)):
        return math.nan
    peak = float(np.max(e))
    if peak == 0.0:
        return 0.0
    outside = np.flatnonzero(e > band * peak)
    if outside.size == 0:
        return 0.0
    last_out = int(outside[-1])
    if last_out >= t.size - 2:
        # Outside the band at the end, or inside only at the very last sample.
        return math.nan
    return float(t[last_out + 1] - start)


def settling_time(
    result: SimResult,
    signal: str | np.ndarray,
    band: float = DEFAULT_BAND,
    *,
    target: float | None = None,
    start: float = 0.0,
) -> float:
    """Settling time of one signal of a run [s]; ``nan`` if it does not settle.

    Parameters
    ----------
    result : SimResult
        The run; a run that did not end with status ``"ok"`` gives ``nan``.
    signal : str or ndarray, shape (N,)
        A name accepted by :meth:`SimResult.signal` (e.g. ``"theta"``, ``"tilt"``, ``"x"``) or
        the values themselves.
    band : float
        Band as a fraction of the peak deviation (0.02: 2 %).
    target : float, optional
        Value to settle to; default the signal's final value. With the final value the last
        sample is always inside the band, so a signal still moving at the end can report a
        settling time close to ``t_end``; give the target where it is known.
    start : float
        Measure from this time (e.g. a disturbance's start) [s].
    """
    if not result.ok:
        return math.nan
    values = result.signal(signal) if isinstance(signal, str) else np.asarray(signal, float)
    final = float(values[-1]) if target is None else float(target)
    return settling_time_from_error(result.time, np.abs(values - final), band, start=start)


def settling_time_tilt(result: SimResult, band: float = DEFAULT_BAND) -> float:
    """Time after which the tilt stays within ``band`` times its peak of upright [s]."""
    return settling_time(result, "tilt", band, target=0.0)


def settling_time_position(result: SimResult, band: float = DEFAULT_BAND) -> float:
    """Settling time of the ball's distance to the final reference position [s].

    The error is ``|p(t) - p_ref(t_end)|``: the time after which the ball stays within
    ``band`` times its largest distance from the final reference point.
    """
    if not result.ok:
        return math.nan
    target = result.reference_position()[-1]
    error = np.linalg.norm(result.position() - target, axis=1)
    return settling_time_from_error(result.time, error, band)


# --------------------------------------------------------------------------- tracking
def tracking_error(result: SimResult) -> np.ndarray:
    """Distance of the ball from the reference position at each row, shape (N,) [m]."""
    return np.linalg.norm(result.position() - result.reference_position(), axis=1)


def final_position_error(result: SimResult) -> float:
    """Distance of the ball from the reference position at ``t_end`` [m]."""
    return float(tracking_error(result)[-1])


def peak_tracking_error(result: SimResult) -> float:
    """Largest distance of the ball from the reference position [m]."""
    return float(np.max(tracking_error(result)))


def rms_tracking_error(result: SimResult) -> float:
    """Time-weighted RMS of the tracking error, ``sqrt(integral e^2 dt / T)`` [m].

    The integral is the trapezoidal rule over the recorded rows; a single row gives its error.
    """
    e = tracking_error(result)
    t = result.time
    if t.size < 2 or t[-1] == t[0]:
        return float(e[-1])
    e2 = e**2
    integral = np.sum(0.5 * (e2[1:] + e2[:-1]) * np.diff(t))
    return float(np.sqrt(integral / (t[-1] - t[0])))


def final_yaw_error(result: SimResult) -> float:
    """``psi - psi_ref`` at ``t_end``, wrapped to [-pi, pi) [rad]."""
    err = float(result.state("psi")[-1] - result.reference("psi_ref")[-1])
    return (err + math.pi) % (2.0 * math.pi) - math.pi


def peak_yaw_error(result: SimResult) -> float:
    """Largest ``|psi - psi_ref|`` over the run, wrapped to [-pi, pi) [rad]."""
    err = result.state("psi") - result.reference("psi_ref")
    return float(np.max(np.abs((err + math.pi) % (2.0 * math.pi) - math.pi)))


# --------------------------------------------------------------------------- actuators
AT_LIMIT_RTOL = 1e-9
"""A torque within this fraction of its limit counts as at the limit (clipping gives it
exactly; the tolerance only absorbs rounding in a limit that went through a file)."""


def max_motor_torque(result: SimResult) -> float:
    """Largest applied actuator torque magnitude [N m]; ``nan`` without actuators."""
    return float(np.max(np.abs(result.inputs))) if result.inputs.size else math.nan


def max_commanded_torque(result: SimResult) -> float:
    """Largest torque magnitude the controller returned [N m], before the simulation's limit.

    A controller that clips its output to a limit of its own (the built-in ones with a torque
    limit do) returns at most that limit: this is then not its unclipped demand.
    """
    u = result.commanded_inputs
    return float(np.max(np.abs(u))) if u.size else math.nan


def torque_limits(result: SimResult) -> np.ndarray:
    """The torque limit in force on each actuator [N m], shape (n_u,); ``inf`` where none.

    The smaller of the simulation's limit (``settings["torque_limit_Nm"]``) and the
    controller's own (``settings["controller_torque_limit_Nm"]``), each a number or one per
    actuator; a missing, null or unreadable entry is no limit.
    """
    n_u = result.inputs.shape[1]
    out = np.full(n_u, math.inf)
    for key in ("torque_limit_Nm", "controller_torque_limit_Nm"):
        value = result.settings.get(key)
        if value is None:
            continue
        try:
            arr = np.broadcast_to(np.asarray(value, dtype=float), (n_u,))
        except (TypeError, ValueError):
            continue
        out = np.fmin(out, np.where(np.isnan(arr), math.inf, arr))
    return out


def saturated_samples(result: SimResult) -> np.ndarray:
    """Which rows have an actuator at its torque limit, shape (N,) of bool.

    Row k counts when, for at least one actuator i, with L_i from :func:`torque_limits`:

    * the torque the controller returned sits at the limit, ``|c_i| >= L_i`` (its unclipped
      demand reached or exceeded the limit: a controller that clips its own output returns
      exactly L_i then, and the loop clips a larger one to L_i), or
    * the applied torque sits at the limit, ``|u_i| >= L_i``, or
    * without an actuator or sensor model, the applied torque differs from the returned one
      (the loop clipped it; this also holds for results whose limits were not recorded), or
    * with one, the recorded flag ``actuator_limited`` is 1 (a torque, voltage or current
      limit of the motor drivers was active at the sample).

    "At the limit" allows a relative rounding of :data:`AT_LIMIT_RTOL`.
    """
    limit = torque_limits(result) * (1.0 - AT_LIMIT_RTOL)
    with np.errstate(invalid="ignore"):  # a non-finite command (a failed run) is no limit
        sat = np.any((np.abs(result.commanded_inputs) >= limit)
                     | (np.abs(result.inputs) >= limit), axis=1)
    if "actuator_limited" in result.signals:
        sat |= result.signals["actuator_limited"] > 0.0
    else:
        sat |= np.any(result.inputs != result.commanded_inputs, axis=1)
    return sat


def saturation_fraction(result: SimResult) -> float:
    """Fraction of the run's time during which at least one actuator was at its torque limit.

    Each controller sample's torques are held until the next sample; a sample counts as
    saturated by :func:`saturated_samples` (its demand reached the limit, or the applied torque
    sits at it) and is weighted by the length of its interval, so for a run sampled at a fixed
    period this is the fraction of controller samples that were saturated (the last row, the
    end of the run, holds nothing). 0 for a run of one row; 1 for a run whose torques sit at
    their limit throughout.
    """
    t = result.time
    if t.size < 2 or t[-1] == t[0] or result.inputs.size == 0:
        return 0.0
    sat = saturated_samples(result)[:-1]
    return float(np.sum(np.diff(t)[sat]) / (t[-1] - t[0]))


# --------------------------------------------------------------------------- step response
def overshoot(
    result: SimResult,
    signal: str | np.ndarray,
    *,
    target: float | None = None,
    initial: float | None = None,
) -> float:
    """Overshoot of a step-like response, in percent of the change [%].

    With s_0 the initial value (default the first sample), s_f the target (default the final
    sample) and the change c = s_f - s_0, the overshoot is ``100 max(0, max_i (s_i - s_f)
    sign(c)) / |c|``: how far the signal goes past the target, in the direction of the change,
    relative to the change (MATLAB ``stepinfo``'s definition). For a tilt recovering from 5 deg
    to 0 it is how far the angle swings through zero, in % of 5 deg.

    Returns
    -------
    float
        [%]; ``nan`` if the change is zero or the run did not end ``"ok"``.
    """
    if not result.ok:
        return math.nan
    values = result.signal(signal) if isinstance(signal, str) else np.asarray(signal, float)
    s0 = float(values[0]) if initial is None else float(initial)
    sf = float(values[-1]) if target is None else float(target)
    change = sf - s0
    if change == 0.0 or not np.all(np.isfinite(values)):
        return math.nan
    past = np.max((values - sf) * math.copysign(1.0, change))
    return float(100.0 * max(0.0, past) / abs(change))


def _window_mask(result: SimResult, window: float | None) -> np.ndarray:
    """Rows in the last ``window`` seconds (default: the last 10 % of the run)."""
    t = result.time
    span = float(t[-1] - t[0])
    w = 0.1 * span if window is None else float(window)
    if w < 0.0 or not math.isfinite(w):
        raise ValueError(f"window must be a finite number of seconds >= 0, got {window!r}")
    return t >= t[-1] - w


def steady_state_error(
    result: SimResult,
    signal: str | np.ndarray,
    *,
    target: float = 0.0,
    window: float | None = None,
) -> float:
    """Mean of ``|s - target|`` over the last ``window`` seconds of the run.

    Parameters
    ----------
    result : SimResult
    signal : str or ndarray, shape (N,)
        A name accepted by :meth:`SimResult.signal` or the values.
    target : float
        The value the signal should settle to (in its unit).
    window : float, optional
        Length of the final window [s]; default the last 10 % of the run.

    Returns
    -------
    float
        In the signal's unit; ``nan`` if the run did not end ``"ok"``.
    """
    if not result.ok:
        return math.nan
    values = result.signal(signal) if isinstance(signal, str) else np.asarray(signal, float)
    keep = _window_mask(result, window)
    return float(np.mean(np.abs(values[keep] - target)))


def steady_state_position_error(result: SimResult, window: float | None = None) -> float:
    """Mean distance of the ball from the reference position over the final window [m]."""
    if not result.ok:
        return math.nan
    keep = _window_mask(result, window)
    return float(np.mean(tracking_error(result)[keep]))


def position_overshoot(result: SimResult) -> float:
    """Overshoot of the ball past the final reference point along the move [%].

    The ball's position is projected on the direction from its initial position to the final
    reference point; the overshoot is the largest excursion beyond that point in % of the
    distance. ``nan`` for a run that does not move the reference (or did not end ``"ok"``).
    """
    if not result.ok:
        return math.nan
    p = result.position()
    goal = result.reference_position()[-1]
    d = goal - p[0]
    dist = float(np.linalg.norm(d))
    if dist == 0.0:
        return math.nan
    along = (p - p[0]) @ (d / dist)
    return overshoot(result, along, target=dist, initial=0.0)


def peak_position_excursion(result: SimResult, *, measured: bool = False) -> float:
    """Largest distance of the ball from its initial position [m] (``measured``: odometry)."""
    p = _positions(result, measured)
    if p is None:
        return math.nan
    return float(np.max(np.linalg.norm(p - p[0], axis=1)))


def _positions(result: SimResult, measured: bool) -> np.ndarray | None:
    if not measured:
        return result.position()
    if "x_meas" not in result.signals:
        return None
    return np.column_stack([result.signals["x_meas"], result.signals["y_meas"]])


def position_ellipse(
    result: SimResult, *, measured: bool = False, coverage: float = 0.95, start: float = 0.0
) -> tuple[float, float]:
    """Axes of the ellipse that holds most of the ball's positions (station keeping) [m].

    The positions from ``start`` on (true, or the odometry with ``measured=True``) have the
    covariance C with eigenvalues l_1 >= l_2; for positions spread like a 2D Gaussian the
    ellipse ``(p - mean)^T C^-1 (p - mean) <= k`` with ``k = -2 ln(1 - coverage)`` (the
    chi-square quantile with 2 degrees of freedom, 5.99 for 95 %) holds ``coverage`` of them.
    Returned are its full axis lengths ``2 sqrt(k l_i)``, as Pham et al. report "a rough ellipse
    with a major axis of 8.66 cm and a minor axis of 4.81 cm" (Fig. 12).

    Returns
    -------
    major, minor : float
        [m]; ``nan`` without measurements (``measured=True``) or with fewer than 3 rows.
    """
    if not 0.0 < coverage < 1.0:
        raise ValueError(f"coverage must be in (0, 1), got {coverage!r}")
    p = _positions(result, measured)
    if p is None:
        return math.nan, math.nan
    p = p[result.time >= start]
    if p.shape[0] < 3:
        return math.nan, math.nan
    eig = np.sort(np.linalg.eigvalsh(np.cov(p.T)))[::-1]
    k = -2.0 * math.log(1.0 - coverage)
    major, minor = (2.0 * math.sqrt(k * max(float(v), 0.0)) for v in eig)
    return major, minor


# --------------------------------------------------------------------------- path
def path_length(result: SimResult) -> float:
    """Length of the reference path, the polyline through the reference positions [m]."""
    ref = result.reference_position()
    return float(np.sum(np.linalg.norm(np.diff(ref, axis=0), axis=1)))


def path_deviation(result: SimResult) -> np.ndarray:
    """Distance of the ball from the reference path at each row, shape (N,) [m].

    Unlike :func:`tracking_error` (distance to where the reference *is* at that time) this is
    the cross-track distance to the nearest point of the whole path (the polyline through the
    recorded reference positions): being late on the path costs nothing.
    """
    return _distance_to_polyline(result.position(), result.reference_position())


def _distance_to_polyline(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Exact distance of each point to a polyline, in O(N log N) for the sampled paths here.

    Long segments are first split (which leaves the polyline unchanged) so that no piece is
    longer than a cap L. The nearest vertex gives an upper bound d_v of the distance; a piece
    that can be closer has its midpoint within d_v + L/2 of the point, so only those pieces,
    found with a k-d tree, are measured exactly.

    The coordinates are scaled by their largest magnitude first (distances scale with them),
    so huge or tiny positions neither overflow nor underflow; a point with a non-finite
    coordinate gets nan, a non-finite vertex is left out of the polyline (nan everywhere if
    none is left).
    """
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=float)
    vertices = np.asarray(vertices, dtype=float)
    finite = np.all(np.isfinite(points), axis=1)
    vertices = vertices[np.all(np.isfinite(vertices), axis=1)]
    if vertices.shape[0] == 0 or not np.all(finite):
        out = np.full(points.shape[0], math.nan)
        if vertices.shape[0] and np.any(finite):
            out[finite] = _distance_to_polyline(points[finite], vertices)
        return out
    scale = float(max(np.abs(points).max(initial=0.0), np.abs(vertices).max()))
    if scale == 0.0:
        return np.zeros(points.shape[0])
    if not 1e-100 < scale < 1e100:
        return scale * _distance_to_polyline(points / scale, vertices / scale)
    a, b = vertices[:-1], vertices[1:]
    lengths = np.linalg.norm(b - a, axis=1)
    keep = lengths > 0.0
    if not np.any(keep):
        return np.linalg.norm(points - vertices[0], axis=1)
    a, b, lengths = a[keep], b[keep], lengths[keep]
    cap = max(float(np.median(lengths)) * 4.0, float(lengths.sum()) / 1e5)
    pieces = np.maximum(1, np.ceil(lengths / cap).astype(int))
    starts = np.repeat(a, pieces, axis=0)
    steps = np.repeat((b - a) / pieces[:, None], pieces, axis=0)
    k = np.concatenate([np.arange(n) for n in pieces])[:, None]
    a0, seg = starts + k * steps, steps
    len2 = np.einsum("ij,ij->i", seg, seg)
    nodes = np.vstack([a0, a0[-1] + seg[-1]])
    d_vertex, _ = cKDTree(nodes).query(points)
    mid_tree = cKDTree(a0 + 0.5 * seg)
    half = 0.5 * float(np.sqrt(len2.max()))
    out = np.empty(points.shape[0])
    for i, (q, candidates) in enumerate(zip(points, mid_tree.query_ball_point(
            points, d_vertex + half + 1e-12), strict=True)):
        idx = np.asarray(candidates, dtype=int)
        if idx.size == 0:
            out[i] = d_vertex[i]
            continue
        s = np.clip(np.einsum("ij,ij->i", q - a0[idx], seg[idx]) / len2[idx], 0.0, 1.0)
        out[i] = float(np.min(np.linalg.norm(a0[idx] + s[:, None] * seg[idx] - q, axis=1)))
    return out


def max_path_error_percent(result: SimResult) -> float:
    """Largest :func:`path_deviation` in % of :func:`path_length`; ``nan`` for a zero path."""
    length = path_length(result)
    if length == 0.0:
        return math.nan
    return float(100.0 * np.max(path_deviation(result)) / length)


# --------------------------------------------------------------------------- motors
def _indexed(result: SimResult, prefix: str) -> np.ndarray | None:
    """Signals ``<prefix>1``, ``<prefix>2``, ... as an array (N, k), or None if absent."""
    cols = []
    i = 1
    while f"{prefix}{i}" in result.signals:
        cols.append(result.signals[f"{prefix}{i}"])
        i += 1
    return np.column_stack(cols) if cols else None


def _held_integral(t: np.ndarray, values: np.ndarray) -> float:
    """Integral of a row-held signal (zero-order hold), the left Riemann sum."""
    return float(np.sum(values[:-1] * np.diff(t))) if t.size > 1 else 0.0


def _trapezoid(t: np.ndarray, values: np.ndarray) -> float:
    return float(np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(t))) if t.size > 1 else 0.0


def max_motor_voltage(result: SimResult) -> float:
    """Largest applied |voltage| of any motor [V]; ``nan`` without an actuator model."""
    v = _indexed(result, "voltage_")
    return math.nan if v is None else float(np.max(np.abs(v)))


def max_motor_current(result: SimResult) -> float:
    """Largest |current| of any motor [A]; ``nan`` without an actuator model."""
    i = _indexed(result, "current_")
    return math.nan if i is None else float(np.max(np.abs(i)))


def voltage_saturation_fraction(result: SimResult) -> float:
    """Fraction of the run's time with at least one voltage clipped at its limit.

    A sample interval counts when an applied voltage differs from the demanded one
    (``voltage_i`` vs ``voltage_cmd_i``); ``nan`` without an actuator model.
    """
    v, cmd = _indexed(result, "voltage_"), _indexed(result, "voltage_cmd_")
    t = result.time
    if v is None or cmd is None:
        return math.nan
    if t.size < 2 or t[-1] == t[0]:
        return 0.0
    sat = np.any(v != cmd, axis=1)[:-1]
    return float(np.sum(np.diff(t)[sat]) / (t[-1] - t[0]))


def control_effort(result: SimResult) -> float:
    """Integral of the sum of squared wheel torques, ``int sum_i tau_i^2 dt`` [N^2 m^2 s].

    The quadratic input cost of LQR designs; rows held (left Riemann sum). 0 without actuators.
    """
    if result.inputs.size == 0:
        return 0.0
    return _held_integral(result.time, np.sum(result.inputs**2, axis=1))


def control_energy(result: SimResult) -> float:
    """Mechanical work the motors deliver, counted without recovery, ``int sum_i |tau_i
    psi_dot_i| dt`` [J].

    Needs the recorded wheel speeds (``wheel_speed_i``, a run with sensors, actuators or a
    delay); ``nan`` otherwise. Torques are held over each row, speeds trapezoidal.
    """
    w = _indexed(result, "wheel_speed_")
    if w is None or w.shape[1] != result.inputs.shape[1]:
        return math.nan
    t = result.time
    if t.size < 2:
        return 0.0
    tau = np.abs(result.inputs[:-1])
    speed = 0.5 * (np.abs(w[1:]) + np.abs(w[:-1]))
    return float(np.sum(np.sum(tau * speed, axis=1) * np.diff(t)))


def electrical_energy(result: SimResult) -> float:
    """Net electrical energy into the motors, ``int sum_i V_i i_i dt`` [J] (negative: recovered).

    Voltages held over each row times the trapezoidal current; ``nan`` without actuators.
    """
    v, i = _indexed(result, "voltage_"), _indexed(result, "current_")
    if v is None or i is None:
        return math.nan
    t = result.time
    if t.size < 2:
        return 0.0
    current = 0.5 * (i[1:] + i[:-1])
    return float(np.sum(np.sum(v[:-1] * current, axis=1) * np.diff(t)))


# --------------------------------------------------------------------------- contacts
def _body_wrench(
    disturbances: tuple[dict[str, Any], ...], t: float, x: np.ndarray
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Total force (at the ball centre) and torque on the body of the disturbances active at t."""
    from ballbot.models.newton_euler import rotation

    force, torque = np.zeros(3), np.zeros(3)
    any_active = False
    for d in disturbances:
        start, duration = d.get("start_s"), d.get("duration_s")
        if start is None or duration is None or not start <= t < start + duration:
            continue
        if "force_N" in d:
            f = np.asarray(d["force_N"], dtype=float)
            lever = float(d.get("height_m", 0.0)) * rotation(*x[2:5])[:, 2]
            force += f
            torque += np.cross(lever, f)
            any_active = True
        if "torque_Nm" in d:
            torque += np.asarray(d["torque_Nm"], dtype=float)
            any_active = True
    return (force, torque) if any_active else (None, None)


def contact_forces(result: SimResult, robot: Any) -> dict[str, np.ndarray]:
    """Ground and wheel contact forces along the run, from the Newton-Euler reactions.

    Each row's state and wheel torques are passed to
    :meth:`ballbot.models.newton_euler.NewtonEulerBallbot.reactions` with the disturbances
    active at that instant (their forces and torques on the body). For a run of the planar
    plant the 3D reactions are those of its trajectory (an approximation).

    Parameters
    ----------
    result : SimResult
    robot : RobotParams, str or Path
        The robot that was simulated.

    Returns
    -------
    dict
        ``ground_normal`` (N,) [N], ``ground_tangential`` (N,) [N] (magnitude); for omniwheels
        also ``wheel_normal`` (N, n) [N] and ``wheel_tangential`` (N, n) [N] (driving
        direction, magnitude).
    """
    from ballbot.models.newton_euler import NewtonEulerBallbot

    ne = NewtonEulerBallbot(robot)
    n = result.n_samples
    g_n, g_t = np.empty(n), np.empty(n)
    w_n: list[np.ndarray] = []
    w_t: list[np.ndarray] = []
    for k in range(n):
        x = result.states[k, :10]
        force, torque = _body_wrench(result.disturbances, float(result.time[k]), x)
        rx = ne.reactions(x, result.inputs[k], force=force, height=0.0, torque=torque)
        g_n[k] = rx["ground_normal_force"]
        g_t[k] = float(np.hypot(*rx["ground_tangential_force"]))
        if "wheel_normal_forces" in rx:
            w_n.append(rx["wheel_normal_forces"])
            w_t.append(np.abs(rx["wheel_tangential_forces"]))
    out = {"ground_normal": g_n, "ground_tangential": g_t}
    if w_n:
        out["wheel_normal"] = np.array(w_n)
        out["wheel_tangential"] = np.array(w_t)
    return out


def friction_cone_margin(
    result: SimResult, robot: Any, mu: float, wheel_mu: float | None = None
) -> dict[str, Any]:
    """How far each contact stays from slipping along the run, ``mu N - |F_t|`` [N].

    The margins of :meth:`NewtonEulerBallbot.friction_cone_margin
    <ballbot.models.newton_euler.NewtonEulerBallbot.friction_cone_margin>` at every row (with
    the active disturbances, see :func:`contact_forces`); > 0 means no slip.

    Parameters
    ----------
    result : SimResult
    robot : RobotParams, str or Path
    mu : float
        Ball-ground friction coefficient, > 0.
    wheel_mu : float, optional
        Wheel-ball friction coefficient (default ``mu``); omniwheels are checked in their
        driving direction only.

    Returns
    -------
    dict
        ``ground`` (N,) [N]; ``wheels`` (N, n) [N] or None; ``min_ground`` and ``min_wheels``
        (float [N], ``nan`` without wheels); ``ground_friction_ratio_max``: the largest
        |F_t| / N at the ground, the smallest mu that avoids slip.
    """
    if not (mu > 0.0 and math.isfinite(mu)):
        raise ValueError(f"mu must be finite and > 0, got {mu!r}")
    mu_w = mu if wheel_mu is None else float(wheel_mu)
    f = contact_forces(result, robot)
    ground = mu * f["ground_normal"] - f["ground_tangential"]
    wheels = None
    if "wheel_normal" in f:
        wheels = mu_w * f["wheel_normal"] - f["wheel_tangential"]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(f["ground_normal"] > 0.0,
                         f["ground_tangential"] / f["ground_normal"], math.inf)
    return {
        "ground": ground,
        "wheels": wheels,
        "min_ground": float(np.min(ground)),
        "min_wheels": math.nan if wheels is None else float(np.min(wheels)),
        "ground_friction_ratio_max": float(np.max(ratio)),
    }


# --------------------------------------------------------------------------- measurements
def peak_measured(result: SimResult, name: str) -> float:
    """Largest |``<name>_meas``| (what the controller received) in SI; ``nan`` if absent."""
    key = f"{name}_meas"
    if key not in result.signals:
        return math.nan
    return float(np.max(np.abs(result.signals[key])))


def peak_tilt_measured(result: SimResult) -> float:
    """Largest tilt of the measured (IMU) angles [rad]; ``nan`` without a sensor model."""
    if "phi_meas" not in result.signals:
        return math.nan
    from ballbot.simulation.result import tilt_angle

    return float(np.max(tilt_angle(result.signals["phi_meas"], result.signals["theta_meas"])))


def max_position_estimate_error(result: SimResult) -> float:
    """Largest distance between the odometry and the true ball position [m]."""
    p = _positions(result, True)
    if p is None:
        return math.nan
    return float(np.max(np.linalg.norm(p - result.position(), axis=1)))


def final_position_error_measured(result: SimResult) -> float:
    """Distance of the odometry from the reference at ``t_end`` [m] (what the robot logs)."""
    p = _positions(result, True)
    if p is None:
        return math.nan
    return float(np.linalg.norm(p[-1] - result.reference_position()[-1]))


# --------------------------------------------------------------------------- estimation
CONVERGED_TILT = math.radians(0.1)
"""Tilt error [rad] at or below which :func:`estimator_convergence_time` counts the estimate as
converged (0.1 deg, the bound docs/estimation.md measures convergence against)."""

ESTIMATE_GROUPS: dict[str, tuple[str, ...]] = {
    "tilt": ("phi", "theta"),
    "rate": ("phi_dot", "theta_dot", "psi_dot"),
    "velocity": ("x_dot", "y_dot"),
    "position": ("x", "y"),
}
"""The estimation errors of :func:`estimation_error`: the states each combines."""

_ESTIMATE_UNITS = {"tilt": ("deg", math.degrees(1.0), "deg"),
                   "rate": ("deg/s", math.degrees(1.0), "deg_s"),
                   "velocity": ("m/s", 1.0, "m_s"), "position": ("m", 1.0, "m")}


def estimation_error(result: SimResult, group: str) -> np.ndarray | None:
    """Norm of the estimate's error over a group of states per row (module docstring), SI.

    Parameters
    ----------
    result : SimResult
    group : {"tilt", "rate", "velocity", "position"}
        See :data:`ESTIMATE_GROUPS`.

    Returns
    -------
    ndarray, shape (N - 1,) (all rows for N = 1), or None without an estimator.
    """
    keys = [f"{n}_est_err" for n in ESTIMATE_GROUPS[group]]
    if not all(k in result.signals for k in keys):
        return None
    rows = slice(0, -1) if len(result.time) > 1 else slice(None)
    e = np.column_stack([result.signals[k][rows] for k in keys])
    return np.sqrt(np.sum(e * e, axis=1))


def estimator_convergence_time(result: SimResult, threshold: float = CONVERGED_TILT) -> float:
    """First row time after which the tilt estimate's error stays <= ``threshold`` [s].

    Measured from the first row; 0 if it always does; ``nan`` without an estimator or if the
    last counted row is above it.
    """
    e = estimation_error(result, "tilt")
    if e is None or e.size == 0 or e[-1] > threshold:
        return math.nan
    above = np.flatnonzero(e > threshold)
    return 0.0 if above.size == 0 else float(result.time[above[-1] + 1] - result.time[0])


def estimation_metrics(result: SimResult) -> dict[str, tuple[float, str]]:
    """RMS and peak estimation errors and the convergence time, or {} without an estimator.

    Keys: ``rms_tilt_estimate_error_deg``, ``peak_tilt_estimate_error_deg``,
    ``rms_rate_estimate_error_deg_s``, ``peak_rate_estimate_error_deg_s``,
    ``rms_velocity_estimate_error_m_s``, ``peak_velocity_estimate_error_m_s``,
    ``rms_position_estimate_error_m``, ``peak_position_estimate_error_m``,
    ``estimator_convergence_time_s`` (module docstring).
    """
    if estimation_error(result, "tilt") is None:
        return {}
    out: dict[str, tuple[float, str]] = {}
    for group, (unit, scale, suffix) in _ESTIMATE_UNITS.items():
        e = estimation_error(result, group)
        assert e is not None
        rms = float(np.sqrt(np.mean(e * e))) if e.size else math.nan
        peak = float(np.max(e)) if e.size else math.nan
        out[f"rms_{group}_estimate_error_{suffix}"] = (scale * rms, unit)
        out[f"peak_{group}_estimate_error_{suffix}"] = (scale * peak, unit)
    out["estimator_convergence_time_s"] = (estimator_convergence_time(result), "s")
    return out


# --------------------------------------------------------------------------- summary
def peak_abs_state(result: SimResult, name: str, *, start: float = 0.0) -> float:
    """Largest |state| from ``start`` on, in the state's SI unit."""
    keep = result.time >= start
    values = np.abs(result.state(name)[keep])
    return float(np.max(values)) if values.size else math.nan


def peak_ball_speed(result: SimResult) -> float:
    """Largest ball speed ``hypot(x_dot, y_dot)`` over the run [m/s]."""
    return float(np.max(np.hypot(result.state("x_dot"), result.state("y_dot"))))


def solver_metrics(result: SimResult) -> dict[str, tuple[float, str]]:
    """The predictive controllers' solver statistics (signals ``mpc_*``), or {} without them.

    ``mpc_solve_time_{median,p99,max}_ms`` (the QP solver's time per sample),
    ``mpc_step_time_{median,p99,max}_ms`` (the whole controller step: preview, model, QP),
    ``mpc_iterations_max``, ``mpc_fallback_samples`` (samples where the fallback acted),
    ``mpc_slack_max`` (largest slack of a soft constraint, as a fraction of its bound) and
    ``mpc_active_constraints_max``. Times are wall-clock: they differ between runs and machines.
    """
    sig = result.signals
    if "mpc_status" not in sig:
        return {}
    rows = slice(0, -1) if len(result.time) > 1 else slice(None)  # the last row repeats a sample
    out: dict[str, tuple[float, str]] = {}
    for key in ("solve", "step"):
        t = sig[f"mpc_{key}_time"][rows] * 1e3
        t = t[np.isfinite(t)]
        for stat, value in (("median", np.median), ("p99", lambda a: np.percentile(a, 99)),
                            ("max", np.max)):
            out[f"mpc_{key}_time_{stat}_ms"] = (float(value(t)) if t.size else math.nan, "ms")
    out["mpc_iterations_max"] = (float(np.max(sig["mpc_iterations"][rows])), "-")
    out["mpc_fallback_samples"] = (float(np.sum(sig["mpc_fallback"][rows])), "-")
    out["mpc_slack_max"] = (float(np.max(sig["mpc_slack_max"][rows])), "-")
    out["mpc_active_constraints_max"] = (float(np.max(sig["mpc_active_constraints"][rows])), "-")
    return out


def last_disturbance_start(result: SimResult) -> float | None:
    """Start time of the last disturbance applied [s], or None."""
    starts = [float(d["start_s"]) for d in result.disturbances if "start_s" in d]
    return max(starts) if starts else None


def summary_metrics(
    result: SimResult, *, robot: Any = None, mu: float | None = None
) -> dict[str, tuple[float, str]]:
    """The standard metrics of a run: name -> (value, unit).

    Keys: ``peak_tilt_deg``, ``final_tilt_deg``, ``settling_time_tilt_s``,
    ``settling_time_position_s``, ``final_position_error_m``, ``peak_tracking_error_m``,
    ``rms_tracking_error_m``, ``peak_ball_speed_m_s``,
    ``final_yaw_error_deg``, ``max_motor_torque_Nm``, ``max_commanded_torque_Nm``,
    ``saturation_fraction``, ``t_end_s``, ``peak_roll_deg``, ``peak_pitch_deg``, and for a run
    with disturbances ``peak_roll_after_disturbance_deg``, ``peak_pitch_after_disturbance_deg``
    and ``settling_time_tilt_after_disturbance_s`` (measured from the last disturbance's start).
    Angles are reported in degrees here (the key and the unit say so); values may be ``nan``
    (see the individual functions).

    Also, for every run: ``steady_state_position_error_m`` (last 10 % of the run),
    ``peak_position_excursion_m``, ``control_effort_N2m2s``, ``peak_yaw_error_deg``;
    ``position_overshoot_percent`` and ``max_path_error_percent`` when the reference moves;
    ``overshoot_roll_percent`` / ``overshoot_pitch_percent`` when the run starts tilted in that
    plane;
    ``position_ellipse_major_m`` / ``position_ellipse_minor_m`` when the reference holds one
    point. With recorded wheel speeds: ``control_energy_J``. With an actuator model:
    ``max_motor_voltage_V``, ``max_motor_current_A``, ``electrical_energy_J``,
    ``voltage_saturation_fraction``. With a sensor model: ``peak_tilt_measured_deg``,
    ``peak_roll_measured_deg``, ``peak_pitch_measured_deg``, ``peak_roll_rate_measured_deg_s``,
    ``peak_pitch_rate_measured_deg_s``, ``max_position_estimate_error_m``,
    ``final_position_error_measured_m``, ``peak_position_excursion_measured_m`` and for a held
    point ``position_ellipse_major_measured_m`` / ``position_ellipse_minor_measured_m``. With
    ``robot`` (the simulated robot): ``ground_friction_ratio_max`` (the smallest ground friction
    coefficient that avoids slip), and with ``mu`` as well ``min_ground_friction_margin_N`` and,
    for omniwheels, ``min_wheel_friction_margin_N`` (wheel friction coefficient = ``mu``).
    With a predictive controller (``mpc``, ``nmpc``; :func:`solver_metrics`):
    ``mpc_solve_time_median_ms``, ``mpc_solve_time_p99_ms``, ``mpc_solve_time_max_ms``,
    ``mpc_step_time_median_ms``, ``mpc_step_time_p99_ms``, ``mpc_step_time_max_ms``,
    ``mpc_iterations_max``, ``mpc_fallback_samples``, ``mpc_slack_max``,
    ``mpc_active_constraints_max``. With raw sensors and an estimator
    (:func:`estimation_metrics`): ``rms_tilt_estimate_error_deg``,
    ``peak_tilt_estimate_error_deg``, ``rms_rate_estimate_error_deg_s``,
    ``peak_rate_estimate_error_deg_s``, ``rms_velocity_estimate_error_m_s``,
    ``peak_velocity_estimate_error_m_s``, ``rms_position_estimate_error_m``,
    ``peak_position_estimate_error_m``, ``estimator_convergence_time_s``.
    """
    out = {
        "peak_tilt_deg": (math.degrees(peak_tilt(result)), "deg"),
        "final_tilt_deg": (math.degrees(final_tilt(result)), "deg"),
        "peak_roll_deg": (math.degrees(peak_abs_state(result, "phi")), "deg"),
        "peak_pitch_deg": (math.degrees(peak_abs_state(result, "theta")), "deg"),
        "settling_time_tilt_s": (settling_time_tilt(result), "s"),
        "settling_time_position_s": (settling_time_position(result), "s"),
        "final_position_error_m": (final_position_error(result), "m"),
        "peak_tracking_error_m": (peak_tracking_error(result), "m"),
        "rms_tracking_error_m": (rms_tracking_error(result), "m"),
        "peak_ball_speed_m_s": (peak_ball_speed(result), "m/s"),
        "final_yaw_error_deg": (math.degrees(final_yaw_error(result)), "deg"),
        "max_motor_torque_Nm": (max_motor_torque(result), "N m"),
        "max_commanded_torque_Nm": (max_commanded_torque(result), "N m"),
        "saturation_fraction": (saturation_fraction(result), "-"),
        "t_end_s": (result.t_end, "s"),
    }
    kick = last_disturbance_start(result)
    if kick is not None:
        tilt = result.tilt()
        settle = (settling_time_from_error(result.time, tilt, start=kick)
                  if result.status == "ok" else math.nan)
        out |= {
            "peak_roll_after_disturbance_deg": (
                math.degrees(peak_abs_state(result, "phi", start=kick)), "deg"),
            "peak_pitch_after_disturbance_deg": (
                math.degrees(peak_abs_state(result, "theta", start=kick)), "deg"),
            "settling_time_tilt_after_disturbance_s": (settle, "s"),
        }
    out |= _extra_metrics(result, robot, mu)
    out |= solver_metrics(result)
    out |= estimation_metrics(result)
    return out


def _extra_metrics(result: SimResult, robot: Any, mu: float | None) -> dict[str, tuple[float, str]]:
    """The keys of :func:`summary_metrics` added for the real-robot effects and contacts."""
    out: dict[str, tuple[float, str]] = {
        "steady_state_position_error_m": (steady_state_position_error(result), "m"),
        "peak_position_excursion_m": (peak_position_excursion(result), "m"),
        "control_effort_N2m2s": (control_effort(result), "N^2 m^2 s"),
        "peak_yaw_error_deg": (math.degrees(peak_yaw_error(result)), "deg"),
    }
    ref = result.reference_position()
    holds_point = bool(np.all(ref == ref[0]))
    if not holds_point:
        out["position_overshoot_percent"] = (position_overshoot(result), "%")
        out["max_path_error_percent"] = (max_path_error_percent(result), "%")
    for name, key in (("phi", "roll"), ("theta", "pitch")):
        if result.state(name)[0] != 0.0:
            out[f"overshoot_{key}_percent"] = (overshoot(result, name, target=0.0), "%")
    if holds_point:
        major, minor = position_ellipse(result)
        out["position_ellipse_major_m"] = (major, "m")
        out["position_ellipse_minor_m"] = (minor, "m")
    if "wheel_speed_1" in result.signals:
        out["control_energy_J"] = (control_energy(result), "J")
    if "voltage_1" in result.signals:
        out |= {
            "max_motor_voltage_V": (max_motor_voltage(result), "V"),
            "max_motor_current_A": (max_motor_current(result), "A"),
            "electrical_energy_J": (electrical_energy(result), "J"),
            "voltage_saturation_fraction": (voltage_saturation_fraction(result), "-"),
        }
    if "phi_meas" in result.signals:
        out |= {
            "peak_tilt_measured_deg": (math.degrees(peak_tilt_measured(result)), "deg"),
            "peak_roll_measured_deg": (math.degrees(peak_measured(result, "phi")), "deg"),
            "peak_pitch_measured_deg": (math.degrees(peak_measured(result, "theta")), "deg"),
            "peak_roll_rate_measured_deg_s": (
                math.degrees(peak_measured(result, "phi_dot")), "deg/s"),
            "peak_pitch_rate_measured_deg_s": (
                math.degrees(peak_measured(result, "theta_dot")), "deg/s"),
            "max_position_estimate_error_m": (max_position_estimate_error(result), "m"),
            "final_position_error_measured_m": (final_position_error_measured(result), "m"),
            "peak_position_excursion_measured_m": (
                peak_position_excursion(result, measured=True), "m"),
        }
        if holds_point:
            major, minor = position_ellipse(result, measured=True)
            out["position_ellipse_major_measured_m"] = (major, "m")
            out["position_ellipse_minor_measured_m"] = (minor, "m")
    if robot is not None:
        if mu is None:
            f = contact_forces(result, robot)
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(f["ground_normal"] > 0.0,
                                 f["ground_tangential"] / f["ground_normal"], math.inf)
            out["ground_friction_ratio_max"] = (float(np.max(ratio)), "-")
        else:
            cone = friction_cone_margin(result, robot, mu)
            out["ground_friction_ratio_max"] = (cone["ground_friction_ratio_max"], "-")
            out["min_ground_friction_margin_N"] = (cone["min_ground"], "N")
            if cone["wheels"] is not None:
                out["min_wheel_friction_margin_N"] = (cone["min_wheels"], "N")
    return out
