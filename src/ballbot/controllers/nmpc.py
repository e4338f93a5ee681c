"""Nonlinear MPC on the 3D model: multiple shooting, real-time iteration or converged SQP.

The prediction model is the package's 3D model, its generated code evaluated on CasADi symbols
(:func:`ballbot.models.casadi_model.casadi_dynamics`: the same SymPy expressions the simulator
integrates), discretised by RK4 over the sample period with the torques held (``rk4_steps``
steps per sample). The optimal control problem is that of the linear MPC
(:mod:`ballbot.controllers.mpc`: tracking cost, LQR terminal weight, hard torque bounds, soft
tilt, speed and position bounds, in the heading frame) with the nonlinear dynamics
``x_{k+1} = F(x_k, u_k)`` at every shooting node.

Multiple shooting with sequential quadratic programming (Gauss-Newton: the cost is already
quadratic, the constraints besides the dynamics linear, so the QP of an iteration is the exact
linearisation). At each iterate ``(x_k, u_k)`` (the nodes, each its own starting point) CasADi
evaluates ``F`` and its Jacobians ``A_k, B_k`` over the horizon in one mapped call; the QP on
``x_{k+1} = A_k x_k + B_k u_k + (F(x_k, u_k) - A_k x_k - B_k u_k)`` is condensed and solved as
the linear MPC's (:mod:`ballbot.controllers.mpc_qp`), and its solution is the next iterate
(full steps).

* ``variant: rti`` (real-time iteration, Diehl et al. 2005): one SQP iteration per sample from
  the previous solution shifted one sample, so the work per sample is bounded (one
  linearisation, one QP).
* ``variant: converged``: iterate until the largest change of the planned torques is below
  ``sqp_tolerance`` (or ``sqp_max_iter``): the reference the RTI approximates.

The first sample starts from the LQR's closed-loop rollout through ``F``. A failed QP (or a
non-finite model evaluation) makes the controller fall back as the linear MPC does. There is no
integral action here. Like ``mpc`` it runs in the Python loop only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ballbot.controllers.base import controller_torque_limit
from ballbot.controllers.kind import ControllerKind
from ballbot.controllers.lqr import dlqr
from ballbot.controllers.mpc import (
    DEFAULT_SLACK_WEIGHTS,
    Constraints,
    MPCDesign,
    PredictiveController,
    default_weights,
    parse_constraints,
    parse_solver,
    parse_weights,
)
from ballbot.controllers.mpc_qp import QPSolution, SolverSettings, make_qp, require
from ballbot.controllers.state_feedback import reachable_states
from ballbot.errors import BallbotInputError
from ballbot.models.factory import make_plant
from ballbot.models.states import N_X, STATE_NAMES
from ballbot.params import RobotParams
from ballbot.yamlfields import Fields

VARIANTS = ("rti", "converged")
"""``rti``: one SQP iteration per sample; ``converged``: iterate to convergence."""

DEFAULT_HORIZON = 25
DEFAULT_DT = 0.02


@dataclass(frozen=True, eq=False)
class NMPCOptions:
    """The nonlinear MPC's own settings.

    Attributes
    ----------
    variant : {"rti", "converged"}
    sqp_max_iter : int
        Iterations of the converged variant, at most.
    sqp_tolerance : float
        Largest change of the planned torques that counts as converged [N m].
    rk4_steps : int
        RK4 steps per sample of the prediction.
    """

    variant: str = "rti"
    sqp_max_iter: int = 20
    sqp_tolerance: float = 1e-4
    rk4_steps: int = 1

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON."""
        return {"variant": self.variant, "sqp_max_iter": self.sqp_max_iter,
                "sqp_tolerance_Nm": self.sqp_tolerance, "rk4_steps": self.rk4_steps,
                "shooting": "multiple shooting, condensed QP per SQP iteration",
                "model": "3d, the generated equations evaluated by CasADi"}


def design_nmpc(
    robot: RobotParams,
    plant: Any,
    *,
    dt: float = DEFAULT_DT,
    horizon: int = DEFAULT_HORIZON,
    Q: np.ndarray | None = None,
    R: np.ndarray | None = None,
    constraints: Constraints | None = None,
    slack_weights: tuple[float, float] = DEFAULT_SLACK_WEIGHTS,
    terminal_weight: str = "lqr",
    fallback: str = "shift",
    preview: bool = True,
    solver: SolverSettings | None = None,
    options: NMPCOptions | None = None,
    model: str = "3d",
) -> MPCDesign:
    """Design a nonlinear MPC (the weights, terminal weight and fallback gain on the
    linearisation at upright, as :func:`ballbot.controllers.mpc.design_mpc`).

    The returned design's ``A``, ``B`` are the zero-order-hold linearisation at upright on all
    10 states (the NMPC predicts with the nonlinear model; these are for the record, the
    terminal weight and the fallback); ``extra["nmpc"]`` holds the :class:`NMPCOptions`.

    Raises
    ------
    ValueError
        For a plant that is not the 3D model, a horizon < 1, or weights of the wrong shape.
    """
    from ballbot.analysis.linearize import linearize
    from ballbot.controllers.discrete import zoh

    if getattr(getattr(plant, "options", None), "n_x", None) != N_X:
        raise ValueError("the nonlinear MPC predicts with the 3D model: use model 3d")
    if isinstance(horizon, bool) or int(horizon) != horizon or horizon < 1:
        raise ValueError(f"horizon must be an integer >= 1, got {horizon!r}")
    options = options or NMPCOptions()
    lin = linearize(plant)
    n_u = lin.B.shape[1]
    q_def, r_def = default_weights(robot, n_u)
    Q = q_def if Q is None else np.asarray(Q, float)
    R = r_def if R is None else np.asarray(R, float)
    if Q.shape != (N_X, N_X) or R.shape != (n_u, n_u):
        raise ValueError(f"Q must be 10 x 10 and R {n_u} x {n_u}")
    keep = reachable_states(lin.A, lin.B)
    a, b = zoh(lin.A, lin.B, dt)
    Qk = np.zeros_like(Q)
    Qk[np.ix_(keep, keep)] = Q[np.ix_(keep, keep)]  # unreachable states (yaw of a mouse ball)
    k_small, s_small, _ = dlqr(a[np.ix_(keep, keep)], b[keep], Q[np.ix_(keep, keep)], R)
    K = np.zeros((n_u, N_X))
    K[:, keep] = k_small
    S = np.zeros((N_X, N_X))
    S[np.ix_(keep, keep)] = s_small
    return MPCDesign(
        dt=float(dt), horizon=int(horizon), controlled=STATE_NAMES, keep=np.arange(N_X),
        integral=np.zeros(0, dtype=int), A=a, B=b, Q=Qk, R=R,
        P=S if terminal_weight == "lqr" else Qk, K=K, constraints=constraints or Constraints(),
        slack_weights=tuple(slack_weights), terminal_weight=terminal_weight, fallback=fallback,
        preview=bool(preview), solver=solver or SolverSettings(), model=model, kind="nmpc",
        extra={"nmpc": options.to_dict(), "_options": options},
    )


class NMPCController(PredictiveController):
    """Nonlinear MPC (implements ``Controller``); see the module docstring.

    Parameters
    ----------
    design : MPCDesign
        From :func:`design_nmpc`.
    robot : RobotParams
        The robot the prediction model is built for.
    torque_limit : float, optional
        Largest |motor torque| [N m] (hard); ``inf`` for none.
    """

    def __init__(self, design: MPCDesign, robot: RobotParams, *,
                 torque_limit: float | None = None) -> None:
        ca = require("casadi", "nmpc")
        from ballbot.models.casadi_model import casadi_dynamics, rk4_step

        self.design = design
        self.options: NMPCOptions = design.extra["_options"]
        self.dt = design.dt
        self.horizon = design.horizon
        self.n_outputs = design.B.shape[1]
        self.name = "nmpc"
        self.torque_limit = controller_torque_limit(robot, torque_limit)
        plant = make_plant(robot, "3d")
        step = rk4_step(casadi_dynamics(plant, ca), ca, design.dt, self.options.rk4_steps)
        self._step_one = step
        self._step_map = step.map(design.horizon)
        c = design.constraints
        bound = min(self.torque_limit, c.torque_max or math.inf)
        self._qp = make_qp(
            design.solver, n_x=N_X, n_u=self.n_outputs, horizon=design.horizon, Q=design.Q,
            R=design.R, P=design.P, a_pattern=np.ones((N_X, N_X), bool),
            b_pattern=np.ones((N_X, self.n_outputs), bool), soft_pattern=c.soft_pattern(),
            u_lower=np.full(self.n_outputs, -bound), u_upper=np.full(self.n_outputs, bound),
            slack_linear=design.slack_weights[0], slack_quadratic=design.slack_weights[1],
            kind="nmpc",
        )
        self._init_common(design.K, np.arange(N_X))
        if c.n_soft:
            self._qp.set_soft_rows(c.soft_rows(0.0)[0])

    def _reset_solver(self) -> None:
        self._qp.reset()
        self._X: np.ndarray | None = None
        self._U: np.ndarray | None = None

    def _extra_units(self) -> dict[str, str]:
        return {"mpc_sqp_iterations": "1", "mpc_defect_max": "1"}

    def _rollout(self, x0: np.ndarray, refs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The LQR's closed loop through the model: the first sample's initial guess."""
        N = self.horizon
        X = np.zeros((N + 1, N_X))
        U = np.zeros((N, self.n_outputs))
        X[0] = x0
        for k in range(N):
            U[k] = np.clip(-self._K @ (X[k] - refs[k]), -self._bound, self._bound)
            X[k + 1] = np.asarray(self._step_one(X[k], U[k])[0]).ravel()
        return X, U

    def _plan(self, x_h: np.ndarray, refs_h: np.ndarray, psi: float,
              w_h: np.ndarray) -> tuple[QPSolution, dict[str, float]]:
        c = self.design.constraints
        lower = upper = None
        if c.n_soft:
            C, lower, upper = c.soft_rows(psi)
            if c.position_min is not None:
                self._qp.set_soft_rows(C)
        if self._X is None or self._U is None:
            X, U = self._rollout(x_h, refs_h)
        else:  # shift the previous solution one sample: the real-time iteration's guess
            X = np.vstack([self._X[1:], self._X[-1:]])
            U = np.vstack([self._U[1:], self._U[-1:]])
        X[0] = x_h
        iters = 1 if self.options.variant == "rti" else self.options.sqp_max_iter
        sol: QPSolution | None = None
        total_iter, total_time, done = 0, 0.0, 0
        defect = math.nan
        for _ in range(iters):
            xn, A, B = self._step_map(X[:-1].T, U.T)
            xn = np.asarray(xn).T                                      # (N, 10)
            A = np.asarray(A).reshape(N_X, self.horizon, N_X).transpose(1, 0, 2)
            B = np.asarray(B).reshape(N_X, self.horizon, self.n_outputs).transpose(1, 0, 2)
            if not (np.all(np.isfinite(xn)) and np.all(np.isfinite(A))):
                raise ArithmeticError("non-finite prediction")
            defect = float(np.max(np.abs(xn - X[1:])))
            affine = xn - np.einsum("kij,kj->ki", A, X[:-1]) - np.einsum("kij,kj->ki", B, U)
            self._qp.set_dynamics(A, B)
            sol = self._qp.solve(x_h, refs_h, affine=affine, soft_lower=lower,
                                 soft_upper=upper, warm=False)
            total_iter += sol.iterations
            total_time += sol.solve_time
            done += 1
            if not sol.usable:
                break
            change = float(np.max(np.abs(sol.u - U)))
            X, U = sol.x, sol.u
            if self.options.variant == "converged" and change < self.options.sqp_tolerance:
                break
        assert sol is not None
        if sol.usable:
            self._X, self._U = X, U
        else:
            self._X = self._U = None
        sol = QPSolution(status=sol.status, usable=sol.usable, iterations=total_iter,
                         solve_time=total_time, cost=sol.cost, x=sol.x, u=sol.u, s=sol.s,
                         active=sol.active)
        return sol, {"mpc_sqp_iterations": float(done), "mpc_defect_max": defect}


# --------------------------------------------------------------------------- registry
def _parse(robot: RobotParams, f: Fields) -> dict[str, Any]:
    kwargs = parse_weights(robot, f)
    if f.has("horizon"):
        kwargs["horizon"] = f.integer("horizon", minimum=1, maximum=500)
    d = NMPCOptions()
    kwargs["options"] = NMPCOptions(
        variant=f.string("variant", d.variant, choices=VARIANTS),
        sqp_max_iter=f.integer("sqp_max_iter", d.sqp_max_iter, minimum=1, maximum=1000),
        sqp_tolerance=f.number("sqp_tolerance", d.sqp_tolerance, positive=True, unit="N m"),
        rk4_steps=f.integer("rk4_steps", d.rk4_steps, minimum=1, maximum=100),
    )
    kwargs["constraints"] = parse_constraints(f)
    kwargs["solver"] = parse_solver(f)
    return kwargs


def _design(robot: RobotParams, model: str, kw: dict[str, Any], dt: float) -> Any:
    require("casadi", "nmpc")
    try:
        return design_nmpc(robot, make_plant(robot, model), dt=dt, model=model, **kw)
    except ValueError as exc:
        if isinstance(exc, BallbotInputError):
            raise
        raise BallbotInputError(f"nmpc: {exc}") from None


def _build(design: Any, robot: RobotParams, torque_limit: float | None) -> Any:
    return NMPCController(design, robot, torque_limit=torque_limit)


KINDS = (ControllerKind(
    "nmpc",
    "nonlinear MPC on the 3D model (CasADi), multiple shooting, real-time iteration or "
    "converged SQP; Python loop only (no compiled form or C export)",
    _parse, _design, _build, default_dt=DEFAULT_DT, design_model="3d"),)
"""The kinds this module adds to :data:`ballbot.controllers.registry.CONTROLLERS`."""
