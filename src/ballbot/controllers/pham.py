"""Pham et al.'s double-loop controller (PI + feedforward inner loop, LQR outer loop, PD yaw).

D. B. Pham, H. Kim, J. Kim, S.-G. Lee, "Balancing and Transferring Control of a Ball Segway
Using a Double-Loop Approach", IEEE Control Systems Magazine, 2018, eq. (27)-(49); the
derivation, the sign decisions and the comparison with the published gains are in
``docs/controller-pham.md``.

Per vertical plane (yz: states ``[y, phi, y_dot, phi_dot]``, virtual torque ``u_x = tau_x``;
xz: ``[x, theta, x_dot, theta_dot]``, ``u_y = tau_y``), with ``pos``, ``vel`` the ball's
position and velocity in the plane:

* inner loop (eq. 28): ``u = u_f + K_p (v - vel) + K_i (x5 - pos)``, ``x5' = v``;
* outer loop (eq. 49): ``v = -K e_a``, ``e_a = [pos - pos_ref, angle, vel - vel_ref, rate,
  x5 - pos_ref]``, K from LQR on the augmented model (eq. 44-48);
* yaw (eq. 27): ``tau_z = K_dz (psi_dot - psi_dot_ref) + K_pz (psi - psi_ref)``;
* motor torques ``tau = pham_motor_torque_matrix(robot) @ [u_x, u_y, tau_z]`` (eq. 20).

Everything is designed on the plant's own linearisation (inputs: motor torques), converted to
Pham's virtual torques by ``B_virtual = B_motor @ pham_motor_torque_matrix(robot)``. The
controller runs sampled with zero-order hold at ``dt`` (0.015 s, the paper's control interval).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from ballbot.controllers.base import controller_torque_limit
from ballbot.controllers.discrete import zoh
from ballbot.controllers.lqr import is_stabilisable, lqr
from ballbot.controllers.lti import N_R, LinearController, LinearLawController
from ballbot.drives import pham_motor_torque_matrix
from ballbot.errors import BallbotInputError
from ballbot.models.states import IX, N_X, STATE_NAMES, STATE_UNITS
from ballbot.params import RobotParams

#: Published PI gains of the numerical-simulation section: K_pr = K_pp = 6, K_ir = K_ip = 36
#: (magnitudes; the sign per plane is that of g(0), errata D9).
PUBLISHED_PI_GAINS: tuple[float, float] = (6.0, 36.0)

#: Published outer-loop LQR weights (numerical-simulation section).
PUBLISHED_WEIGHTS: dict[str, tuple[tuple[float, ...], float]] = {
    "yz": ((10.0, 2.0, 10.0, 2.0, 4.0), 4.0),  # Q_ra, R_ra
    "xz": ((10.0, 5.0, 10.0, 5.0, 5.0), 2.0),  # Q_pa, R_pa
}

#: Published outer-loop gains K_r (yz) and K_p (xz) exactly as printed. errata D17: the
#: printed order is [pos, vel, angle, rate, x5], not the declared [pos, angle, vel, rate, x5].
PUBLISHED_OUTER_GAINS: dict[str, tuple[float, ...]] = {
    "yz": (-6.98, -4.45, 20.88, 6.09, 5.11),
    "xz": (-3.27, 4.01, 29.07, 8.54, 5.72),
}

#: Index into the printed gain vector of each entry of our order [pos, angle, vel, rate, x5]
#: (errata D17).
PUBLISHED_ORDER: tuple[int, ...] = (0, 2, 1, 3, 4)

#: Default yaw closed loop: natural frequency [rad/s] and damping ratio of the PD yaw design.
DEFAULT_YAW_OMEGA = 2.0
DEFAULT_YAW_ZETA = 0.9

#: The paper's control interval [s].
DEFAULT_DT = 0.015


@dataclass(frozen=True)
class _PlaneLayout:
    name: str
    indices: tuple[int, int, int, int]  # [pos, angle, vel, rate] in the 10-state
    virtual_column: int  # column of [u_x, u_y, tau_z]
    virtual_input: str
    outer_input: str
    reference_axis: int  # component of ReferenceSample.position / velocity


_PLANES: dict[str, _PlaneLayout] = {
    "yz": _PlaneLayout("yz", (IX["y"], IX["phi"], IX["y_dot"], IX["phi_dot"]), 0, "u_x", "v_y",
                       1),
    "xz": _PlaneLayout("xz", (IX["x"], IX["theta"], IX["x_dot"], IX["theta_dot"]), 1, "u_y",
                       "v_x", 0),
}


class LinearModelLike(Protocol):
    """What the design needs of a linearisation (e.g. ``ballbot.analysis.linearize.LinearModel``).

    Attributes
    ----------
    A : ndarray, shape (10, 10)
        State matrix in the state order of :mod:`ballbot.models.states`.
    B : ndarray, shape (10, n_motors)
        Input matrix for the motor torques [N m].
    """

    A: np.ndarray
    B: np.ndarray


def _frozen(a: np.ndarray | Sequence[float]) -> np.ndarray:
    out = np.array(a, dtype=complex if np.iscomplexobj(a) else float)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class PlaneDesign:
    """The double loop of one vertical plane.

    Attributes
    ----------
    plane : str
        ``"yz"`` (roll; Pham's subscript r) or ``"xz"`` (pitch; subscript p).
    state_indices : tuple of int
        Indices of [pos, angle, vel, rate] in the 10-state.
    state_names : tuple of str
        Their names, e.g. ``("y", "phi", "y_dot", "phi_dot")``.
    augmented_state_names : tuple of str
        Order of ``K``, ``A_aug``: the four states and ``x5_<plane>``.
    virtual_input, outer_input : str
        ``"u_x"``/``"u_y"`` (virtual torque [N m]) and ``"v_y"``/``"v_x"`` (velocity command
        [m/s]).
    g0 : float
        g(0): ball acceleration per unit virtual torque at upright [m/s^2 per N m].
    f0 : float
        f(0): ball acceleration with zero input at upright [m/s^2].
    K_p : float
        Inner-loop proportional gain [N m s/m].
    K_i : float
        Inner-loop integral gain [N m/m].
    u_f : float
        Feedforward torque ``-f(0)/g(0)`` (eq. 40/43) [N m].
    pi_source : str
        ``"published"``, ``"derived"`` or ``"given"``.
    A4 : ndarray, shape (4, 4)
        Plane block of the plant's A.
    B4 : ndarray, shape (4,)
        Plane column of the plant's B for the virtual torque [per N m].
    A_aug : ndarray, shape (5, 5)
        Augmented model with the inner loop closed (eq. 45).
    B_aug : ndarray, shape (5,)
        Its input column for the velocity command v [per m/s].
    Q : ndarray, shape (5, 5)
        Outer-loop state weight.
    R : float
        Outer-loop input weight.
    K : ndarray, shape (5,)
        Outer-loop gain, ``v = -K e_a``, in ``augmented_state_names`` order.
    S : ndarray, shape (5, 5)
        Riccati solution.
    eig_design : ndarray, shape (5,)
        Eigenvalues of ``A_aug - B_aug K`` (continuous) [1/s].
    eig_sampled : ndarray, shape (5,)
        Eigenvalues of the sampled loop: the plane block under zero-order hold at ``dt`` with
        the discrete controller.
    inner_loop_poles : ndarray, shape (2,)
        Roots of ``s^2 + g(0) K_p s + g(0) K_i`` (eq. 33-34: the velocity-error dynamics of the
        inner loop on the ball-acceleration row alone); in the left half plane iff the inner loop
        is negative feedback.
    """

    plane: str
    state_indices: tuple[int, ...]
    state_names: tuple[str, ...]
    augmented_state_names: tuple[str, ...]
    virtual_input: str
    outer_input: str
    g0: float
    f0: float
    K_p: float
    K_i: float
    u_f: float
    pi_source: str
    A4: np.ndarray
    B4: np.ndarray
    A_aug: np.ndarray
    B_aug: np.ndarray
    Q: np.ndarray
    R: float
    K: np.ndarray
    S: np.ndarray
    eig_design: np.ndarray
    eig_sampled: np.ndarray
    inner_loop_poles: np.ndarray

    @property
    def inner_loop_negative_feedback(self) -> bool:
        """Whether ``g(0) K_p > 0`` and ``g(0) K_i > 0`` (the inner loop of eq. 33 is stable)."""
        return self.g0 * self.K_p > 0.0 and self.g0 * self.K_i > 0.0

    @property
    def k_pi(self) -> np.ndarray:
        """Inner-loop state gain ``[K_i, 0, K_p, 0]`` on [pos, angle, vel, rate], shape (4,)."""
        return np.array([self.K_i, 0.0, self.K_p, 0.0])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (names, units, state order, numbers)."""
        return {
            "plane": self.plane,
            "state_order": list(self.augmented_state_names),
            "state_units": [_unit(n) for n in self.augmented_state_names],
            "virtual_input": self.virtual_input,
            "outer_input": self.outer_input,
            "g0": {"value": self.g0, "unit": "m/s^2 per N m"},
            "f0": {"value": self.f0, "unit": "m/s^2"},
            "K_p": {"value": self.K_p, "unit": "N m s/m", "source": self.pi_source},
            "K_i": {"value": self.K_i, "unit": "N m/m", "source": self.pi_source},
            "u_f": {"value": self.u_f, "unit": "N m"},
            "inner_loop_negative_feedback": self.inner_loop_negative_feedback,
            "A4": self.A4.tolist(),
            "B4": self.B4.tolist(),
            "A_aug": self.A_aug.tolist(),
            "B_aug": self.B_aug.tolist(),
            "Q": self.Q.tolist(),
            "R": self.R,
            "K": {"value": self.K.tolist(), "order": list(self.augmented_state_names),
                  "unit": "m/s per unit of each state"},
            "eig_design": _complex_list(self.eig_design),
            "eig_sampled": _complex_list(self.eig_sampled),
            "inner_loop_poles": _complex_list(self.inner_loop_poles),
        }


@dataclass(frozen=True, eq=False)
class YawDesign:
    """PD yaw loop (eq. 27) on the plant's yaw row ``psi'' = a_psi psi + a_rate psi' + b tau_z``.

    Attributes
    ----------
    b : float
        Yaw acceleration per unit virtual yaw torque tau_z [rad/s^2 per N m] (negative for
        Pham's convention, errata D18).
    a_psi : float
        Yaw acceleration per rad of yaw [1/s^2] (0 for a free body).
    a_rate : float
        Yaw acceleration per rad/s of yaw rate [1/s] (ball-body friction).
    K_pz : float
        Proportional gain [N m/rad].
    K_dz : float
        Derivative gain [N m s/rad].
    omega : float or None
        Designed natural frequency [rad/s] (None for given gains).
    zeta : float or None
        Designed damping ratio (None for given gains).
    eig_design : ndarray, shape (2,)
        Continuous closed-loop eigenvalues [1/s].
    eig_sampled : ndarray, shape (2,)
        Eigenvalues of the sampled loop at ``dt``.
    active : bool
        False when the drive has no yaw torque (``b = 0``, e.g. an inverse mouse-ball drive)
        and no gains were given: then there is no yaw loop (``K_pz = K_dz = 0``) and the yaw
        is left free.
    """

    b: float
    a_psi: float
    a_rate: float
    K_pz: float
    K_dz: float
    omega: float | None
    zeta: float | None
    eig_design: np.ndarray
    eig_sampled: np.ndarray
    active: bool = True

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {
            "law": "tau_z = K_dz (psi_dot - psi_dot_ref) + K_pz wrap(psi - psi_ref)",
            "b": {"value": self.b, "unit": "rad/s^2 per N m"},
            "a_psi": {"value": self.a_psi, "unit": "1/s^2"},
            "a_rate": {"value": self.a_rate, "unit": "1/s"},
            "K_pz": {"value": self.K_pz, "unit": "N m/rad"},
            "K_dz": {"value": self.K_dz, "unit": "N m s/rad"},
            "omega": self.omega,
            "zeta": self.zeta,
            "eig_design": _complex_list(self.eig_design),
            "eig_sampled": _complex_list(self.eig_sampled),
            "active": self.active,
        }


@dataclass(frozen=True, eq=False)
class PhamDoubleLoopDesign:
    """Gains and design data of Pham's double-loop controller for one robot.

    Attributes
    ----------
    robot_name : str
        Name of the robot it was designed for.
    dt : float
        Sample period [s].
    yz, xz : PlaneDesign
        The two vertical planes.
    yaw : YawDesign
        The yaw loop.
    motor_torque_matrix : ndarray, shape (n_motors, 3)
        ``tau = T @ [u_x, u_y, tau_z]`` (eq. 20 generalised).
    omega_n, xi : float
        Inner-loop natural frequency [rad/s] and damping used for ``"derived"`` PI gains.
    notes : tuple of str
        Warnings about the design (e.g. a positive-feedback inner loop from given gains).
    """

    robot_name: str
    dt: float
    yz: PlaneDesign
    xz: PlaneDesign
    yaw: YawDesign
    motor_torque_matrix: np.ndarray
    omega_n: float
    xi: float
    notes: tuple[str, ...] = field(default=())

    @property
    def planes(self) -> tuple[PlaneDesign, PlaneDesign]:
        """(yz, xz)."""
        return (self.yz, self.xz)

    @property
    def n_motors(self) -> int:
        """Number of motor torques the controller returns."""
        return int(self.motor_torque_matrix.shape[0])

    def plane(self, name: str) -> PlaneDesign:
        """The design of plane ``"yz"`` or ``"xz"``."""
        if name not in _PLANES:
            raise KeyError(f"unknown plane '{name}' (planes: yz, xz)")
        return getattr(self, name)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description: names, units, state orders and every number."""
        return {
            "controller": "pham-double-loop",
            "source": "Pham et al., IEEE Control Systems Magazine 2018, eq. (27)-(49)",
            "robot": self.robot_name,
            "dt": {"value": self.dt, "unit": "s"},
            "omega_n": {"value": self.omega_n, "unit": "rad/s"},
            "xi": self.xi,
            "virtual_inputs": ["u_x", "u_y", "tau_z"],
            "motor_torque_matrix": self.motor_torque_matrix.tolist(),
            "planes": {p.plane: p.to_dict() for p in self.planes},
            "yaw": self.yaw.to_dict(),
            "notes": list(self.notes),
        }


def virtual_input_matrix(robot: RobotParams, B_motor: np.ndarray) -> np.ndarray:
    """Input matrix for Pham's virtual torques: ``B_motor @ pham_motor_torque_matrix(robot)``.

    Parameters
    ----------
    robot : RobotParams
    B_motor : ndarray, shape (10, n_motors)
        Input matrix for the motor torques.

    Returns
    -------
    ndarray, shape (10, 3)
        Columns for [u_x, u_y, tau_z] [per N m].
    """
    T = pham_motor_torque_matrix(robot)
    B_motor = np.asarray(B_motor, dtype=float)
    if B_motor.ndim != 2 or B_motor.shape != (N_X, T.shape[0]):
        raise ValueError(
            f"B must have shape ({N_X}, {T.shape[0]}) for {robot.name}'s {T.shape[0]} motors, "
            f"got {B_motor.shape}"
        )
    return B_motor @ T


def augmented_model(
    A4: np.ndarray, B4: np.ndarray, K_p: float, K_i: float
) -> tuple[np.ndarray, np.ndarray]:
    """Linearised plane dynamics with the PI inner loop closed, eq. (44)-(45).

    With ``u = K_p (v - vel) + K_i (x5 - pos) = -k_pi x4 + K_i x5 + K_p v``,
    ``k_pi = [K_i, 0, K_p, 0]`` and ``x5' = v``:

        A_aug = [[A4 - B4 k_pi, B4 K_i], [0 0 0 0 0]],    B_aug = [B4 K_p; 1].

    Parameters
    ----------
    A4 : ndarray, shape (4, 4)
        Plane block of A, states [pos, angle, vel, rate].
    B4 : ndarray, shape (4,)
        Plane column for the virtual torque.
    K_p, K_i : float
        Inner-loop gains.

    Returns
    -------
    A_aug : ndarray, shape (5, 5)
    B_aug : ndarray, shape (5,)
    """
    A4 = np.asarray(A4, dtype=float)
    B4 = np.asarray(B4, dtype=float).reshape(4)
    k_pi = np.array([K_i, 0.0, K_p, 0.0])
    A_aug = np.zeros((5, 5))
    A_aug[:4, :4] = A4 - np.outer(B4, k_pi)
    A_aug[:4, 4] = B4 * K_i
    B_aug = np.append(B4 * K_p, 1.0)
    return A_aug, B_aug


def derived_pi_gains(g0: float, omega_n: float, xi: float) -> tuple[float, float]:
    """Inner-loop gains of eq. (38)-(39)/(41)-(42).

    ``K_p = 2 xi omega_n / g(0)``, ``K_i = omega_n^2 / g(0)``: the velocity error then obeys
    ``e'' + 2 xi omega_n e' + omega_n^2 e = 0`` (eq. 33-35), whatever the sign of g(0).

    Parameters
    ----------
    g0 : float
        g(0) [m/s^2 per N m], nonzero.
    omega_n : float
        Natural frequency [rad/s], > 0.
    xi : float
        Damping ratio, > 0.

    Returns
    -------
    K_p, K_i : float
    """
    if g0 == 0.0 or not math.isfinite(g0):
        raise ValueError(f"g(0) must be finite and nonzero, got {g0}")
    if omega_n <= 0.0 or xi <= 0.0:
        raise ValueError(f"omega_n and xi must be > 0, got {omega_n}, {xi}")
    return 2.0 * xi * omega_n / g0, omega_n**2 / g0


def design_pham_double_loop(
    robot: RobotParams,
    linear_model: LinearModelLike | None = None,
    *,
    pi_gains: str | tuple[float, float] | Mapping[str, tuple[float, float]] = "published",
    omega_n: float = 2.5,
    xi: float = 0.2,
    Q_r: np.ndarray | Sequence[float] | None = None,
    R_r: float | None = None,
    Q_p: np.ndarray | Sequence[float] | None = None,
    R_p: float | None = None,
    yaw: tuple[float, float] | None = None,
    yaw_omega: float = DEFAULT_YAW_OMEGA,
    yaw_zeta: float = DEFAULT_YAW_ZETA,
    dt: float = DEFAULT_DT,
    f0: tuple[float, float] | None = None,
) -> PhamDoubleLoopDesign:
    """Design Pham et al.'s double-loop controller on a plant's linearisation.

    Parameters
    ----------
    robot : RobotParams
        The robot (its drive gives the virtual-to-motor torque matrix).
    linear_model : LinearModelLike, optional
        Linearisation at upright with motor-torque inputs (``A`` (10, 10), ``B`` (10, n)).
        Default: ``ballbot.models.planar.PlanarPlant(robot).linearize()``.
    pi_gains : {"published", "derived"} or (K_p, K_i) or mapping plane -> (K_p, K_i)
        ``"published"``: the magnitudes 6 and 36 with the sign of g(0) of each plane, so that
        both inner loops are negative feedback (errata D9). ``"derived"``: eq. (38)-(43) from
        ``omega_n``, ``xi`` and our g(0). A pair is used as given (signs included) in both
        planes; a mapping ``{"yz": (K_p, K_i), "xz": (K_p, K_i)}`` per plane.
    omega_n : float
        Inner-loop natural frequency for ``"derived"`` [rad/s].
    xi : float
        Inner-loop damping ratio for ``"derived"``.
    Q_r, R_r : array_like, shape (5,) or (5, 5), and float, optional
        yz outer-loop weights; default ``diag(10, 2, 10, 2, 4)``, 4 (Pham's Q_ra, R_ra).
    Q_p, R_p : array_like, shape (5,) or (5, 5), and float, optional
        xz outer-loop weights; default ``diag(10, 5, 10, 5, 5)``, 2 (Pham's Q_pa, R_pa).
    yaw : (K_pz, K_dz), optional
        Yaw gains of eq. (27); default: placed from the plant's yaw row for ``yaw_omega`` and
        ``yaw_zeta``.
    yaw_omega : float
        Yaw closed-loop natural frequency [rad/s] (default 2).
    yaw_zeta : float
        Yaw closed-loop damping ratio (default 0.9).
    dt : float
        Sample period [s] (default 0.015, the paper's control interval).
    f0 : (f_yz, f_xz), optional
        f(0) of each plane [m/s^2] for the feedforward ``u_f = -f(0)/g(0)``. Default: from the
        plant's ``dynamics`` at upright with zero input when the plant is built here, else 0
        (a linearisation at an equilibrium carries no drift).

    Returns
    -------
    PhamDoubleLoopDesign

    Raises
    ------
    ValueError
        For bad shapes or gains.
    BallbotInputError
        (a ValueError) One line naming the robot, when its parameters admit no design: a
        non-finite linearisation, g(0) = 0, or a plane that is not stabilisable.

    Notes
    -----
    A drive without yaw torque (the yaw row's ``b = 0``, e.g. an inverse mouse-ball drive)
    gets no yaw loop unless ``yaw`` gains are given: the yaw is left free and ``notes`` says so.
    """
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt must be a positive number of seconds, got {dt}")
    plant = None
    if linear_model is None:
        from ballbot.models.factory import make_plant

        plant = make_plant(robot, "planar")
        linear_model = plant.linearize()
    A = np.asarray(linear_model.A, dtype=float)
    if A.shape != (N_X, N_X):
        raise ValueError(f"A must have shape ({N_X}, {N_X}), got {A.shape}")
    names = getattr(linear_model, "state", None)
    if names is not None:
        got = tuple(getattr(s, "name", s) for s in names)
        if got != STATE_NAMES:
            raise ValueError(f"linear model states {got} differ from {STATE_NAMES}")
    Bv = virtual_input_matrix(robot, linear_model.B)
    T = pham_motor_torque_matrix(robot)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(Bv))):
        raise BallbotInputError(f"{robot.name}: the model linearised at upright is not finite "
                                "with these parameters: no double-loop design")

    if f0 is None:
        f0 = (0.0, 0.0)
        if plant is not None:
            xdot = np.asarray(plant.dynamics(0.0, np.zeros(N_X), np.zeros(T.shape[0])))
            f0 = (float(xdot[IX["y_dot"]]), float(xdot[IX["x_dot"]]))
    f0_by_plane = {"yz": float(f0[0]), "xz": float(f0[1])}

    weights = {
        "yz": (Q_r, R_r),
        "xz": (Q_p, R_p),
    }
    notes = []
    planes = {}
    for name, layout in _PLANES.items():
        Q_in, R_in = weights[name]
        Q_def, R_def = PUBLISHED_WEIGHTS[name]
        Q = _weight_matrix(Q_def if Q_in is None else Q_in, name)
        R = float(R_def if R_in is None else R_in)
        try:
            planes[name] = _design_plane(
                layout, A, Bv, pi_gains, omega_n, xi, Q, R, dt, f0_by_plane[name]
            )
        except _NoDesign as exc:
            raise BallbotInputError(f"{robot.name}: {exc}") from None
        p = planes[name]
        if not p.inner_loop_negative_feedback:
            notes.append(
                f"{name}: inner loop is positive feedback (g(0) = {p.g0:.4g}, K_p = {p.K_p:.4g}, "
                f"K_i = {p.K_i:.4g}); only the outer loop stabilises it"
            )
        rho = float(np.max(np.abs(p.eig_sampled)))
        if not rho < 1.0:
            notes.append(
                f"{name}: the sampled loop is unstable at dt = {dt:g} s (largest |eigenvalue| "
                f"{rho:.4g}): its fastest continuous pole is too fast for the sample time; try "
                "pi_gains 'derived' or a shorter sample time"
            )
    yaw_design = _design_yaw(A, Bv, yaw, yaw_omega, yaw_zeta, dt)
    if not yaw_design.active:
        notes.append("yaw: the drive has no yaw torque (b = 0), so there is no yaw loop: the "
                     "yaw is left free (give yaw gains to set K_pz, K_dz anyway)")
    return PhamDoubleLoopDesign(
        robot_name=robot.name,
        dt=float(dt),
        yz=planes["yz"],
        xz=planes["xz"],
        yaw=yaw_design,
        motor_torque_matrix=_frozen(T),
        omega_n=float(omega_n),
        xi=float(xi),
        notes=tuple(notes),
    )


def _weight_matrix(Q: np.ndarray | Sequence[float], plane: str) -> np.ndarray:
    Q = np.asarray(Q, dtype=float)
    if Q.shape == (5,):
        Q = np.diag(Q)
    if Q.shape != (5, 5):
        raise ValueError(f"{plane}: outer-loop Q must have shape (5,) or (5, 5), got {Q.shape}")
    return Q


def _plane_pi_gains(
    pi_gains: str | tuple[float, float] | Mapping[str, tuple[float, float]],
    plane: str,
    g0: float,
    omega_n: float,
    xi: float,
) -> tuple[float, float, str]:
    if isinstance(pi_gains, str):
        if pi_gains == "published":
            kp, ki = PUBLISHED_PI_GAINS
            s = math.copysign(1.0, g0)
            return s * kp, s * ki, "published"
        if pi_gains == "derived":
            kp, ki = derived_pi_gains(g0, omega_n, xi)
            return kp, ki, "derived"
        raise ValueError(f"pi_gains must be 'published', 'derived' or (K_p, K_i), got '{pi_gains}'")
    pair = pi_gains[plane] if isinstance(pi_gains, Mapping) else pi_gains
    kp, ki = (float(v) for v in pair)
    if not (math.isfinite(kp) and math.isfinite(ki)):
        raise ValueError(f"{plane}: PI gains must be finite, got ({kp}, {ki})")
    return kp, ki, "given"


def _design_plane(
    layout: _PlaneLayout,
    A: np.ndarray,
    Bv: np.ndarray,
    pi_gains: str | tuple[float, float] | Mapping[str, tuple[float, float]],
    omega_n: float,
    xi: float,
    Q: np.ndarray,
    R: float,
    dt: float,
    f0: float,
) -> PlaneDesign:
    idx = list(layout.indices)
    A4 = A[np.ix_(idx, idx)]
    B4 = Bv[idx, layout.virtual_column]
    g0 = float(B4[2])
    words = _PLANE_WORDS[layout.name]
    if g0 == 0.0:
        raise _NoDesign(f"the {words} plane: g(0) = 0, the virtual torque does not move the "
                        "ball with these parameters")
    K_p, K_i, source = _plane_pi_gains(pi_gains, layout.name, g0, omega_n, xi)
    A_aug, B_aug = augmented_model(A4, B4, K_p, K_i)
    if not is_stabilisable(A_aug, B_aug.reshape(5, 1)):
        raise _NoDesign(f"the {words} plane is not stabilisable with these parameters (its "
                        "outer loop has an uncontrollable unstable mode)")
    try:
        K, S, E = lqr(A_aug, B_aug, Q, R)
    except ValueError as exc:
        raise _NoDesign(f"the {words} plane has no LQR outer loop with these parameters "
                        f"({str(exc).removeprefix('lqr: ')})") from None
    K = K.ravel()
    eig_sampled = np.linalg.eigvals(_sampled_plane_matrix(A4, B4, K_p, K_i, K, dt))
    state_names = tuple(STATE_NAMES[i] for i in idx)
    return PlaneDesign(
        plane=layout.name,
        state_indices=tuple(idx),
        state_names=state_names,
        augmented_state_names=state_names + (f"x5_{layout.name}",),
        virtual_input=layout.virtual_input,
        outer_input=layout.outer_input,
        g0=g0,
        f0=float(f0),
        K_p=float(K_p),
        K_i=float(K_i),
        u_f=-float(f0) / g0,
        pi_source=source,
        A4=_frozen(A4),
        B4=_frozen(B4),
        A_aug=_frozen(A_aug),
        B_aug=_frozen(B_aug),
        Q=_frozen(Q),
        R=R,
        K=_frozen(K),
        S=_frozen(S),
        eig_design=_frozen(E),
        eig_sampled=_frozen(eig_sampled),
        inner_loop_poles=_frozen(np.roots([1.0, g0 * K_p, g0 * K_i]).astype(complex)),
    )


_PLANE_WORDS = {"yz": "y-z (roll)", "xz": "x-z (pitch)"}


class _NoDesign(ValueError):
    """A plane without a design for these robot parameters (the caller names the robot)."""


def _sampled_plane_matrix(
    A4: np.ndarray, B4: np.ndarray, K_p: float, K_i: float, K: np.ndarray, dt: float
) -> np.ndarray:
    """Closed-loop transition matrix of [x4; x5] for the sampled controller."""
    Ad, Bd = zoh(A4, B4.reshape(4, 1), dt)
    # u = -(k_pi + K_p K4) x4 + (K_i - K_p K5) x5;  x5+ = x5 - dt K [x4; x5]
    k_pi = np.array([K_i, 0.0, K_p, 0.0])
    F = np.append(-(k_pi + K_p * K[:4]), K_i - K_p * K[4])
    M = np.zeros((5, 5))
    M[:4, :4] = Ad
    M[:4, :] += Bd @ F.reshape(1, 5)
    M[4, :] = -dt * K
    M[4, 4] += 1.0
    return M


def _design_yaw(
    A: np.ndarray,
    Bv: np.ndarray,
    gains: tuple[float, float] | None,
    omega: float,
    zeta: float,
    dt: float,
) -> YawDesign:
    i_psi, i_rate = IX["psi"], IX["psi_dot"]
    b = float(Bv[i_rate, 2])
    a_psi, a_rate = float(A[i_rate, i_psi]), float(A[i_rate, i_rate])
    active = True
    if gains is None and abs(b) <= 1e-12 * float(np.abs(Bv).max()):
        # no yaw torque (an inverse mouse-ball drive): no yaw loop, the yaw is left free
        b, active = 0.0, False
        gains = (0.0, 0.0)
    if gains is None:
        if omega <= 0.0 or zeta <= 0.0:
            raise ValueError(f"yaw_omega and yaw_zeta must be > 0, got {omega}, {zeta}")
        # psi'' = a_psi psi + a_rate psi' + b (K_pz psi + K_dz psi')
        #   =>  s^2 - (a_rate + b K_dz) s - (a_psi + b K_pz) = s^2 + 2 zeta omega s + omega^2
        K_pz = -(omega**2 + a_psi) / b
        K_dz = -(2.0 * zeta * omega + a_rate) / b
        w, z = float(omega), float(zeta)
    else:
        K_pz, K_dz = (float(v) for v in gains)
        w = z = None
    A2 = np.array([[0.0, 1.0], [a_psi + b * K_pz, a_rate + b * K_dz]])
    Ad, Bd = zoh(np.array([[0.0, 1.0], [a_psi, a_rate]]), np.array([[0.0], [b]]), dt)
    Md = Ad + Bd @ np.array([[K_pz, K_dz]])
    return YawDesign(
        b=b, a_psi=a_psi, a_rate=a_rate, K_pz=float(K_pz), K_dz=float(K_dz), omega=w, zeta=z,
        eig_design=_frozen(np.linalg.eigvals(A2).astype(complex)),
        eig_sampled=_frozen(np.linalg.eigvals(Md).astype(complex)), active=active,
    )


def feedback_matrices(design: PhamDoubleLoopDesign) -> tuple[np.ndarray, np.ndarray]:
    """The unsaturated controller as a linear map on ``z = [x (10), x5_yz, x5_xz]``.

    With zero reference and zero feedforward, the virtual torques are ``[u_x, u_y, tau_z] =
    F_u @ z`` and the integrators move as ``[x5_yz', x5_xz'] = F_v @ z`` (the outer commands
    ``[v_y, v_x]``). Read off the law's own matrices (:func:`pham_linear_form`'s signal
    outputs) at psi = 0, where the heading frame is the identity and the yaw wrap linear.

    Returns
    -------
    F_u : ndarray, shape (3, 12)
        [N m per unit of z].
    F_v : ndarray, shape (2, 12)
        [m/s per unit of z].
    """
    form = pham_linear_form(design)
    cz, dz = form.signal_C, form.signal_D
    names = list(form.signal_names)
    virtual = [names.index(n) for n in ("u_x", "u_y", "tau_z")]
    commands = [names.index(n) for n in ("v_y", "v_x")]  # the order of the states x5_yz, x5_xz
    F_u = np.hstack([dz[virtual, :N_X], cz[virtual]])
    F_v = np.hstack([dz[commands, :N_X], cz[commands]])
    return F_u, F_v


def closed_loop_matrix(
    design: PhamDoubleLoopDesign,
    A: np.ndarray,
    B: np.ndarray,
    *,
    sampled: bool = False,
) -> np.ndarray:
    """Closed loop of a plant linearisation with the (unsaturated) controller.

    Parameters
    ----------
    design : PhamDoubleLoopDesign
    A : ndarray, shape (10, 10)
        Plant state matrix (continuous).
    B : ndarray, shape (10, n_motors)
        Plant input matrix for the motor torques (continuous).
    sampled : bool
        False: the continuous loop ``z' = A_cl z`` (the controller as designed, eq. 28/49).
        True: the sampled loop ``z[k+1] = A_cl z[k]`` with the plant discretised exactly under
        zero-order hold at ``design.dt`` and ``x5`` integrated per sample.

    Returns
    -------
    ndarray, shape (12, 12)
        On ``z = [x, x5_yz, x5_xz]``.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    if A.shape != (N_X, N_X) or B.shape != (N_X, design.n_motors):
        raise ValueError(
            f"A, B must have shapes ({N_X}, {N_X}), ({N_X}, {design.n_motors}); got {A.shape}, "
            f"{B.shape}"
        )
    F_u, F_v = feedback_matrices(design)
    Bv = B @ design.motor_torque_matrix
    if sampled:
        A, Bv = zoh(A, Bv, design.dt)
    top = np.hstack([A, np.zeros((N_X, 2))]) + Bv @ F_u
    if sampled:
        bottom = np.hstack([np.zeros((2, N_X)), np.eye(2)]) + design.dt * F_v
    else:
        bottom = F_v
    return np.vstack([top, bottom])


def published_gain_comparison(design: PhamDoubleLoopDesign) -> list[dict[str, Any]]:
    """Our outer-loop gains against the published K_r, K_p, entry by entry.

    The published vectors are read in the order of errata D17 ([pos, vel, angle, rate, x5])
    and compared in ours ([pos, angle, vel, rate, x5]).

    Parameters
    ----------
    design : PhamDoubleLoopDesign

    Returns
    -------
    list of dict
        One row per plane and state: ``plane``, ``state``, ``printed_index`` (0-based position
        in the printed vector), ``ours``, ``published``, ``relative_difference`` (``(ours -
        published) / |published|``), ``K_p``, ``K_i`` (the inner-loop gains of the design).
    """
    rows = []
    for p in design.planes:
        printed = PUBLISHED_OUTER_GAINS[p.plane]
        for k, state in enumerate(p.augmented_state_names):
            pub = printed[PUBLISHED_ORDER[k]]
            rows.append({
                "plane": p.plane,
                "state": state,
                "printed_index": PUBLISHED_ORDER[k],
                "ours": float(p.K[k]),
                "published": pub,
                "relative_difference": (float(p.K[k]) - pub) / abs(pub),
                "K_p": p.K_p,
                "K_i": p.K_i,
            })
    return rows


def published_gain_stability(design: PhamDoubleLoopDesign) -> list[dict[str, Any]]:
    """Whether the published outer gains stabilise our augmented models.

    For each plane, the published vector is applied to ``A_aug - B_aug K`` read in the declared
    order and in the order of errata D17.

    Returns
    -------
    list of dict
        ``plane``, ``order`` (``"declared"`` or ``"D17"``), ``max_real_part`` [1/s],
        ``stable`` (bool).
    """
    rows = []
    for p in design.planes:
        printed = np.array(PUBLISHED_OUTER_GAINS[p.plane])
        for order, K in (("declared", printed), ("D17", printed[list(PUBLISHED_ORDER)])):
            e = np.linalg.eigvals(p.A_aug - np.outer(p.B_aug, K))
            rows.append({"plane": p.plane, "order": order, "max_real_part": float(e.real.max()),
                         "stable": bool(e.real.max() < 0.0)})
    return rows


def pham_linear_form(design: PhamDoubleLoopDesign, *, torque_limit: float = math.inf,
                     anti_windup: bool = True) -> LinearController:
    """Pham's double loop (eq. 27, 28, 49) as the LTI law's matrices on ``w = [y~; r~]``.

    States ``xc = [x5_yz, x5_xz]``: the inner loops' reference positions [m], the world-frame
    y and x (a frame pair: the loops act in the heading frame). In the heading frame, per plane
    ``v = -K [pos - pos_ref, angle, vel - vel_ref, rate, x5 - pos_ref]`` and
    ``u_virtual = u_f + K_p (v - vel) + K_i (x5 - pos)``; yaw ``tau_z = K_dz (psi_dot -
    psi_rate_ref) + K_pz wrap(psi - psi_ref)``; motor torques ``T @ [u_x, u_y, tau_z]``;
    ``x5 += dt v`` unless held: a plane's x5 is held while a clipped motor would be driven
    further into its limit by that plane's integral term (anti-windup column ``T[:, col] K_i``).
    The integrators start at the first measured ball position (bumpless start, ``X0``). Signals:
    the virtual torques ``u_x, u_y, tau_z`` and the outer-loop commands ``v_x, v_y``.

    Parameters
    ----------
    design : PhamDoubleLoopDesign
    torque_limit : float
        Largest |motor torque| [N m] (``inf``: none).
    anti_windup : bool
        Conditional integration (default); False integrates regardless (to show windup).
    """
    n_w = N_X + N_R
    tm = np.asarray(design.motor_torque_matrix, dtype=float)
    cv = np.zeros((2, 2))
    dv = np.zeros((2, n_w))
    cvirt = np.zeros((3, 2))
    dvirt = np.zeros((3, n_w))
    u_virtual = np.zeros(3)
    aw = np.zeros((tm.shape[0], 2))
    x0 = np.zeros((2, N_X))
    for j, p in enumerate(design.planes):
        layout = _PLANES[p.plane]
        i_pos, i_ang, i_vel, i_rate = p.state_indices
        a = layout.reference_axis
        i_pr, i_vr = N_X + a, N_X + 2 + a
        k = np.asarray(p.K, dtype=float)
        cv[j, j] = -k[4]
        dv[j, i_pos] = -k[0]
        dv[j, i_ang] = -k[1]
        dv[j, i_vel] = -k[2]
        dv[j, i_rate] = -k[3]
        dv[j, i_pr] = k[0] + k[4]
        dv[j, i_vr] = k[2]
        col = layout.virtual_column
        cvirt[col] = p.K_p * cv[j]
        cvirt[col, j] += p.K_i
        dvirt[col] = p.K_p * dv[j]
        dvirt[col, i_vel] -= p.K_p
        dvirt[col, i_pos] -= p.K_i
        u_virtual[col] = p.u_f
        aw[:, j] = tm[:, col] * p.K_i
        x0[j, i_pos] = 1.0
    yaw = design.yaw
    dvirt[2, IX["psi_dot"]] = yaw.K_dz
    dvirt[2, N_X + 5] = -yaw.K_dz
    dvirt[2, IX["psi"]] = yaw.K_pz
    dvirt[2, N_X + 4] = -yaw.K_pz
    dt = float(design.dt)
    a_delta = dt * cv
    # v_x is the x-z plane's command (row 1), v_y the y-z plane's (row 0)
    return LinearController(
        dt=dt, A=np.eye(2) + a_delta, B=dt * dv, C=tm @ cvirt, D=tm @ dvirt, u0=tm @ u_virtual,
        u_max=np.full(tm.shape[0], float(torque_limit)), A_delta=a_delta,
        anti_windup=aw if anti_windup else None, X0=x0, wrap_yaw=True, yaw_frame=True,
        frame_pairs=((1, 0),), name="pham-double-loop", state_names=("x5_yz", "x5_xz"),
        state_units=("m", "m"), held_names=("x5_held_yz", "x5_held_xz"),
        signal_C=np.vstack([cvirt, cv[[1, 0]]]), signal_D=np.vstack([dvirt, dv[[1, 0]]]),
        signal_u0=np.concatenate([u_virtual, np.zeros(2)]),
        signal_names=("u_x", "u_y", "tau_z", "v_x", "v_y"),
        signal_units=("N m", "N m", "N m", "m/s", "m/s"),
    )


class PhamDoubleLoopController(LinearLawController):
    """Sampled double-loop controller of Pham et al. (implements ``Controller``).

    The LTI law (:mod:`ballbot.controllers.lti`) on :func:`pham_linear_form`'s matrices.

    Parameters
    ----------
    design : PhamDoubleLoopDesign
        Gains from :func:`design_pham_double_loop`.
    robot : RobotParams, optional
        Gives the default torque limit (``robot.motor.torque_limit``).
    torque_limit : float, optional
        Largest |motor torque| [N m]; overrides the robot's. ``inf`` (default without a motor)
        for none.
    anti_windup : bool
        Hold the integrators while saturated (default); False integrates regardless (to show
        windup).

    Attributes
    ----------
    dt : float
        Sample period [s] (the design's).
    n_outputs : int
        Number of motor torques.
    name : str
        ``"pham-double-loop"``.
    torque_limit : float
        Largest |motor torque| [N m] (``inf`` for none).

    Notes
    -----
    Each :meth:`step` evaluates eq. (28), (49) and (27) with the integrators' current values,
    converts ``[u_x, u_y, tau_z]`` to motor torques, clips each to ``torque_limit`` and then
    advances ``x5 += dt v``: exact for the integrator ``x5' = v`` with ``v`` held over the sample.
    """

    def __init__(
        self,
        design: PhamDoubleLoopDesign,
        robot: RobotParams | None = None,
        *,
        torque_limit: float | None = None,
        anti_windup: bool = True,
    ) -> None:
        torque_limit = controller_torque_limit(robot, torque_limit)
        self.anti_windup = bool(anti_windup)
        super().__init__(pham_linear_form(design, torque_limit=float(torque_limit),
                                          anti_windup=self.anti_windup), design=design)

    @property
    def x5(self) -> np.ndarray:
        """Integrator states [x5_yz, x5_xz] [m]: the y and x reference positions of the inner
        loops, world frame (the loops use them turned into the heading frame)."""
        return self.state_vector

    def reset(self, x5: np.ndarray | Sequence[float] | None = None) -> None:
        """Clear the integrators.

        Parameters
        ----------
        x5 : array_like, shape (2,), optional
            Start values [x5_yz, x5_xz] [m]; default: the ball position of the next measurement.
        """
        super().reset()
        if x5 is not None:
            self.set_state(np.asarray(x5, dtype=float))


def _unit(state: str) -> str:
    if state.startswith("x5_"):
        return "m"
    return STATE_UNITS[IX[state]]


def _complex_list(values: np.ndarray) -> list[list[float]]:
    return [[float(np.real(z)), float(np.imag(z))] for z in values]
