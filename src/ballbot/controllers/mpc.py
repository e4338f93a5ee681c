"""Linear model predictive control: a constrained QP on the linearised ballbot, solved each sample.

At every sample ``t_k`` the controller

1. turns the measured state and the reference into the heading frame (the horizontal position
   and velocity turned by ``Rz(psi)^T``, the measured yaw; yaw measured from it), as the LQR's
   ``yaw_frame`` does, so that the model linearised at ``psi = 0`` holds at any heading;
2. samples the reference at ``t_k + j dt``, ``j = 0..N`` (the *preview*: the scenario's
   reference is attached with :meth:`PredictiveController.attach_reference`; without one the
   current sample is extrapolated at its velocity);
3. solves the horizon QP of :mod:`ballbot.controllers.mpc_qp` on the zero-order-hold model
   ``x_{k+1} = A x_k + B u_k`` (the states that some input reaches, as the LQR), with the
   motor torques bounded hard by the torque limit and soft bounds (slack, exact penalty) on the
   tilt angles, the ball speed and an optional position box (given in world axes, turned into
   the heading frame each sample);
4. applies the first move ``u_0`` (zero-order hold) and keeps the rest of the plan.

Offset-free tracking: with ``Q_integral`` the state is augmented by the integrals of the
position (and yaw) error, ``w_{k+1} = w_k + dt (p_k - p_ref,k)``, weighted in the cost, so that
a constant disturbance leaves no steady-state error. The integrators of the controller advance
after each sample and are held while the error exceeds ``integral_band`` (conditional
integration: a long move does not wind them up).

A failed solve (any OSQP status but solved / solved inaccurate, a solver error or a non-finite
solution) never stops a run: the fallback acts (``shift``: the previous plan's next move, while
it lasts, else ``lqr``: the unconstrained discrete LQR move with the same weights, clipped to the
torque limit), the sample is flagged in the signal ``mpc_fallback`` and
:meth:`PredictiveController.run_notes` tells the run's reason.

This is an ordinary Python controller: it has no linear form, so it does not run in the compiled
loop (the sweep's ``fast`` backend and ``simulate --backend auto`` run it in the Python loop)
and does not export to C. The formulation, the choices and their measurements are in
``docs/controller-mpc.md``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ballbot.controllers.base import ReferenceSample, controller_torque_limit
from ballbot.controllers.discrete import wrap_angle, zoh
from ballbot.controllers.kind import ControllerKind
from ballbot.controllers.lqr import dlqr
from ballbot.controllers.mpc_qp import (
    SOLVERS,
    STATUS_ERROR,
    QPSolution,
    SolverSettings,
    make_qp,
    status_name,
)
from ballbot.controllers.state_feedback import BRYSON_MAXIMA, reachable_states, torque_scale
from ballbot.errors import BallbotInputError
from ballbot.models.factory import make_plant
from ballbot.models.states import IX, N_X, STATE_NAMES
from ballbot.params import RobotParams
from ballbot.yamlfields import Fields

FALLBACKS = ("shift", "lqr")
"""What acts on a failed solve: the previous plan's next move (then LQR), or the LQR move."""

TERMINAL_WEIGHTS = ("lqr", "stage")
"""Terminal weight P: the discrete LQR's Riccati solution (the infinite tail) or Q."""

DEFAULT_HORIZON = 50
DEFAULT_DT = 0.01
DEFAULT_SLACK_WEIGHTS = (1.0e3, 1.0e4)
"""Default (rho_1, rho_2) of the soft constraints, per unit of the scaled slack."""

DEFAULT_INTEGRAL_BAND = (0.1, math.radians(10.0))
"""Errors beyond which the integrators hold, (position [m], yaw [rad])."""

INTEGRAL_STATES = ("x", "y", "psi")
"""The states whose error the integral action integrates (in this order)."""

YAW_RESOLUTION = 1e-3
"""Yaw change [rad] after which a position box is turned into the new heading frame."""


# --------------------------------------------------------------------------- constraints
@dataclass(frozen=True)
class Constraints:
    """The constraints of a predictive controller (SI; ``None``: none).

    Attributes
    ----------
    tilt_max : float or None
        Soft bound on ``|phi|`` and ``|theta|`` [rad].
    speed_max : float or None
        Soft bound on ``|x_dot|`` and ``|y_dot|`` along the heading axes [m/s].
    position_min, position_max : tuple of float or None
        Soft position box in world axes [m], (x, y) each.
    torque_max : float or None
        Hard bound on each motor torque [N m] (the smaller of this and the controller's torque
        limit acts).
    """

    tilt_max: float | None = None
    speed_max: float | None = None
    position_min: tuple[float, float] | None = None
    position_max: tuple[float, float] | None = None
    torque_max: float | None = None

    @property
    def n_soft(self) -> int:
        """Soft rows per stage."""
        return (2 * (self.tilt_max is not None) + 2 * (self.speed_max is not None)
                + 2 * (self.position_min is not None))

    def soft_names(self) -> tuple[str, ...]:
        """Name of each soft row."""
        out: list[str] = []
        if self.tilt_max is not None:
            out += ["phi", "theta"]
        if self.speed_max is not None:
            out += ["x_dot", "y_dot"]
        if self.position_min is not None:
            out += ["x_world", "y_world"]
        return tuple(out)

    def soft_rows(self, psi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Scaled soft rows over the 10 states in the heading frame of yaw ``psi``.

        Returns
        -------
        C : ndarray, shape (n_s, 10)
        lower, upper : ndarray, shape (n_s,)
            ``lower <= C x <= upper`` (each row divided by its bound, so a slack of 0.1 is
            10 % of it).
        """
        rows, lo, hi = [], [], []
        for name, bound in (("phi", self.tilt_max), ("theta", self.tilt_max),
                            ("x_dot", self.speed_max), ("y_dot", self.speed_max)):
            if bound is None:
                continue
            r = np.zeros(N_X)
            r[IX[name]] = 1.0 / bound
            rows.append(r)
            lo.append(-1.0)
            hi.append(1.0)
        if self.position_min is not None and self.position_max is not None:
            c, s = math.cos(psi), math.sin(psi)
            # world position = Rz(psi) @ heading-frame position
            for k, coeff in enumerate(((c, -s), (s, c))):
                half = 0.5 * (self.position_max[k] - self.position_min[k])
                r = np.zeros(N_X)
                r[IX["x"]], r[IX["y"]] = coeff[0] / half, coeff[1] / half
                rows.append(r)
                lo.append(self.position_min[k] / half)
                hi.append(self.position_max[k] / half)
        C = np.array(rows).reshape(len(rows), N_X)
        return C, np.array(lo, float), np.array(hi, float)

    def soft_pattern(self) -> np.ndarray:
        """Entries of :meth:`soft_rows` that may be nonzero, shape (n_s, 10)."""
        C, _, _ = self.soft_rows(0.0)
        pattern = C != 0.0
        if self.position_min is not None:
            for k in (-2, -1):
                pattern[k, IX["x"]] = pattern[k, IX["y"]] = True
        return pattern

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON (degrees labelled)."""
        return {
            "tilt_max_deg": None if self.tilt_max is None else math.degrees(self.tilt_max),
            "speed_max_m_s": self.speed_max,
            "position_min_m": None if self.position_min is None else list(self.position_min),
            "position_max_m": None if self.position_max is None else list(self.position_max),
            "torque_max_Nm": self.torque_max,
            "hard": ["motor torques"], "soft": list(self.soft_names()),
        }


def parse_constraints(f: Fields) -> Constraints:
    """The constraint fields shared by ``mpc`` and ``nmpc`` (one-line errors)."""
    tilt = f.number("tilt_max_deg", None, positive=True, maximum=89.0, unit="deg") \
        if f.raw("tilt_max_deg", None) is not None else None
    speed = f.number("speed_max", positive=True, unit="m/s") \
        if f.raw("speed_max", None) is not None else None
    pmin = f.vector("position_min", 2, unit="m") if f.raw("position_min", None) is not None \
        else None
    pmax = f.vector("position_max", 2, unit="m") if f.raw("position_max", None) is not None \
        else None
    if (pmin is None) != (pmax is None):
        key = "position_min" if pmin is None else "position_max"
        raise f.error(key, None, "give position_min and position_max together (a box)")
    if pmin is not None and not all(a < b for a, b in zip(pmin, pmax, strict=True)):
        raise f.error("position_max", list(pmax),
                      f"each entry must be > position_min = {list(pmin)} (inconsistent bounds)")
    torque = f.number("torque_max", positive=True, unit="N m") \
        if f.raw("torque_max", None) is not None else None
    return Constraints(tilt_max=None if tilt is None else math.radians(tilt), speed_max=speed,
                       position_min=None if pmin is None else tuple(pmin),
                       position_max=None if pmax is None else tuple(pmax), torque_max=torque)


def parse_solver(f: Fields) -> SolverSettings:
    """The ``solver:`` section (QP solver and its settings) of ``mpc`` and ``nmpc``."""
    g = f.section("solver", {})
    d = SolverSettings()
    out = SolverSettings(
        name=g.string("name", d.name, choices=SOLVERS),
        tolerance=(g.number("tolerance", positive=True, maximum=1.0)
                   if g.raw("tolerance", None) is not None else None),
        max_iter=g.integer("max_iter", d.max_iter, minimum=1, maximum=1_000_000),
        polish=_boolean(g, "polish", d.polish),
        warm_start=_boolean(g, "warm_start", d.warm_start),
        time_limit=g.number("time_limit_ms", 0.0, minimum=0.0, unit="ms") * 1e-3,
    )
    g.finish()
    return out


def _boolean(f: Fields, key: str, default: bool) -> bool:
    value = f.raw(key, default)
    if not isinstance(value, bool):
        raise f.error(key, value, "true or false is required")
    return value


def parse_weights(robot: RobotParams, f: Fields) -> dict[str, Any]:
    """Q, R, the slack weights and the terminal weight (shared by ``mpc`` and ``nmpc``)."""
    kwargs: dict[str, Any] = {}
    if f.has("Q"):
        kwargs["Q"] = np.diag(f.vector("Q", N_X, minimum=0.0))
    if f.has("R"):
        kwargs["R"] = np.diag(f.vector("R", robot.drive.n_actuators, positive=True))
    if f.has("slack_weights"):
        w = f.vector("slack_weights", 2, minimum=0.0)
        if not w[1] > 0.0:
            raise f.error("slack_weights", list(w), "[linear >= 0, quadratic > 0] is required")
        kwargs["slack_weights"] = w
    if f.has("terminal_weight"):
        kwargs["terminal_weight"] = f.string("terminal_weight", choices=TERMINAL_WEIGHTS)
    if f.has("fallback"):
        kwargs["fallback"] = f.string("fallback", choices=FALLBACKS)
    if f.has("preview"):
        kwargs["preview"] = _boolean(f, "preview", True)
    return kwargs


def default_weights(robot: RobotParams, n_u: int) -> tuple[np.ndarray, np.ndarray]:
    """Bryson's rule, as the ``lqr`` kind: ``Q = diag(1 / max^2)``, ``R = I / torque_scale^2``."""
    Q = np.diag([1.0 / BRYSON_MAXIMA[name] ** 2 for name in STATE_NAMES])
    return Q, np.eye(n_u) / torque_scale(robot) ** 2


# --------------------------------------------------------------------------- design
@dataclass(frozen=True, eq=False)
class MPCDesign:
    """A linear MPC designed on a plant's linearisation.

    Attributes
    ----------
    dt : float
        Sample period [s] (the prediction's step too).
    horizon : int
        N, samples predicted.
    controlled : tuple of str
        The states of the prediction model (reachable ones), then the integrators (``w_x``,
        ``w_y``, ``w_psi``) of the integral action.
    keep : ndarray of int
        Indices of the controlled plant states in the 10-state vector.
    integral : ndarray of int
        Indices (in the 10-state vector) of the states whose error is integrated.
    A, B : ndarray
        Zero-order-hold prediction model on ``controlled`` (integrators included).
    Q, R, P : ndarray
        Stage, input and terminal weights.
    K : ndarray, shape (n_u, n)
        Discrete LQR gain with the same weights (the fallback; the unconstrained MPC's move).
    constraints : Constraints
    slack_weights : tuple of float
        (rho_1, rho_2).
    terminal_weight : str
    fallback : str
    preview : bool
    solver : SolverSettings
    integral_band : tuple of float
        (position [m], yaw [rad]).
    model : str
        The plant model linearised.
    """

    dt: float
    horizon: int
    controlled: tuple[str, ...]
    keep: np.ndarray
    integral: np.ndarray
    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    P: np.ndarray
    K: np.ndarray
    constraints: Constraints
    slack_weights: tuple[float, float]
    terminal_weight: str
    fallback: str
    preview: bool
    solver: SolverSettings
    integral_band: tuple[float, float] = DEFAULT_INTEGRAL_BAND
    model: str = "3d"
    kind: str = "mpc"
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON: the prediction model, weights, horizon, constraints, solver."""
        return {
            "kind": self.kind, "sample_time_s": self.dt, "horizon": self.horizon,
            "horizon_s": self.horizon * self.dt, "design_model": self.model,
            "state_order": list(self.controlled),
            "A": self.A, "B": self.B, "Q": self.Q, "R": self.R, "P": self.P,
            "terminal_weight": self.terminal_weight,
            "K_lqr": {"value": self.K, "order": list(self.controlled),
                      "law": "u = -K (x - x_ref): the fallback and the unconstrained MPC's move"},
            "constraints": self.constraints.to_dict(),
            "slack_weights": {"linear": self.slack_weights[0],
                              "quadratic": self.slack_weights[1],
                              "unit": "per unit of slack (a fraction of the bound)"},
            "integral_action": [f"w_{STATE_NAMES[i]}" for i in self.integral],
            "integral_band": {"position_m": self.integral_band[0],
                              "yaw_deg": math.degrees(self.integral_band[1])},
            "fallback": self.fallback, "preview": self.preview,
            "solver": self.solver.to_dict(),
            "runs_in": "the Python loop only (no compiled form, no C export)",
            **{k: v for k, v in self.extra.items() if not k.startswith("_")},
        }


def design_mpc(
    robot: RobotParams,
    plant: Any,
    *,
    dt: float = DEFAULT_DT,
    horizon: int = DEFAULT_HORIZON,
    Q: np.ndarray | None = None,
    R: np.ndarray | None = None,
    Q_integral: tuple[float, float, float] = (0.0, 0.0, 0.0),
    integral_band: tuple[float, float] = DEFAULT_INTEGRAL_BAND,
    constraints: Constraints | None = None,
    slack_weights: tuple[float, float] = DEFAULT_SLACK_WEIGHTS,
    terminal_weight: str = "lqr",
    fallback: str = "shift",
    preview: bool = True,
    solver: SolverSettings | None = None,
    model: str = "3d",
) -> MPCDesign:
    """Design a linear MPC on a plant's linearisation at upright.

    Parameters
    ----------
    robot : RobotParams
    plant : Plant
        Linearised with :func:`ballbot.analysis.linearize.linearize` at upright.
    dt : float
        Sample period [s], > 0.
    horizon : int
        N >= 1.
    Q : ndarray, shape (10, 10), optional
        State weight (default Bryson's rule, as the ``lqr`` kind).
    R : ndarray, shape (n_u, n_u), optional
        Input weight (default ``I / torque_scale^2``).
    Q_integral : tuple of 3 float
        Weights of the integrated errors of x, y [1/(m s)^2] and yaw [1/(rad s)^2]; 0: no
        integrator for that state.
    integral_band : (float, float)
        Errors beyond which the integrators hold ([m], [rad]).
    constraints : Constraints, optional
    slack_weights : (float, float)
        (rho_1, rho_2) >= 0.
    terminal_weight : {"lqr", "stage"}
    fallback : {"shift", "lqr"}
    preview : bool
        Sample the attached reference over the horizon (False: extrapolate the current sample).
    solver : SolverSettings, optional
    model : str
        Name of the plant model (for the record).

    Raises
    ------
    ValueError
        For a horizon < 1, weights of the wrong shape, or a design model the LQR cannot stabilise.
    """
    from ballbot.analysis.linearize import linearize

    if isinstance(horizon, bool) or int(horizon) != horizon or horizon < 1:
        raise ValueError(f"horizon must be an integer >= 1, got {horizon!r}")
    if terminal_weight not in TERMINAL_WEIGHTS:
        raise ValueError(f"terminal_weight must be one of {TERMINAL_WEIGHTS}")
    if fallback not in FALLBACKS:
        raise ValueError(f"fallback must be one of {FALLBACKS}")
    lin = linearize(plant)
    n_u = lin.B.shape[1]
    q_def, r_def = default_weights(robot, n_u)
    Q = q_def if Q is None else np.asarray(Q, float)
    R = r_def if R is None else np.asarray(R, float)
    if Q.shape != (N_X, N_X) or R.shape != (n_u, n_u):
        raise ValueError(f"Q must be 10 x 10 and R {n_u} x {n_u}")
    keep = reachable_states(lin.A, lin.B)
    a, b = zoh(lin.A[np.ix_(keep, keep)], lin.B[keep], dt)
    kept = [STATE_NAMES[i] for i in keep]
    integral = [IX[n] for n, w in zip(INTEGRAL_STATES, Q_integral, strict=True)
                if w > 0.0 and n in kept]
    n_k, n_i = len(keep), len(integral)
    A = np.zeros((n_k + n_i, n_k + n_i))
    A[:n_k, :n_k] = a
    A[n_k:, n_k:] = np.eye(n_i)
    for j, i in enumerate(integral):
        A[n_k + j, kept.index(STATE_NAMES[i])] = dt
    B = np.vstack([b, np.zeros((n_i, n_u))])
    q_int = [w for n, w in zip(INTEGRAL_STATES, Q_integral, strict=True) if w > 0.0 and n in kept]
    Qa = np.zeros((n_k + n_i, n_k + n_i))
    Qa[:n_k, :n_k] = Q[np.ix_(keep, keep)]
    Qa[n_k:, n_k:] = np.diag(q_int)
    K, S, _ = dlqr(A, B, Qa, R)
    P = S if terminal_weight == "lqr" else Qa
    return MPCDesign(
        dt=float(dt), horizon=int(horizon),
        controlled=tuple(kept) + tuple(f"w_{STATE_NAMES[i]}" for i in integral),
        keep=np.asarray(keep), integral=np.asarray(integral, dtype=int), A=A, B=B, Q=Qa, R=R,
        P=P, K=K, constraints=constraints or Constraints(), slack_weights=tuple(slack_weights),
        terminal_weight=terminal_weight, fallback=fallback, preview=bool(preview),
        solver=solver or SolverSettings(), integral_band=tuple(integral_band), model=model,
    )


# --------------------------------------------------------------------------- the controllers
def heading_frame(x: np.ndarray, refs: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The state and the reference states turned into the heading frame of the measured yaw.

    Parameters
    ----------
    x : ndarray, shape (10,)
        Measured state (world axes).
    refs : ndarray, shape (M, 10)
        Reference states over the horizon (world axes).

    Returns
    -------
    x_h : ndarray, shape (10,)
        Position and velocity turned by ``Rz(psi)^T``; yaw 0.
    refs_h : ndarray, shape (M, 10)
        The same turn; yaw ``wrap(psi_ref,0 - psi) + (psi_ref,j - psi_ref,0)``.
    psi : float
        The measured yaw [rad].
    """
    psi = float(x[IX["psi"]])
    c, s = math.cos(psi), math.sin(psi)
    rot = np.array([[c, s], [-s, c]])  # Rz(psi)^T
    x_h = np.array(x, dtype=float)
    refs_h = np.array(refs, dtype=float)
    for i, j in ((IX["x"], IX["y"]), (IX["x_dot"], IX["y_dot"])):
        x_h[[i, j]] = rot @ x_h[[i, j]]
        refs_h[:, [i, j]] = refs_h[:, [i, j]] @ rot.T
    ip = IX["psi"]
    x_h[ip] = 0.0
    yaw_ref = refs_h[:, ip]
    refs_h[:, ip] = wrap_angle(yaw_ref[0] - psi) + (yaw_ref - yaw_ref[0])
    return x_h, refs_h, psi


def _reference_state(sample: ReferenceSample) -> np.ndarray:
    out = np.zeros(N_X)
    out[IX["x"]], out[IX["y"]] = np.asarray(sample.position, float).reshape(2)
    out[IX["x_dot"]], out[IX["y_dot"]] = np.asarray(sample.velocity, float).reshape(2)
    out[IX["psi"]] = float(sample.yaw)
    out[IX["psi_dot"]] = float(sample.yaw_rate)
    return out


class PredictiveController:
    """What the linear and the nonlinear MPC share: preview, heading frame, fallback, signals.

    Subclasses implement :meth:`_plan` (one solve) and set ``design``, ``dt``, ``n_outputs``,
    ``name`` and ``torque_limit``.
    """

    design: Any
    dt: float
    n_outputs: int
    name: str
    torque_limit: float
    horizon: int

    def _init_common(self, fallback_gain: np.ndarray, coordinates: np.ndarray) -> None:
        self._reference: Any = None
        self._K = np.asarray(fallback_gain, dtype=float)
        self._coords = coordinates  # plant states of the prediction (in order)
        self._bound = float(min(self.torque_limit, self.design.constraints.torque_max or math.inf))
        self.reset()

    # -- reference preview ---------------------------------------------------------------------

    def attach_reference(self, reference: Any) -> None:
        """The reference whose future the controller previews (``reference.sample(t)``).

        :func:`ballbot.scenarios.run_scenario` attaches the scenario's; a direct caller of
        :func:`ballbot.simulation.simulate` attaches the one it passes. Without one (or with
        ``preview: false``) the current sample is extrapolated at its velocity.
        """
        self._reference = reference

    def _preview(self, t: float, sample: ReferenceSample) -> np.ndarray:
        """Reference states at ``t + j dt``, j = 0..N, shape (N + 1, 10), world axes."""
        N, dt = self.horizon, self.dt
        now = _reference_state(sample)
        ref = self._reference if self.design.preview else None
        if ref is not None:
            cache = self._preview_cache
            if cache is not None and abs(t - cache[0] - dt) <= 1e-9 * max(1.0, abs(t)):
                out = np.vstack([cache[1][1:], _reference_state(ref.sample(t + N * dt))])
            else:
                out = np.array([_reference_state(ref.sample(t + j * dt)) for j in range(N + 1)])
            if np.allclose(out[0], now, rtol=0.0, atol=1e-9):
                self._preview_cache = (t, out)
                return out
            self._preview_cache = None  # not the reference being run: extrapolate instead
        steps = np.arange(N + 1)[:, None] * dt
        out = np.repeat(now[None, :], N + 1, axis=0)
        for p, v in (("x", "x_dot"), ("y", "y_dot"), ("psi", "psi_dot")):
            out[:, IX[p]] = now[IX[p]] + now[IX[v]] * steps[:, 0]
        return out

    # -- the step ---------------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the plan, the integrators, the statistics and the warm start."""
        self._plan_u: np.ndarray | None = None
        self._plan_age = 0
        self._preview_cache: tuple[float, np.ndarray] | None = None
        self._w = np.zeros(len(self.design.integral))
        self._signals: dict[str, float] = {}
        self._samples = 0
        self._fallbacks = 0
        self._first_fallback: tuple[float, int] | None = None
        self._reset_solver()

    def _reset_solver(self) -> None:
        ...

    def _plan(self, x_h: np.ndarray, refs_h: np.ndarray, psi: float,
              w_h: np.ndarray) -> tuple[QPSolution, dict[str, float]]:
        raise NotImplementedError

    def _integrals_heading(self, psi: float) -> np.ndarray:
        """The integrators turned into the heading frame (x, y as a horizontal vector)."""
        w = self._w.copy()
        idx = list(self.design.integral)
        if IX["x"] in idx and IX["y"] in idx:
            i, j = idx.index(IX["x"]), idx.index(IX["y"])
            c, s = math.cos(psi), math.sin(psi)
            w[i], w[j] = c * self._w[i] + s * self._w[j], -s * self._w[i] + c * self._w[j]
        return w

    def _advance_integrals(self, x: np.ndarray, sample: ReferenceSample) -> None:
        if not self._w.size:
            return
        ref = _reference_state(sample)
        band_p, band_y = self.design.integral_band
        for j, i in enumerate(self.design.integral):
            e = x[i] - ref[i]
            if i == IX["psi"]:
                e, band = wrap_angle(e), band_y
            else:
                band = band_p
            if abs(e) <= band:
                self._w[j] += self.dt * e

    def step(self, t: float, measurement: np.ndarray, reference: ReferenceSample) -> np.ndarray:
        """Motor torques [N m], shape (n_outputs,): the first move of the plan (or the fallback).

        Parameters
        ----------
        t : float
            Sample time [s].
        measurement : ndarray, shape (10,)
        reference : ReferenceSample
        """
        start = time.perf_counter()
        x = np.asarray(measurement, dtype=float)
        refs = self._preview(t, reference)
        x_h, refs_h, psi = heading_frame(x, refs)
        w_h = self._integrals_heading(psi)
        try:
            sol, extra = self._plan(x_h, refs_h, psi, w_h)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):
            sol, extra = None, {}
        self._samples += 1
        fallback = sol is None or not sol.usable
        if not fallback:
            u = sol.u[0].copy()
            self._plan_u, self._plan_age = sol.u.copy(), 0
        else:
            u = self._fallback_move(x_h, refs_h, w_h)
            self._fallbacks += 1
            if self._first_fallback is None:
                self._first_fallback = (t, STATUS_ERROR if sol is None else sol.status)
        u = np.clip(u, -self._bound, self._bound)
        self._advance_integrals(x, reference)
        status = STATUS_ERROR if sol is None else sol.status
        s_max = (float(np.max(sol.s)) if sol is not None and sol.usable and sol.s.size else 0.0)
        self._signals = {
            "mpc_status": float(status),
            "mpc_fallback": float(fallback),
            "mpc_iterations": float(0 if sol is None else sol.iterations),
            "mpc_solve_time": float(math.nan if sol is None else sol.solve_time),
            "mpc_active_constraints": float(0 if sol is None else sol.active),
            "mpc_slack_max": max(0.0, s_max),
            "mpc_cost": float(math.nan if sol is None or not sol.usable else sol.cost),
            **extra,
        }
        self._signals["mpc_step_time"] = time.perf_counter() - start
        return u

    def _fallback_move(self, x_h: np.ndarray, refs_h: np.ndarray, w_h: np.ndarray) -> np.ndarray:
        if self.design.fallback == "shift" and self._plan_u is not None:
            self._plan_age += 1
            if self._plan_age < self._plan_u.shape[0]:
                return self._plan_u[self._plan_age].copy()
        err = np.concatenate([(x_h - refs_h[0])[self._coords], w_h])
        return -self._K @ err

    # -- records -------------------------------------------------------------------------------

    def signals(self) -> dict[str, float]:
        """Solver statistics of the last sample (see :meth:`signal_units`)."""
        return dict(self._signals)

    def signal_units(self) -> dict[str, str]:
        """Units of the signals: status code, flag, counts, seconds."""
        units = {"mpc_status": "1", "mpc_fallback": "1", "mpc_iterations": "1",
                 "mpc_solve_time": "s", "mpc_step_time": "s", "mpc_active_constraints": "1",
                 "mpc_slack_max": "1", "mpc_cost": "1"}
        units.update(self._extra_units())
        return units

    def _extra_units(self) -> dict[str, str]:
        return {}

    def run_notes(self) -> list[str]:
        """What the run's reason should say about this controller (empty if nothing)."""
        if not self._fallbacks:
            return []
        t, status = self._first_fallback or (math.nan, STATUS_ERROR)
        what = status_name(status)
        how = ("the previous plan, then the LQR move" if self.design.fallback == "shift"
               else "the LQR move")
        return [f"{self.name}: {self._fallbacks} of {self._samples} samples fell back to {how} "
                f"(first at t = {t:.6g} s: {what})"]


class MPCController(PredictiveController):
    """Linear MPC (implements ``Controller``); see the module docstring.

    Parameters
    ----------
    design : MPCDesign
    robot : RobotParams, optional
        Gives the default torque limit.
    torque_limit : float, optional
        Largest |motor torque| [N m] (a hard constraint of the QP); ``inf`` for none.
    """

    def __init__(self, design: MPCDesign, robot: RobotParams | None = None, *,
                 torque_limit: float | None = None) -> None:
        self.design = design
        self.dt = design.dt
        self.horizon = design.horizon
        self.n_outputs = design.B.shape[1]
        self.name = design.kind
        self.torque_limit = controller_torque_limit(robot, torque_limit)
        c = design.constraints
        n_k = len(design.keep)
        n = design.A.shape[0]
        pattern = c.soft_pattern()
        soft_pattern = np.zeros((pattern.shape[0], n), bool)
        soft_pattern[:, :n_k] = pattern[:, design.keep]
        bound = min(self.torque_limit, c.torque_max or math.inf)
        self._qp = make_qp(
            design.solver, n_x=n, n_u=self.n_outputs, horizon=design.horizon, Q=design.Q,
            R=design.R,
            P=design.P, a_pattern=design.A != 0.0, b_pattern=design.B != 0.0,
            soft_pattern=soft_pattern, u_lower=np.full(self.n_outputs, -bound),
            u_upper=np.full(self.n_outputs, bound), slack_linear=design.slack_weights[0],
            slack_quadratic=design.slack_weights[1], kind=design.kind,
        )
        self._qp.set_dynamics(design.A, design.B)
        self._soft_psi: float | None = None
        self._init_common(design.K, design.keep)
        self._set_soft_rows(0.0)
        self._qp.prepare()  # the condensing happens here, not in the first sample

    @property
    def qp_sizes(self) -> dict[str, int]:
        """Variables, rows and nonzeros of the QP."""
        return self._qp.sizes

    def _reset_solver(self) -> None:
        self._qp.reset()

    def _set_soft_rows(self, psi: float) -> None:
        d = self.design
        if not d.constraints.n_soft:
            return
        C, _, _ = d.constraints.soft_rows(psi)
        Ca = np.zeros((C.shape[0], d.A.shape[0]))
        Ca[:, :len(d.keep)] = C[:, d.keep]
        self._qp.set_soft_rows(Ca)
        self._soft_psi = psi

    def _plan(self, x_h: np.ndarray, refs_h: np.ndarray, psi: float,
              w_h: np.ndarray) -> tuple[QPSolution, dict[str, float]]:
        d = self.design
        keep, n_i, N = d.keep, len(d.integral), d.horizon
        c = d.constraints
        lower = upper = None
        if c.n_soft:
            _, lower, upper = c.soft_rows(psi)
            # the rows depend on the yaw only through a position box
            # (turned again once the yaw has moved by YAW_RESOLUTION: each turn re-condenses)
            if self._soft_psi is None or (c.position_min is not None
                                          and abs(psi - self._soft_psi) > YAW_RESOLUTION):
                self._set_soft_rows(psi)
        x0 = np.concatenate([x_h[keep], w_h])
        ref = np.zeros((N + 1, x0.size))
        ref[:, :len(keep)] = refs_h[:, keep]
        affine = None
        if n_i:
            affine = np.zeros((N, x0.size))
            affine[:, len(keep):] = -d.dt * refs_h[:N][:, d.integral]
        sol = self._qp.solve(x0, ref, affine=affine, soft_lower=lower, soft_upper=upper)
        return sol, {}


# --------------------------------------------------------------------------- registry
def _parse(robot: RobotParams, f: Fields) -> dict[str, Any]:
    kwargs = parse_weights(robot, f)
    if f.has("horizon"):
        kwargs["horizon"] = f.integer("horizon", minimum=1, maximum=2000)
    if f.has("Q_integral"):
        kwargs["Q_integral"] = f.vector("Q_integral", 3, minimum=0.0)
    if f.has("integral_band"):
        band = f.vector("integral_band", 2, positive=True)
        kwargs["integral_band"] = (band[0], math.radians(band[1]))
    kwargs["constraints"] = parse_constraints(f)
    kwargs["solver"] = parse_solver(f)
    return kwargs


def _design(robot: RobotParams, model: str, kw: dict[str, Any], dt: float) -> Any:
    try:
        return design_mpc(robot, make_plant(robot, model), dt=dt, model=model, **kw)
    except ValueError as exc:
        if isinstance(exc, BallbotInputError):
            raise
        raise BallbotInputError(f"mpc: {exc}") from None


def _build(design: Any, robot: RobotParams, torque_limit: float | None) -> Any:
    return MPCController(design, robot, torque_limit=torque_limit)


KINDS = (ControllerKind(
    "mpc",
    "linear MPC: QP on the linearisation (DAQP; OSQP for long horizons), hard torque and "
    "soft tilt/speed/position limits, preview, integral action; Python loop only (no "
    "compiled form or C export)",
    _parse, _design, _build, default_dt=DEFAULT_DT, design_model="3d"),)
"""The kinds this module adds to :data:`ballbot.controllers.registry.CONTROLLERS`."""
