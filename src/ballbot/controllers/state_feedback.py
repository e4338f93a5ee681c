"""LQR on the full linearization: the natural baseline controller for any plant.

The design linearizes the plant at upright, drops the states that no input can reach (for
example yaw under a mouse-ball drive, which exerts no vertical torque), discretizes the rest with
a zero-order hold at the sample period and solves the discrete LQR problem, so the gain accounts
for sampling. Default weights follow Bryson's rule with the maxima of :data:`BRYSON_MAXIMA`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ballbot.controllers.base import ReferenceSample
from ballbot.controllers.discrete import zoh
from ballbot.controllers.lqr import dlqr
from ballbot.controllers.lti import (
    N_R,
    LinearController,
    LinearLawController,
    reference_selector,
)
from ballbot.models.states import IX, N_X, STATE_NAMES
from ballbot.params import RobotParams

BRYSON_MAXIMA: dict[str, float] = {
    "x": 0.5, "y": 0.5, "phi": np.radians(5.0), "theta": np.radians(5.0), "psi": np.radians(10.0),
    "x_dot": 0.5, "y_dot": 0.5, "phi_dot": 0.5, "theta_dot": 0.5, "psi_dot": 0.5,
}
"""Acceptable excursion of each state (SI) for the default Q = diag(1 / max^2)."""


def reference_state(reference: ReferenceSample) -> np.ndarray:
    """The 10-state operating point a reference asks for: position, yaw and their rates."""
    x = np.zeros(len(STATE_NAMES))
    x[IX["x"]], x[IX["y"]] = reference.position
    x[IX["x_dot"]], x[IX["y_dot"]] = reference.velocity
    x[IX["psi"]] = reference.yaw
    x[IX["psi_dot"]] = reference.yaw_rate
    return x


def torque_scale(robot: RobotParams) -> float:
    """A motor torque of the size that balancing needs [N m], for Bryson's input weight.

    Total weight times the ball radius, shared by the actuators and scaled to the actuator's
    radius: the torque that holds the whole robot against a ball torque of m g r_k.
    """
    r_a = getattr(robot.drive, "actuator_radius", robot.ball.radius)
    return robot.total_mass * robot.gravity * r_a / robot.drive.n_actuators


def reachable_states(A: np.ndarray, B: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Indices of the states that some input reaches (nonzero rows of the controllability matrix).

    A state whose row is zero is structurally decoupled from every input (e.g. yaw under a
    mouse-ball drive); dropping it leaves a design model the LQR can solve.
    """
    n = A.shape[0]
    blocks = [B]
    for _ in range(n - 1):
        blocks.append(A @ blocks[-1])
    ctrb = np.hstack(blocks)
    scale = np.max(np.abs(ctrb), axis=1)
    return np.flatnonzero(scale > tol * max(1.0, float(np.max(scale))))


@dataclass(frozen=True, eq=False)
class FullStateLQRDesign:
    """A discrete LQR designed on the plant's linearization.

    Attributes
    ----------
    K : ndarray, shape (n_u, 10)
        Gain on the full state error (zero columns for the dropped states); u = u0 - K (x - x_ref).
    state_names : tuple of str
        Column order of K.
    controlled : tuple of str
        States kept in the design model.
    Q, R : ndarray
        Weights on the kept states and the inputs.
    dt : float
        Sample period [s].
    eigenvalues_discrete : ndarray
        Closed-loop eigenvalues of the discretized design model (inside the unit circle).
    eigenvalues_continuous : ndarray
        Their continuous equivalents log(z) / dt [1/s].
    u0 : ndarray
        Operating input.
    """

    K: np.ndarray
    state_names: tuple[str, ...]
    controlled: tuple[str, ...]
    Q: np.ndarray
    R: np.ndarray
    dt: float
    eigenvalues_discrete: np.ndarray
    eigenvalues_continuous: np.ndarray
    u0: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON."""
        return {
            "K": self.K, "state_order": list(self.state_names), "controlled_states":
            list(self.controlled), "Q_diagonal": np.diag(self.Q), "R_diagonal": np.diag(self.R),
            "sample_time_s": self.dt,
            "closed_loop_eigenvalues_discrete": self.eigenvalues_discrete,
            "closed_loop_eigenvalues_continuous_per_s": self.eigenvalues_continuous,
        }


def design_full_lqr(
    robot: RobotParams,
    plant: Any,
    *,
    dt: float = 0.01,
    Q: np.ndarray | None = None,
    R: np.ndarray | None = None,
) -> FullStateLQRDesign:
    """Design a discrete LQR on the plant's linearization at upright.

    Parameters
    ----------
    robot : RobotParams
    plant : Plant
        Any plant with ``linearize()`` (or one that :func:`ballbot.analysis.linearize.linearize`
        can difference).
    dt : float
        Sample period [s].
    Q : ndarray, shape (10, 10), optional
        State weight on the full state (rows of dropped states are ignored); default Bryson's rule.
    R : ndarray, shape (n_u, n_u), optional
        Input weight; default ``I / torque_scale(robot)^2``.
    """
    from ballbot.analysis.linearize import linearize

    lin = linearize(plant)
    keep = reachable_states(lin.A, lin.B)
    n_u = lin.B.shape[1]
    if Q is None:
        Q = np.diag([1.0 / BRYSON_MAXIMA[name] ** 2 for name in STATE_NAMES])
    if R is None:
        R = np.eye(n_u) / torque_scale(robot) ** 2
    Q = np.asarray(Q, dtype=float)
    R = np.asarray(R, dtype=float)
    if Q.shape != (len(STATE_NAMES),) * 2 or R.shape != (n_u, n_u):
        raise ValueError(f"Q must be 10 x 10 and R {n_u} x {n_u}")
    a, b = lin.A[np.ix_(keep, keep)], lin.B[keep]
    ad, bd = zoh(a, b, dt)
    q = Q[np.ix_(keep, keep)]
    k_small, _, e = dlqr(ad, bd, q, R)
    K = np.zeros((n_u, len(STATE_NAMES)))
    K[:, keep] = k_small
    return FullStateLQRDesign(
        K=K, state_names=STATE_NAMES, controlled=tuple(STATE_NAMES[i] for i in keep), Q=q, R=R,
        dt=dt, eigenvalues_discrete=e, eigenvalues_continuous=np.log(e.astype(complex)) / dt,
        u0=np.asarray(lin.u0, dtype=float),
    )


def lqr_linear_form(design: FullStateLQRDesign, *,
                    torque_limit: float = math.inf) -> LinearController:
    """The full-state LQR as the LTI law's matrices: ``u = u0 - K Rz(psi)^T (x - x_ref(r))``.

    Static (no controller state), ``yaw_frame`` on: the horizontal position and velocity errors
    are turned into the heading frame, so a gain designed at psi = 0 applies at any yaw (the
    dynamics are invariant under a rotation about the vertical, and the drive torques act in body
    axes).

    Parameters
    ----------
    design : FullStateLQRDesign
    torque_limit : float
        Largest |motor torque| [N m] (``inf``: none).
    """
    k = np.asarray(design.K, dtype=float)
    n_u = k.shape[0]
    d = np.hstack([-k, k @ reference_selector()])
    return LinearController(
        dt=float(design.dt), A=np.zeros((0, 0)), B=np.zeros((0, N_X + N_R)),
        C=np.zeros((n_u, 0)), D=d, u0=np.asarray(design.u0, dtype=float),
        u_max=np.full(n_u, float(torque_limit)), A_delta=np.zeros((0, 0)), yaw_frame=True,
        name="lqr",
    )


class FullStateLQRController(LinearLawController):
    """u = u0 - K e, e the state error in the yaw frame, clipped to the torque limit.

    The LTI law (:mod:`ballbot.controllers.lti`) on :func:`lqr_linear_form`'s matrices.

    Parameters
    ----------
    design : FullStateLQRDesign
    torque_limit : float, optional
        Largest |motor torque| [N m] (None: none).
    """

    def __init__(self, design: FullStateLQRDesign, *, torque_limit: float | None = None) -> None:
        limit = math.inf if torque_limit is None else float(torque_limit)
        super().__init__(lqr_linear_form(design, torque_limit=limit), design=design)
