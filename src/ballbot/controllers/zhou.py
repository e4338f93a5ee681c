"""Zhou & Hong's multi-loop controller: an LQR per decoupled subsystem plus PI on position.

Zhou Aiguo, Hong Jia, "Modeling and Control Design for a Ballbot", Mechatronics (Jidian
Yitihua) 2012, sections 3-4. The loop structure chosen (the paper's Fig. 3 is missing from the
text), the sign of the PI loops and the comparison with the paper's results are in
``docs/controller-zhou.md``.

Subsystems, in Zhou's states and inputs (``ballbot.models.zhou_reference`` for the coordinate
mapping; r is the ball radius):

* x: ``[phi_x, theta_x, phi_x_dot, theta_x_dot] = [phi, -y/r, phi_dot, -y_dot/r]``, input
  ``u_x = u3 + u2 - 2 u1``;
* y: ``[phi_y, theta_y, phi_y_dot, theta_y_dot] = [theta, x/r, theta_dot, x_dot/r]``, input
  ``u_y = u3 - u2``;
* z: ``[phi_z, phi_z_dot] = [psi, psi_dot]``, input ``u_z = u1 + u2 + u3``.

The motor torques are ``u = T @ [u_x, u_y, u_z]`` with ``T`` the inverse of these combinations.
For each subsystem k with state error ``e_k = x_k - x_k,ref`` and position angle ``p_k``
(theta_x, theta_y, phi_z):

    u_k = -K_k e_k + s_k (K_P,k eps_k + K_I,k w_k),    eps_k = p_k,ref - p_k,   w_k' = eps_k,

``K_k`` from the LQR of the paper's weights on the subsystem, and ``s_k = sign(K_k[p_k])`` (the
sign of the LQR's own proportional action on ``eps_k``), so that the PI is negative feedback; the
paper prints the magnitudes K_P, K_I only. The controller runs sampled with zero-order hold at
``dt`` (default 0.01 s); the integrators advance ``w_k += dt eps_k`` after each output and are
held while a saturated motor would be pushed further into its limit (anti-windup by conditional
integration).

The subsystems come from the plant's own linearisation (``design_model="ours"``, default) or
from Zhou's closed forms (``"zhou-corrected"``: errata B8 with Table 1's wheel mass;
``"zhou-printed"``: the coefficients as printed, errata B10 applied), so that a user can see what
a design on the printed model does on the plant.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from ballbot.controllers.base import controller_torque_limit
from ballbot.controllers.discrete import zoh
from ballbot.controllers.kind import ControllerKind
from ballbot.controllers.lqr import lqr
from ballbot.controllers.lti import N_R, LinearController, LinearLawController, reference_selector
from ballbot.errors import BallbotInputError
from ballbot.models.factory import make_plant
from ballbot.models.states import IX, N_X, STATE_NAMES
from ballbot.params import OmniwheelDrive, RobotParams
from ballbot.yamlfields import Fields

#: Subsystem names, in Zhou's order.
LOOPS: tuple[str, ...] = ("x", "y", "z")

#: Published LQR weights (section 4): Q_x = Q_y = diag[100 40 4 4], R_x = R_y = 0.004,
#: Q_z = diag[10 0.1], R_z = 0.001.
PUBLISHED_WEIGHTS: dict[str, tuple[tuple[float, ...], float]] = {
    "x": ((100.0, 40.0, 4.0, 4.0), 0.004),
    "y": ((100.0, 40.0, 4.0, 4.0), 0.004),
    "z": ((10.0, 0.1), 0.001),
}

#: Published PI gains (section 4), (K_P, K_I) per subsystem. The OCR prints "K_Px = 30,
#: K_Lx = 10, K_Py = 45, K_Ly = 10, K_Px = 3, K_Lx = 1": L is I, and the third pair (printed with
#: the subscript x again) is read as z by its position. Magnitudes; the sign is s_k.
PUBLISHED_PI_GAINS: dict[str, tuple[float, float]] = {
    "x": (30.0, 10.0),
    "y": (45.0, 10.0),
    "z": (3.0, 1.0),
}

#: Where the subsystems come from.
DESIGN_MODELS: tuple[str, ...] = ("ours", "zhou-corrected", "zhou-printed")

#: Default sample period [s] (the paper simulates in continuous time with Simulink).
DEFAULT_DT = 0.01

#: Zhou's input combinations: row k of ``[u_x, u_y, u_z] = COMBINATIONS @ [u1, u2, u3]``.
COMBINATIONS: np.ndarray = np.array([[-2.0, 1.0, 1.0], [0.0, -1.0, 1.0], [1.0, 1.0, 1.0]])
COMBINATIONS.setflags(write=False)

#: Relative size of the couplings between subsystems above which a design model counts as not
#: decoupled by Zhou's input combinations.
DECOUPLING_RTOL = 1e-9


@dataclass(frozen=True)
class _Layout:
    name: str
    states: tuple[str, ...]          # Zhou's names
    units: tuple[str, ...]
    package: tuple[str, ...]         # the package's states they are made of
    radius_power: tuple[int, ...]    # x_zhou = sign * x_package / r**power
    signs: tuple[float, ...]
    position: int                    # index of the PI's position angle
    input_name: str
    combination: str


_LAYOUTS: dict[str, _Layout] = {
    "x": _Layout("x", ("phi_x", "theta_x", "phi_x_dot", "theta_x_dot"),
                 ("rad", "rad", "rad/s", "rad/s"), ("phi", "y", "phi_dot", "y_dot"),
                 (0, 1, 0, 1), (1.0, -1.0, 1.0, -1.0), 1, "u_x", "u_x = u3 + u2 - 2 u1"),
    "y": _Layout("y", ("phi_y", "theta_y", "phi_y_dot", "theta_y_dot"),
                 ("rad", "rad", "rad/s", "rad/s"), ("theta", "x", "theta_dot", "x_dot"),
                 (0, 1, 0, 1), (1.0, 1.0, 1.0, 1.0), 1, "u_y", "u_y = u3 - u2"),
    "z": _Layout("z", ("phi_z", "phi_z_dot"), ("rad", "rad/s"), ("psi", "psi_dot"),
                 (0, 0), (1.0, 1.0), 0, "u_z", "u_z = u1 + u2 + u3"),
}


class LinearModelLike(Protocol):
    """What the design needs of a linearisation (``ballbot.analysis.linearize.LinearModel``).

    Attributes
    ----------
    A : ndarray, shape (10, 10)
        State matrix in the state order of :mod:`ballbot.models.states`.
    B : ndarray, shape (10, 3)
        Input matrix for the three motor torques [per N m].
    """

    A: np.ndarray
    B: np.ndarray


def _frozen(a: Any) -> np.ndarray:
    out = np.array(a, dtype=complex if np.iscomplexobj(a) else float)
    out.setflags(write=False)
    return out


def _complex_list(values: np.ndarray) -> list[list[float]]:
    return [[float(np.real(z)), float(np.imag(z))] for z in values]


def input_matrix() -> np.ndarray:
    """T with motor torques ``u = T @ [u_x, u_y, u_z]`` (the inverse of :data:`COMBINATIONS`).

    Returns
    -------
    ndarray, shape (3, 3)
        [N m per N m]: ``u1 = (u_z - u_x) / 3``, ``u2 = u_x / 6 - u_y / 2 + u_z / 3``,
        ``u3 = u_x / 6 + u_y / 2 + u_z / 3``.
    """
    return np.linalg.inv(COMBINATIONS)


def state_map(robot: RobotParams, loop: str) -> np.ndarray:
    """P with a subsystem's state in Zhou's coordinates ``x_k = P @ x`` (x: the package state).

    Parameters
    ----------
    robot : RobotParams
        Gives the ball radius r (theta_x = -y / r, theta_y = x / r).
    loop : {"x", "y", "z"}

    Returns
    -------
    ndarray, shape (n_k, 10)
        n_k = 4 for x and y, 2 for z.
    """
    lay = _layout(loop)
    r = robot.ball.radius
    P = np.zeros((len(lay.states), N_X))
    for i, (name, power, sign) in enumerate(zip(lay.package, lay.radius_power, lay.signs,
                                               strict=True)):
        P[i, IX[name]] = sign / r**power
    return P


def _layout(loop: str) -> _Layout:
    try:
        return _LAYOUTS[loop]
    except KeyError:
        raise KeyError(f"unknown subsystem '{loop}' (subsystems: x, y, z)") from None


def _check_drive(robot: RobotParams) -> None:
    d = robot.drive
    if not isinstance(d, OmniwheelDrive) or d.n_actuators != 3:
        raise ValueError("Zhou's multi-loop controller needs three omniwheels")
    az = np.degrees(np.asarray(d.azimuths)) % 360.0
    if not np.allclose(az, [0.0, 120.0, 240.0], atol=1e-9):
        raise ValueError("Zhou's input combinations need wheels at azimuths 0, 120, 240 deg")


def subsystems_from_linear_model(
    robot: RobotParams, linear_model: LinearModelLike
) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], float]:
    """Zhou's x, y, z subsystems read from a package linearisation.

    The state is changed to Zhou's coordinates (:func:`state_map`) and the inputs to Zhou's
    combinations (:func:`input_matrix`); the couplings left out must vanish.

    Parameters
    ----------
    robot : RobotParams
    linear_model : LinearModelLike
        ``A`` (10, 10), ``B`` (10, 3) at upright, motor-torque inputs.

    Returns
    -------
    subsystems : dict of str to (A_k, b_k)
        ``A_k`` (n_k, n_k), ``b_k`` (n_k,): the column of the subsystem's own input [per N m].
    residual : float
        Largest coupling dropped (between subsystems, or from another subsystem's input),
        relative to the largest entry of ``[A, B T]``.

    Raises
    ------
    ValueError
        If the drive is not three omniwheels at 0, 120, 240 deg, the shapes are wrong, or the
        couplings exceed :data:`DECOUPLING_RTOL`.
    """
    _check_drive(robot)
    A = np.asarray(linear_model.A, dtype=float)
    B = np.asarray(linear_model.B, dtype=float)
    if A.shape != (N_X, N_X) or B.shape != (N_X, 3):
        raise ValueError(f"A, B must have shapes (10, 10), (10, 3); got {A.shape}, {B.shape}")
    names = getattr(linear_model, "state", None)
    if names is not None:
        got = tuple(getattr(s, "name", s) for s in names)
        if got != STATE_NAMES:
            raise ValueError(f"linear model states {got} differ from {STATE_NAMES}")
    P = np.vstack([state_map(robot, k) for k in LOOPS])          # (10, 10), invertible
    Az = P @ A @ np.linalg.inv(P)
    Bz = P @ B @ input_matrix()
    sizes = [len(_LAYOUTS[k].states) for k in LOOPS]
    starts = np.cumsum([0, *sizes])
    mask_a = np.zeros((N_X, N_X), dtype=bool)
    mask_b = np.zeros((N_X, 3), dtype=bool)
    out = {}
    for j, k in enumerate(LOOPS):
        sl = slice(starts[j], starts[j + 1])
        mask_a[sl, sl] = True
        mask_b[sl, j] = True
        out[k] = (Az[sl, sl].copy(), Bz[sl, j].copy())
    scale = max(float(np.max(np.abs(Az))), float(np.max(np.abs(Bz))), 1e-300)
    residual = max(float(np.max(np.abs(Az[~mask_a]), initial=0.0)),
                   float(np.max(np.abs(Bz[~mask_b]), initial=0.0))) / scale
    if residual > DECOUPLING_RTOL:
        raise ValueError(
            f"the linear model does not split into Zhou's x, y, z subsystems (largest coupling "
            f"{residual:.3g} of the largest entry): linearise at upright, psi = 0"
        )
    return out, residual


def subsystems_from_closed_forms(
    robot: RobotParams, which: str
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Zhou's subsystems from the closed forms of ``ballbot.models.zhou_reference``.

    Parameters
    ----------
    robot : RobotParams
        Must match Zhou's geometry (three wheels at 0, 120, 240 deg, 45 deg, solid ball).
    which : {"zhou-corrected", "zhou-printed"}
        errata B8 closed forms with the robot's wheel mass, or the printed coefficients
        (errata B10's b_{10,3} and b_{8,1} in B_y, B_z).

    Returns
    -------
    dict of str to (A_k, b_k)
    """
    from ballbot.models import zhou_reference as zr

    p = zr.zhou_parameters(robot)
    if which == "zhou-corrected":
        coefficients = zr.corrected_coefficients(p)
    elif which == "zhou-printed":
        coefficients = zr.printed_coefficients(p)
    else:
        raise ValueError(f"unknown closed forms '{which}' (zhou-corrected, zhou-printed)")
    T = input_matrix()
    subs = zr.subsystems(coefficients)
    return {k: (subs[k][0], (subs[k][1] @ T)[:, j]) for j, k in enumerate(LOOPS)}


@dataclass(frozen=True, eq=False)
class LoopDesign:
    """LQR plus PI of one subsystem.

    Attributes
    ----------
    loop : str
        ``"x"``, ``"y"`` or ``"z"``.
    state_names : tuple of str
        Zhou's states, the order of ``A``, ``b``, ``Q``, ``K``.
    state_units : tuple of str
    package_states : tuple of str
        The package states they are made of (see :func:`state_map`).
    position_state : str
        The position angle the PI acts on (theta_x, theta_y, phi_z).
    input_name, combination : str
        ``"u_x"`` and ``"u_x = u3 + u2 - 2 u1"``, etc.
    A : ndarray, shape (n, n)
        Design model [1/s^2 per rad etc.].
    b : ndarray, shape (n,)
        Its input column [rad/s^2 per N m].
    Q : ndarray, shape (n, n)
        LQR state weight.
    R : float
        LQR input weight.
    K : ndarray, shape (n,)
        LQR gain, ``u_k = -K e_k`` [N m per unit of each state].
    S : ndarray, shape (n, n)
        Riccati solution.
    K_P, K_I : float
        PI gains as magnitudes [N m/rad, N m/(rad s)].
    pi_sign : float
        s_k = sign of ``K[position]``: the PI adds ``s_k (K_P eps + K_I w)``.
    lqr_eigenvalues : ndarray, shape (n,)
        Eigenvalues of ``A - b K`` (continuous) [1/s].
    A_closed : ndarray, shape (n + 1, n + 1)
        Continuous closed loop of LQR plus PI on ``[e_k, w_k]`` (zero reference).
    eigenvalues_continuous : ndarray, shape (n + 1,)
        Its eigenvalues [1/s].
    eigenvalues_sampled : ndarray, shape (n + 1,)
        Eigenvalues of the sampled loop: the design model under zero-order hold at ``dt`` with
        the discrete controller (``w += dt eps``).
    """

    loop: str
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    package_states: tuple[str, ...]
    position_state: str
    input_name: str
    combination: str
    A: np.ndarray
    b: np.ndarray
    Q: np.ndarray
    R: float
    K: np.ndarray
    S: np.ndarray
    K_P: float
    K_I: float
    pi_sign: float
    lqr_eigenvalues: np.ndarray
    A_closed: np.ndarray
    eigenvalues_continuous: np.ndarray
    eigenvalues_sampled: np.ndarray

    @property
    def position_index(self) -> int:
        """Index of the position angle in :attr:`state_names`."""
        return self.state_names.index(self.position_state)

    @property
    def state_gain(self) -> np.ndarray:
        """F with ``u_k = F e_k + s K_I w_k``: ``-K - s K_P c``, c selecting the position, (n,)."""
        F = -np.array(self.K, dtype=float)
        F[self.position_index] -= self.pi_sign * self.K_P
        return F

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (state order, units, every number)."""
        return {
            "loop": self.loop,
            "state_order": list(self.state_names),
            "state_units": list(self.state_units),
            "package_states": list(self.package_states),
            "input": self.input_name,
            "combination": self.combination,
            "A": self.A.tolist(),
            "b": self.b.tolist(),
            "Q_diagonal": np.diag(self.Q).tolist(),
            "R": self.R,
            "K": {"value": self.K.tolist(), "order": list(self.state_names),
                  "unit": "N m per unit of each state", "law": "u = -K (x - x_ref)"},
            "K_P": {"value": self.K_P, "unit": "N m/rad"},
            "K_I": {"value": self.K_I, "unit": "N m/(rad s)"},
            "pi_sign": self.pi_sign,
            "pi_law": f"u += {self.pi_sign:+g} (K_P eps + K_I int eps), eps = "
                      f"{self.position_state}_ref - {self.position_state}",
            "lqr_eigenvalues_per_s": _complex_list(self.lqr_eigenvalues),
            "closed_loop_state_order": [*self.state_names, f"w_{self.loop}"],
            "closed_loop_eigenvalues_continuous_per_s":
                _complex_list(self.eigenvalues_continuous),
            "closed_loop_eigenvalues_sampled": _complex_list(self.eigenvalues_sampled),
        }


def _design_loop(loop: str, A: np.ndarray, b: np.ndarray, Q: np.ndarray, R: float,
                 K_P: float, K_I: float, dt: float) -> LoopDesign:
    lay = _LAYOUTS[loop]
    n = len(lay.states)
    try:
        K, S, E = lqr(A, b, Q, R)
    except ValueError as exc:
        raise ValueError(f"{loop} subsystem: {exc}") from None
    K = K.ravel()
    kp = float(K[lay.position])
    if kp == 0.0:
        raise ValueError(f"{loop} subsystem: the LQR has no gain on {lay.states[lay.position]}")
    sign = math.copysign(1.0, kp)
    F = -K.copy()
    F[lay.position] -= sign * K_P
    c = np.zeros(n)
    c[lay.position] = 1.0
    Acl = np.zeros((n + 1, n + 1))
    Acl[:n, :n] = A + np.outer(b, F)
    Acl[:n, n] = b * sign * K_I
    Acl[n, :n] = -c
    Ad, Bd = zoh(A, b.reshape(n, 1), dt)
    Md = np.zeros((n + 1, n + 1))
    Md[:n, :n] = Ad + Bd @ F.reshape(1, n)
    Md[:n, n] = Bd[:, 0] * sign * K_I
    Md[n, :n] = -dt * c
    Md[n, n] = 1.0
    return LoopDesign(
        loop=loop, state_names=lay.states, state_units=lay.units, package_states=lay.package,
        position_state=lay.states[lay.position], input_name=lay.input_name,
        combination=lay.combination, A=_frozen(A), b=_frozen(b), Q=_frozen(Q), R=float(R),
        K=_frozen(K), S=_frozen(S), K_P=float(K_P), K_I=float(K_I), pi_sign=sign,
        lqr_eigenvalues=_frozen(E.astype(complex)), A_closed=_frozen(Acl),
        eigenvalues_continuous=_frozen(np.linalg.eigvals(Acl).astype(complex)),
        eigenvalues_sampled=_frozen(np.linalg.eigvals(Md).astype(complex)),
    )


@dataclass(frozen=True, eq=False)
class ZhouMultiLoopDesign:
    """Gains and design data of Zhou & Hong's multi-loop controller for one robot.

    Attributes
    ----------
    robot_name : str
    dt : float
        Sample period [s].
    design_model : str
        ``"ours"``, ``"zhou-corrected"`` or ``"zhou-printed"``.
    loops : tuple of LoopDesign
        x, y, z.
    input_matrix : ndarray, shape (3, 3)
        T: motor torques ``u = T @ [u_x, u_y, u_z]``.
    state_maps : tuple of ndarray
        P_k (n_k, 10) of each loop (:func:`state_map`).
    decoupling_residual : float or None
        Largest coupling dropped when the subsystems were read from the plant's linearisation
        (relative); None for the closed forms.
    plant_eigenvalues_continuous : ndarray, shape (13,) or None
        Eigenvalues of the continuous closed loop of the plant's linearisation (10 states and
        the 3 integrators) with this controller; None when no plant linearisation was given.
    plant_eigenvalues_sampled : ndarray, shape (13,) or None
        The same for the sampled loop (zero-order hold at ``dt``).
    notes : tuple of str
    """

    robot_name: str
    dt: float
    design_model: str
    loops: tuple[LoopDesign, ...]
    input_matrix: np.ndarray
    state_maps: tuple[np.ndarray, ...]
    decoupling_residual: float | None = None
    plant_eigenvalues_continuous: np.ndarray | None = None
    plant_eigenvalues_sampled: np.ndarray | None = None
    notes: tuple[str, ...] = field(default=())

    @property
    def n_motors(self) -> int:
        """Number of motor torques the controller returns (3)."""
        return int(self.input_matrix.shape[0])

    def loop(self, name: str) -> LoopDesign:
        """The design of subsystem ``"x"``, ``"y"`` or ``"z"``."""
        _layout(name)
        return self.loops[LOOPS.index(name)]

    @property
    def eigenvalues_continuous(self) -> np.ndarray:
        """All loops' continuous closed-loop eigenvalues (x, y, z in turn), shape (13,)."""
        return np.concatenate([lp.eigenvalues_continuous for lp in self.loops])

    @property
    def eigenvalues_sampled(self) -> np.ndarray:
        """All loops' sampled closed-loop eigenvalues, shape (13,)."""
        return np.concatenate([lp.eigenvalues_sampled for lp in self.loops])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description: state orders, units, gains and eigenvalues."""
        out: dict[str, Any] = {
            "controller": "zhou-multiloop",
            "source": "Zhou & Hong, Mechatronics 2012, sections 3-4 (loop structure: "
                      "docs/controller-zhou.md)",
            "robot": self.robot_name,
            "dt": {"value": self.dt, "unit": "s"},
            "design_model": self.design_model,
            "law": "u_k = -K_k (x_k - x_k,ref) + s_k (K_P eps_k + K_I int eps_k), "
                   "eps_k = p_k,ref - p_k; motor torques u = T [u_x, u_y, u_z]",
            "virtual_inputs": [lp.combination for lp in self.loops],
            "input_matrix_T": self.input_matrix.tolist(),
            "loops": {lp.loop: lp.to_dict() for lp in self.loops},
            "decoupling_residual": self.decoupling_residual,
            "notes": list(self.notes),
        }
        if self.plant_eigenvalues_continuous is not None:
            out["plant_closed_loop"] = {
                "state_order": [*STATE_NAMES, "w_x", "w_y", "w_z"],
                "eigenvalues_continuous_per_s": _complex_list(self.plant_eigenvalues_continuous),
                "eigenvalues_sampled": _complex_list(self.plant_eigenvalues_sampled),
                "stable_continuous": bool(np.max(self.plant_eigenvalues_continuous.real) < 0.0),
                "stable_sampled": bool(np.max(np.abs(self.plant_eigenvalues_sampled)) < 1.0),
            }
        return out


def _weights(Q: Sequence[float] | np.ndarray | None, R: float | None, loop: str
             ) -> tuple[np.ndarray, float]:
    q_def, r_def = PUBLISHED_WEIGHTS[loop]
    n = len(q_def)
    Qm = np.asarray(q_def if Q is None else Q, dtype=float)
    if Qm.shape == (n,):
        Qm = np.diag(Qm)
    if Qm.shape != (n, n):
        raise ValueError(f"Q_{loop} must have shape ({n},) or ({n}, {n}), got {Qm.shape}")
    Rv = float(r_def if R is None else R)
    if not (Rv > 0.0 and math.isfinite(Rv)):
        raise ValueError(f"R_{loop} must be a positive number, got {Rv}")
    return Qm, Rv


def feedback_matrices(design: ZhouMultiLoopDesign) -> tuple[np.ndarray, np.ndarray]:
    """The unsaturated controller as a linear map on ``z = [x (10), w_x, w_y, w_z]``.

    With zero reference the motor torques are ``u = F_u @ z`` and the integrators move as
    ``[w_x', w_y', w_z'] = F_w @ z`` (the PI errors eps_k). Read off the law's own matrices
    (:func:`zhou_linear_form`) at psi = 0, where the yaw alignment of the position error is the
    identity and the yaw wrap linear.

    Returns
    -------
    F_u : ndarray, shape (3, 13)
        [N m per unit of z].
    F_w : ndarray, shape (3, 13)
        [rad/s per unit of z].
    """
    form = zhou_linear_form(design)
    eps = [form.signal_names.index(f"eps_{lp.loop}") for lp in design.loops]
    F_u = np.hstack([form.D[:, :N_X], form.C])
    F_w = np.hstack([form.signal_D[eps, :N_X], form.signal_C[eps]])
    return F_u, F_w


def closed_loop_matrix(design: ZhouMultiLoopDesign, A: np.ndarray, B: np.ndarray, *,
                       sampled: bool = False) -> np.ndarray:
    """Closed loop of a plant linearisation with the (unsaturated) controller.

    Parameters
    ----------
    design : ZhouMultiLoopDesign
    A : ndarray, shape (10, 10)
        Plant state matrix (continuous).
    B : ndarray, shape (10, 3)
        Plant input matrix for the motor torques (continuous).
    sampled : bool
        False: the continuous loop ``z' = A_cl z``. True: ``z[k+1] = A_cl z[k]`` with the plant
        discretised exactly under zero-order hold at ``design.dt`` and ``w += dt eps``.

    Returns
    -------
    ndarray, shape (13, 13)
        On ``z = [x, w_x, w_y, w_z]``.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    if A.shape != (N_X, N_X) or B.shape != (N_X, design.n_motors):
        raise ValueError(f"A, B must have shapes (10, 10), (10, 3); got {A.shape}, {B.shape}")
    F_u, F_w = feedback_matrices(design)
    if sampled:
        A, B = zoh(A, B, design.dt)
    top = np.hstack([A, np.zeros((N_X, 3))]) + B @ F_u
    bottom = np.hstack([np.zeros((3, N_X)), np.eye(3)]) + design.dt * F_w if sampled else F_w
    return np.vstack([top, bottom])


def design_zhou_multiloop(
    robot: RobotParams,
    linear_model: LinearModelLike | None = None,
    *,
    design_model: str = "ours",
    Q_x: Sequence[float] | np.ndarray | None = None,
    R_x: float | None = None,
    Q_y: Sequence[float] | np.ndarray | None = None,
    R_y: float | None = None,
    Q_z: Sequence[float] | np.ndarray | None = None,
    R_z: float | None = None,
    K_P: Sequence[float] | None = None,
    K_I: Sequence[float] | None = None,
    dt: float = DEFAULT_DT,
) -> ZhouMultiLoopDesign:
    """Design Zhou & Hong's multi-loop controller.

    Parameters
    ----------
    robot : RobotParams
        Three omniwheels at azimuths 0, 120, 240 deg (Zhou's input combinations).
    linear_model : LinearModelLike, optional
        The plant's linearisation at upright (``A`` (10, 10), ``B`` (10, 3) for the motor
        torques). Default: ``Ballbot3D(robot).linearize()``. With ``design_model="ours"`` the
        subsystems are read from it; with the closed forms it gives
        :attr:`ZhouMultiLoopDesign.plant_eigenvalues_continuous` (what the design does on it).
    design_model : {"ours", "zhou-corrected", "zhou-printed"}
        Where the subsystems come from (see the module docstring).
    Q_x, Q_y : array_like, shape (4,) or (4, 4), optional
        LQR state weights on [phi, theta_ball, rates]; default diag[100 40 4 4] (published).
    R_x, R_y : float, optional
        Input weights on u_x, u_y; default 0.004 (published).
    Q_z : array_like, shape (2,) or (2, 2), optional
        On [phi_z, phi_z_dot]; default diag[10 0.1] (published).
    R_z : float, optional
        On u_z; default 0.001 (published).
    K_P, K_I : sequence of 3 floats, optional
        PI gains (magnitudes, >= 0) of the x, y, z loops; default (30, 45, 3) and (10, 10, 1)
        (published).
    dt : float
        Sample period [s] (default 0.01).

    Returns
    -------
    ZhouMultiLoopDesign

    Raises
    ------
    ValueError
        For a robot whose drive Zhou's combinations do not decouple, bad weights or gains, or
        an LQR problem without a stabilising solution.
    """
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt must be a positive number of seconds, got {dt}")
    if design_model not in DESIGN_MODELS:
        raise ValueError(f"design_model must be one of {', '.join(DESIGN_MODELS)}, "
                         f"got '{design_model}'")
    _check_drive(robot)
    if linear_model is None:
        linear_model = make_plant(robot, "3d").linearize()
    gains = {}
    for name, given, j in (("K_P", K_P, 0), ("K_I", K_I, 1)):
        values = (tuple(PUBLISHED_PI_GAINS[k][j] for k in LOOPS) if given is None
                  else tuple(float(v) for v in given))
        if len(values) != 3 or not all(v >= 0.0 and math.isfinite(v) for v in values):
            raise ValueError(f"{name} must be three finite numbers >= 0 (x, y, z), got {given}")
        gains[name] = values
    residual = None
    if design_model == "ours":
        models, residual = subsystems_from_linear_model(robot, linear_model)
    else:
        models = subsystems_from_closed_forms(robot, design_model)
    weights = {"x": (Q_x, R_x), "y": (Q_y, R_y), "z": (Q_z, R_z)}
    loops = []
    for j, k in enumerate(LOOPS):
        Q, R = _weights(*weights[k], k)
        a, b = models[k]
        loops.append(_design_loop(k, a, b, Q, R, gains["K_P"][j], gains["K_I"][j], dt))
    design = ZhouMultiLoopDesign(
        robot_name=robot.name, dt=float(dt), design_model=design_model, loops=tuple(loops),
        input_matrix=_frozen(input_matrix()),
        state_maps=tuple(_frozen(state_map(robot, k)) for k in LOOPS),
        decoupling_residual=residual,
    )
    A, B = np.asarray(linear_model.A, float), np.asarray(linear_model.B, float)
    e_c = np.linalg.eigvals(closed_loop_matrix(design, A, B)).astype(complex)
    e_d = np.linalg.eigvals(closed_loop_matrix(design, A, B, sampled=True)).astype(complex)
    notes = []
    if np.max(e_c.real) >= 0.0:
        notes.append(f"the continuous closed loop of the plant's linearisation is unstable "
                     f"(largest real part {np.max(e_c.real):.4g} 1/s)")
    if np.max(np.abs(e_d)) >= 1.0:
        notes.append(f"the sampled closed loop of the plant's linearisation is unstable "
                     f"(largest |z| {np.max(np.abs(e_d)):.6g})")
    return replace(design, plant_eigenvalues_continuous=_frozen(e_c),
                   plant_eigenvalues_sampled=_frozen(e_d), notes=tuple(notes))


def zhou_linear_form(design: ZhouMultiLoopDesign, *, torque_limit: float = math.inf,
                     anti_windup: bool = True) -> LinearController:
    """Zhou & Hong's multi-loop controller (LQR per subsystem plus PI) as the LTI law's matrices.

    With the state error ``e = x - x_ref(r)`` (yaw wrapped, horizontal errors in the yaw frame:
    ``wrap_yaw`` and ``yaw_frame``), subsystem ``k``'s error ``P_k e``, its position angle error
    ``eps_k = -(P_k e)[p_k]`` and integrator ``w_k``: ``u = T @ [F_k P_k e + s_k K_I,k w_k]``
    (``F = -K - s K_P c``, so ``F e = -K e + s K_P eps``), ``w_k += dt eps_k`` unless the
    increment would push a clipped motor further into its limit (conditional integration: the
    anti-windup column ``T[:, k] s_k K_I,k``). States ``xc = [w_x, w_y, w_z]`` [rad s]; signals
    Zhou's input combinations ``u_x, u_y, u_z`` and the PI errors ``eps_k``.

    Parameters
    ----------
    design : ZhouMultiLoopDesign
    torque_limit : float
        Largest |motor torque| [N m] (``inf``: none).
    anti_windup : bool
        Conditional integration (default); False integrates regardless.
    """
    n_w = N_X + N_R
    err = np.hstack([np.eye(N_X), -reference_selector()])  # e = err @ w
    tm = np.asarray(design.input_matrix, dtype=float)
    n_l = len(design.loops)
    dv = np.zeros((n_l, n_w))
    cv = np.zeros((n_l, n_l))
    b = np.zeros((n_l, n_w))
    for k, (lp, pmap) in enumerate(zip(design.loops, design.state_maps, strict=True)):
        pe = np.asarray(pmap, dtype=float) @ err
        dv[k] = np.asarray(lp.state_gain, dtype=float) @ pe
        cv[k, k] = lp.pi_sign * lp.K_I
        b[k] = -float(design.dt) * pe[lp.position_index]
    aw = tm * np.diag(cv)[None, :]
    names = tuple(lp.loop for lp in design.loops)
    return LinearController(
        dt=float(design.dt), A=np.eye(n_l), B=b, C=tm @ cv, D=tm @ dv,
        u0=np.zeros(tm.shape[0]), u_max=np.full(tm.shape[0], float(torque_limit)),
        A_delta=np.zeros((n_l, n_l)), anti_windup=aw if anti_windup else None,
        wrap_yaw=True, yaw_frame=True, name="zhou-multiloop",
        state_names=tuple(f"w_{k}" for k in names), state_units=("rad s",) * n_l,
        held_names=tuple(f"w_held_{k}" for k in names),
        signal_C=np.vstack([cv, np.zeros((n_l, n_l))]),
        signal_D=np.vstack([dv, b / float(design.dt)]),
        signal_names=tuple(f"u_{k}" for k in names) + tuple(f"eps_{k}" for k in names),
        signal_units=("N m",) * n_l + ("rad",) * n_l,
    )


class ZhouMultiLoopController(LinearLawController):
    """Zhou & Hong's multi-loop controller (implements ``Controller``).

    The LTI law (:mod:`ballbot.controllers.lti`) on :func:`zhou_linear_form`'s matrices.

    Parameters
    ----------
    design : ZhouMultiLoopDesign
    robot : RobotParams, optional
        Gives the default torque limit (``robot.motor.torque_limit``).
    torque_limit : float, optional
        Largest |motor torque| [N m]; overrides the robot's. ``inf`` (default without a motor)
        for none.
    anti_windup : bool
        Hold the integrators while saturated (default); False integrates regardless.
    """

    def __init__(self, design: ZhouMultiLoopDesign, robot: RobotParams | None = None, *,
                 torque_limit: float | None = None, anti_windup: bool = True) -> None:
        torque_limit = controller_torque_limit(robot, torque_limit)
        self.anti_windup = bool(anti_windup)
        super().__init__(zhou_linear_form(design, torque_limit=float(torque_limit),
                                          anti_windup=self.anti_windup), design=design)

    @property
    def integrators(self) -> np.ndarray:
        """Integrator states [w_x, w_y, w_z] [rad s]."""
        return self.state_vector

    def reset(self, integrators: np.ndarray | Sequence[float] | None = None) -> None:
        """Clear the integrators (or set them to ``integrators`` [rad s], shape (3,))."""
        super().reset()
        if integrators is not None:
            self.set_state(np.asarray(integrators, dtype=float))


# --- registry ---------------------------------------------------------------------------------

def _parse(robot: RobotParams, f: Fields) -> dict[str, Any]:
    kwargs: dict[str, Any] = {}
    if f.has("design_model"):
        kwargs["design_model"] = f.string("design_model", choices=DESIGN_MODELS)
    for k in LOOPS:
        n = len(PUBLISHED_WEIGHTS[k][0])
        if f.has(f"Q_{k}"):
            kwargs[f"Q_{k}"] = f.vector(f"Q_{k}", n, minimum=0.0)
        if f.has(f"R_{k}"):
            kwargs[f"R_{k}"] = f.number(f"R_{k}", positive=True)
    for key, unit in (("K_P", "N m/rad"), ("K_I", "N m/(rad s)")):
        if f.has(key):
            kwargs[key] = f.vector(key, 3, minimum=0.0, unit=unit)
    return kwargs


def _design(robot: RobotParams, model: str, kw: dict[str, Any], dt: float) -> Any:
    from ballbot.analysis.linearize import linearize

    try:
        return design_zhou_multiloop(robot, linearize(make_plant(robot, model)), dt=dt,
                                     **kw)
    except ValueError as exc:
        if isinstance(exc, BallbotInputError):
            raise
        raise BallbotInputError(f"zhou-multiloop: {exc}") from None


def _build(design: Any, robot: RobotParams, torque_limit: float | None) -> Any:
    return ZhouMultiLoopController(design, robot, torque_limit=torque_limit)


KINDS = (ControllerKind(
    "zhou-multiloop",
    "Zhou & Hong 2012: LQR per decoupled x, y, z subsystem plus PI on the position angles",
    _parse, _design, _build, default_dt=DEFAULT_DT, design_model="3d"),)
"""The kinds this module adds to :data:`ballbot.controllers.registry.CONTROLLERS`."""
