"""Lotfiani's formulation of the 3D ballbot: redundant coordinates, nonholonomic constraints.

An independent derivation of the package's 3D model (:mod:`ballbot.models.threed`) by the route of
Lotfiani, Keshmiri & Danesh (sections II-III, eq. 6-10), written with plain SymPy matrices and
nothing taken from the other models:

* **Redundant coordinates** q = [x, y, phi, theta, psi, alpha_k, beta_k, gamma_k, chi_1..chi_n]:
  the ball centre (x, y), the body's Tait-Bryan angles (R = Rz(psi) Ry(theta) Rx(phi), body to
  world), the ball's orientation R_k = Rz(gamma_k) Ry(beta_k) Rx(alpha_k) (three "sphere angles",
  Lotfiani's rotations about X0, Y0, Z0) and one angle chi_i per actuator (wheel or roller,
  relative to the body).
* **Lagrangian** L = T - V, each body with its own velocity: the ball (mass m_k, inertia I_k,
  angular velocity omega_k from R_k), the body (mass m_a, centre of mass at l along body z,
  inertia tensor J about its centre of mass) and the actuators' spin relative to the body,
  T_a = 1/2 I_a sum chi_i_dot^2; V = m_a g l (R e_z).e_z. Angular velocities are computed from
  the rotation matrices (omega^ = R_dot R^T in world axes, Omega^ = R^T R_dot in body axes).
* **Constraints** A(q) q_dot = 0, all of them velocity constraints:

  - rolling without slip: x_dot = r omega_k,y and y_dot = -r omega_k,x;
  - the ball's spin about the world vertical is zero, omega_k,z = 0 (the package convention;
    ``constraints="package"``), so omega_k = [-y_dot / r, x_dot / r, 0] in world axes;
  - no slip at each actuator's contact: chi_i_dot = (W omega_rel)_i with
    omega_rel = R^T omega_k - Omega (the ball's angular velocity relative to the body, body axes)
    and W = :func:`ballbot.drives.wheel_speed_matrix` (n x 3).

  Lotfiani's own constraint set (eq. 1-2: no rotation of the sphere, and of the body, about the
  body's long axis) is available as ``constraints="lotfiani"`` (both) or
  ``constraints="lotfiani-sphere"`` (eq. 2 only, body yaw free); see ``docs/model-nonholonomic.md``
  for how they differ from the package's.
* **Equations** M(q) q_ddot + H(q, q_dot) = B tau + A^T lambda (Lotfiani eq. 6), with M the
  Hessian of T in q_dot, H = M_dot q_dot - dT/dq + dV/dq - Q_friction and B = [0; I_n]: the
  motor torque tau_i acts between the body and actuator i, i.e. on chi_i. The speeds lie in the
  null space of A: q_dot = S(q) u (eq. 8), u = [x_dot, y_dot, phi_dot, theta_dot, psi_dot]
  (without psi_dot for ``"lotfiani"``, where psi_dot follows from the constraint). Multiplying
  by S^T removes the multipliers (eq. 9-10):

      M_r u_dot + H_r = B_r tau,  M_r = S^T M S,  H_r = S^T (M S_dot u + H),  B_r = S^T B.

* **Friction** (:class:`ballbot.params.Friction`): ball-ground viscous b_g and Coulomb
  d_g tanh(v / v_s) on each horizontal component of the ball centre's velocity; ball-body viscous
  b_b and Coulomb d_b tanh(w / v_s) on each component of omega_rel, as a torque on the ball with
  the reaction on the body. The viscous part is Lotfiani's idler friction read as a Rayleigh
  dissipation function D = 1/2 b_b |omega_rel|^2, Q = -dD/dq_dot (errata C3).

Because the motor torques act on the actuator coordinates and reach the ball only through the
contact constraints, the actuator rotor terms come out as -(d chi_i_dot / d u) I_a chi_i_ddot,
the same as a rotor body in Kane's method. The reduced equations do not depend on the ball's
orientation (the ball is a homogeneous sphere) nor on the actuator angles; they are evaluated at
a ball orientation that can be chosen (identity by default) and the tests check the independence.

Numeric code is generated once per structure (number of actuators, constraint set) by
:mod:`ballbot.models.codegen` and cached on disk; importing this module derives nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from ballbot.drives import wheel_speed_matrix
from ballbot.models import codegen
from ballbot.models.states import COORDINATES, STATE, Signal, actuator_signals
from ballbot.params import DirectDrive, RobotParams

if TYPE_CHECKING:
    from ballbot.core.linear import LinearModel

CONSTRAINT_SETS = ("package", "lotfiani", "lotfiani-sphere")
"""Constraint sets: the package's (ball spin about the world vertical zero; 5 DOF), Lotfiani's
eq. (1)-(2) (no sphere and no body rotation about the body axis; 4 DOF) and eq. (2) alone
(no sphere rotation about the body axis; 5 DOF)."""

BALL_ANGLES: tuple[Signal, ...] = (
    Signal("alpha_k", "rad", "ball orientation, R_k = Rz(gamma_k) Ry(beta_k) Rx(alpha_k)"),
    Signal("beta_k", "rad", "ball orientation, second angle"),
    Signal("gamma_k", "rad", "ball orientation, third angle"),
)

_BASE_PARAMETERS = (
    "g", "m_k", "r_k", "I_k", "m_a", "l",
    "J_xx", "J_yy", "J_zz", "J_xy", "J_xz", "J_yz", "I_a",
)
_FRICTION_PARAMETERS = ("b_g", "d_g", "b_b", "d_b", "v_s")

_MODEL_VERSION = 1


def parameter_names(n_actuators: int) -> tuple[str, ...]:
    """Order of the run-time parameter vector for ``n_actuators`` actuators.

    g, m_k, r_k, I_k, m_a, l, the body inertia tensor entries J_xx .. J_yz (about the centre of
    mass, body axes; J_xy = -I_xy), the actuator axle inertia I_a, the entries of W row by row
    (W_i_j), and the friction coefficients b_g, d_g, b_b, d_b, v_s.
    """
    w = tuple(f"W_{i}_{j}" for i in range(n_actuators) for j in range(3))
    return _BASE_PARAMETERS + w + _FRICTION_PARAMETERS


def parameter_vector(robot: RobotParams) -> np.ndarray:
    """The run-time parameters of the generated code (:func:`parameter_names`), SI units.

    Parameters
    ----------
    robot : RobotParams

    Returns
    -------
    ndarray, shape (13 + 3 n + 5,)
    """
    w = wheel_speed_matrix(robot.drive, robot.ball.radius)
    j = robot.body.inertia_tensor
    f = robot.friction
    return np.array(
        [
            robot.gravity, robot.ball.mass, robot.ball.radius, robot.ball.inertia,
            robot.body.mass, robot.body.com_height,
            j[0, 0], j[1, 1], j[2, 2], j[0, 1], j[0, 2], j[1, 2],
            robot.drive.actuator_inertia,
            *w.ravel(),
            f.ball_ground_viscous, f.ball_ground_coulomb, f.ball_body_viscous,
            f.ball_body_coulomb, f.smoothing_velocity,
        ],
        dtype=float,
    )


@dataclass(frozen=True)
class NonholonomicOptions:
    """What decides the structure of the generated code (one cache entry per value).

    Attributes
    ----------
    n_actuators : int
        Number of actuators (wheels, rollers; 3 for a direct drive).
    constraints : {"package", "lotfiani", "lotfiani-sphere"}
        The constraint set (:data:`CONSTRAINT_SETS`).
    """

    n_actuators: int
    constraints: str = "package"

    def __post_init__(self) -> None:
        if self.constraints not in CONSTRAINT_SETS:
            raise ValueError(
                f"constraints must be one of {', '.join(CONSTRAINT_SETS)}, "
                f"not {self.constraints!r}"
            )
        if self.n_actuators < 1:
            raise ValueError(f"n_actuators must be >= 1, not {self.n_actuators}")

    @property
    def n_q(self) -> int:
        """Number of redundant coordinates, 8 + n_actuators."""
        return 8 + self.n_actuators

    @property
    def n_u(self) -> int:
        """Number of independent speeds (degrees of freedom): 4 for ``"lotfiani"``, else 5."""
        return 4 if self.constraints == "lotfiani" else 5

    @property
    def n_constraints(self) -> int:
        """Number of rows of A(q)."""
        return self.n_q - self.n_u

    def key(self) -> str:
        """Cache key of the generated module."""
        return codegen.cache_key(
            {
                "model": "nonholonomic",
                "model_version": _MODEL_VERSION,
                "n_actuators": self.n_actuators,
                "constraints": self.constraints,
                "source_sha256": codegen.source_digest(Path(__file__)),
            }
        )


# --------------------------------------------------------------------------------------------
# Symbolic derivation (only run to generate the cached module, or by the analysis modules)


def _rot(axis: str, a: Any) -> Any:
    import sympy as sp

    c, s = sp.cos(a), sp.sin(a)
    if axis == "x":
        return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rotation_zyx(yaw: Any, pitch: Any, roll: Any) -> Any:
    """Rz(yaw) Ry(pitch) Rx(roll), a SymPy 3x3 matrix."""
    return _rot("z", yaw) * _rot("y", pitch) * _rot("x", roll)


def angular_velocity_jacobian(factors: Any, *, body_axes: bool) -> Any:
    """Matrix E with omega = E angles_dot for R = R_1(a_1) R_2(a_2) ... (elementary rotations).

    Uses the definition of the skew matrix, Omega^ = R^T R_dot (body axes) or omega^ = R_dot R^T
    (world axes), applied factor by factor: for R = P(a) Q, R^T R_dot = Q^T (P^T P_dot) Q +
    Q^T Q_dot, so Omega = sum_i (R_{i+1} ... R_m)^T vee(R_i^T dR_i/da_i) a_i_dot and
    omega = sum_i (R_1 ... R_{i-1}) vee(dR_i/da_i R_i^T) a_i_dot.

    Parameters
    ----------
    factors : sequence of (str, Symbol)
        (axis, angle) of each elementary rotation, leftmost first, e.g.
        ``[("z", psi), ("y", theta), ("x", phi)]`` for R = Rz(psi) Ry(theta) Rx(phi).
    body_axes : bool
        Components in body axes (True) or world axes (False).

    Returns
    -------
    sympy.Matrix, shape (3, m)
        Columns in the order of ``factors``.
    """
    import sympy as sp

    mats = [_rot(axis, a) for axis, a in factors]
    cols = []
    for i, (_, a) in enumerate(factors):
        r_i = mats[i]
        m = r_i.T * r_i.diff(a) if body_axes else r_i.diff(a) * r_i.T
        vee = sp.Matrix([m[2, 1], m[0, 2], m[1, 0]]).applyfunc(sp.trigsimp)
        if body_axes:
            after = sp.eye(3)
            for r in mats[i + 1:]:
                after = after * r
            cols.append(after.T * vee)
        else:
            before = sp.eye(3)
            for r in mats[:i]:
                before = before * r
            cols.append(before * vee)
    return sp.Matrix.hstack(*cols)


@dataclass(frozen=True, eq=False)
class NonholonomicDerivation:
    """The symbolic model in redundant coordinates (plain symbols, no functions of time).

    Attributes
    ----------
    options : NonholonomicOptions
    q, qd : tuple of Symbol
        Redundant coordinates and their rates, length n_q = 8 + n.
    u : tuple of Symbol
        Independent speeds (a subset of ``qd``: x_dot, y_dot, phi_dot, theta_dot[, psi_dot]).
    params : tuple of Symbol
        In the order of :func:`parameter_names`.
    kinetic_energy, potential_energy : Expr
        T(q, qd) and V(q) [J].
    mass_matrix : Matrix, shape (n_q, n_q)
        M(q), the Hessian of T in qd.
    bias : Matrix, shape (n_q, 1)
        H(q, qd) = M_dot qd - dT/dq + dV/dq - Q_friction.
    input_matrix : Matrix, shape (n_q, n)
        B = [0; I_n]: motor torque i acts on chi_i.
    constraint_matrix : Matrix, shape (n_c, n_q)
        A(q), with A(q) qd = 0.
    null_space : Matrix, shape (n_q, n_u)
        S(q), with qd = S(q) u and A S = 0.
    null_space_rate : Matrix, shape (n_q, 1)
        S_dot u as a function of (q, u), with S_dot = sum_k dS/dq_k qd_k and qd = S u.
    omega_rel : Matrix, shape (3, 1)
        The ball's angular velocity relative to the body, body axes, as a function of (q, qd).
    """

    options: NonholonomicOptions
    q: tuple[Any, ...]
    qd: tuple[Any, ...]
    u: tuple[Any, ...]
    params: tuple[Any, ...]
    kinetic_energy: Any
    potential_energy: Any
    mass_matrix: Any
    bias: Any
    input_matrix: Any
    constraint_matrix: Any
    null_space: Any
    null_space_rate: Any
    omega_rel: Any

    def reduced_velocity_substitution(self) -> dict[Any, Any]:
        """{qd_k: (S u)_k}: the redundant rates in terms of the independent speeds."""
        qd_u = self.null_space * _col(self.u)
        return {v: qd_u[k] for k, v in enumerate(self.qd)}


def _col(v: Any) -> Any:
    import sympy as sp

    return sp.Matrix(list(v))


def derive(options: NonholonomicOptions) -> NonholonomicDerivation:
    """Derive the redundant-coordinate equations symbolically (a few seconds).

    Parameters
    ----------
    options : NonholonomicOptions

    Returns
    -------
    NonholonomicDerivation
    """
    import sympy as sp

    n = options.n_actuators
    names = [s.name for s in COORDINATES] + [s.name for s in BALL_ANGLES]
    names += [f"chi_{i + 1}" for i in range(n)]
    q = sp.symbols(" ".join(names), real=True)
    qd = sp.symbols(" ".join(f"{s}_dot" for s in names), real=True)
    x, y, phi, theta, psi, al, be, ga = q[:8]
    xd, yd = qd[0], qd[1]
    chi_d = qd[8:]
    pnames = parameter_names(n)
    par = sp.symbols(" ".join(pnames), real=True)
    p = dict(zip(pnames, par, strict=True))
    g, m_k, r_k, i_k, m_a, ell, i_a = (p[k] for k in ("g", "m_k", "r_k", "I_k", "m_a", "l", "I_a"))
    j_mat = sp.Matrix([[p["J_xx"], p["J_xy"], p["J_xz"]],
                       [p["J_xy"], p["J_yy"], p["J_yz"]],
                       [p["J_xz"], p["J_yz"], p["J_zz"]]])
    w_mat = sp.Matrix(n, 3, lambda i, k: p[f"W_{i}_{k}"])

    # Kinematics from the rotation matrices.
    rot = rotation_zyx(psi, theta, phi)
    # Columns reordered to the coordinates' order (phi, theta, psi) and (alpha, beta, gamma).
    e_body = angular_velocity_jacobian([("z", psi), ("y", theta), ("x", phi)],
                                       body_axes=True)[:, [2, 1, 0]]
    e_ball = angular_velocity_jacobian([("z", ga), ("y", be), ("x", al)],
                                       body_axes=False)[:, [2, 1, 0]]
    omega_b = e_body * _col(qd[2:5])          # body, body axes
    omega_k = e_ball * _col(qd[5:8])          # ball (R_k = Rz Ry Rx), world axes
    omega_rel = (rot.T * omega_k - omega_b).applyfunc(sp.expand)
    axis = rot[:, 2]                          # body z axis in world axes
    com_dot = sp.Matrix([xd, yd, 0]) + ell * axis.jacobian(q) * _col(qd)

    kinetic = (
        m_k * (xd**2 + yd**2) / 2
        + i_k * (omega_k.T * omega_k)[0, 0] / 2
        + m_a * (com_dot.T * com_dot)[0, 0] / 2
        + (omega_b.T * j_mat * omega_b)[0, 0] / 2
        + i_a * sum(c**2 for c in chi_d) / 2
    )
    kinetic = sp.expand(kinetic)
    potential = m_a * g * ell * axis[2]

    # Lagrange: M q_ddot + H = B tau + A^T lambda.
    qdv = _col(qd)
    mass = sp.hessian(kinetic, qd)
    momentum = mass * qdv
    fric = _friction_forces(p, omega_rel, qd)
    bias = (momentum.jacobian(q) * qdv
            - sp.Matrix([kinetic.diff(v) for v in q])
            + sp.Matrix([potential.diff(v) for v in q])
            - fric)
    inputs = sp.zeros(options.n_q, n)
    for i in range(n):
        inputs[8 + i, i] = 1

    # Constraints A(q) qd = 0 and the null space S(q).
    cset = options.constraints
    rows = [omega_k[0] + yd / r_k, omega_k[1] - xd / r_k]
    if cset == "package":
        rows.append(omega_k[2])
    else:
        rows.append((omega_k.T * axis)[0, 0])            # Lotfiani eq. (2), exact form
    if cset == "lotfiani":
        rows.append(omega_b[2])                            # Lotfiani eq. (1), exact form
    w_rel = w_mat * omega_rel
    rows += [chi_d[i] - w_rel[i] for i in range(n)]
    a_mat = sp.Matrix(rows).jacobian(qd)

    # S: choose the independent speeds and express the others through the constraints.
    u = qd[:4] if cset == "lotfiani" else qd[:5]
    if cset == "lotfiani":
        # Omega_z = -theta_dot sin(phi) + psi_dot cos(phi) cos(theta) = 0.
        psi_dot = sp.solve(omega_b[2], qd[4])[0]
        s_dot = list(u) + [psi_dot]
    else:
        s_dot = list(u)
    wx, wy = -yd / r_k, xd / r_k
    if cset == "package":
        wz = sp.Integer(0)
    else:
        wz = -(wx * axis[0] + wy * axis[1]) / axis[2]
    omega_c = sp.Matrix([wx, wy, wz])
    ball_rates = e_ball.inv().applyfunc(sp.simplify) * omega_c
    sub_s = dict(zip(qd[:5], s_dot, strict=True))
    omega_b_c = omega_b.xreplace(sub_s)
    wheel_rates = w_mat * (rot.T * omega_c - omega_b_c)
    all_rates = sp.Matrix(list(s_dot) + list(ball_rates) + list(wheel_rates))
    null = all_rates.jacobian(u)
    uv = _col(u)
    qd_u = null * uv
    null_rate = (null * uv).jacobian(q) * qd_u

    return NonholonomicDerivation(
        options=options, q=tuple(q), qd=tuple(qd), u=tuple(u), params=tuple(par),
        kinetic_energy=kinetic, potential_energy=potential, mass_matrix=mass, bias=bias,
        input_matrix=inputs, constraint_matrix=a_mat, null_space=null,
        null_space_rate=null_rate, omega_rel=omega_rel,
    )


def _friction_forces(p: dict[str, Any], omega_rel: Any, qd: Any) -> Any:
    """Generalised friction forces Q_friction(q, qd), shape (n_q, 1).

    Ground: -(b_g v + d_g tanh(v / v_s)) on x_dot and y_dot (the ball centre's velocity).
    Ball-body: torque -(b_b w + d_b tanh(w / v_s)) per component of omega_rel on the ball and its
    reaction on the body, so Q = (d omega_rel / d qd)^T torque (virtual power). The viscous part
    is -dD/dqd of the Rayleigh function D = 1/2 b_g |v|^2 + 1/2 b_b |omega_rel|^2.
    """
    import sympy as sp

    b_g, d_g, b_b, d_b, v_s = (p[k] for k in _FRICTION_PARAMETERS)
    out = sp.zeros(len(qd), 1)
    out[0] = -(b_g * qd[0] + d_g * sp.tanh(qd[0] / v_s))
    out[1] = -(b_g * qd[1] + d_g * sp.tanh(qd[1] / v_s))
    torque = omega_rel.applyfunc(lambda w: -(b_b * w + d_b * sp.tanh(w / v_s)))
    return out + omega_rel.jacobian(qd).T * torque


# --------------------------------------------------------------------------------------------
# Generated numeric code


def generate_source(options: NonholonomicOptions, key: str | None = None) -> str:
    """Derive the model and print its numeric module.

    Parameters
    ----------
    options : NonholonomicOptions
    key : str, optional
        Cache key written into the module; :meth:`NonholonomicOptions.key` by default.

    Returns
    -------
    str
        Python source defining ``terms``, ``constraint_matrix``, ``energy`` and
        ``redundant_bias``.
    """
    d = derive(options)
    key = options.key() if key is None else key
    sub = d.reduced_velocity_substitution()
    q_arg = codegen.Arg("q", d.q)
    u_arg = codegen.Arg("u", d.u)
    qd_arg = codegen.Arg("qd", d.qd)
    p_arg = codegen.Arg("p", d.params)
    nq, nu = options.n_q, options.n_u
    m_list = list(d.mass_matrix)
    s_list = list(d.null_space)
    h_list = [e.xreplace(sub) for e in d.bias]
    sdu_list = list(d.null_space_rate)
    parts = [
        codegen.function_source(
            "terms", [q_arg, u_arg, p_arg], m_list + h_list + s_list + sdu_list,
            f"M ({nq}x{nq} row-major), H at qd = S u ({nq}), S ({nq}x{nu} row-major), "
            f"S_dot u ({nq}).",
        ),
        codegen.function_source(
            "constraint_matrix", [q_arg, p_arg], list(d.constraint_matrix),
            f"A(q), {options.n_constraints}x{nq} row-major.",
        ),
        codegen.function_source(
            "redundant_bias", [q_arg, qd_arg, p_arg], list(d.bias),
            f"H(q, qd) at any redundant rates ({nq}).",
        ),
        codegen.function_source(
            "energy", [q_arg, u_arg, p_arg],
            [(d.kinetic_energy + d.potential_energy).xreplace(sub)],
            "(Kinetic + potential energy at qd = S u,).",
        ),
    ]
    details = (
        f"Model: nonholonomic (Lotfiani) 3D ballbot, constraints={options.constraints!r}, "
        f"{options.n_actuators} actuators.\n"
        f"q ({nq}): {', '.join(map(str, d.q))}.\n"
        f"u ({nu}): {', '.join(map(str, d.u))}.\n"
        f"p: {', '.join(parameter_names(options.n_actuators))}."
    )
    header = codegen.module_header(
        "Numeric code of the nonholonomic (redundant-coordinate) ballbot model.", key, details
    )
    meta = f"N_Q = {nq}\nN_U = {nu}\nCONSTRAINTS = {options.constraints!r}\n\n\n"
    return header + meta + "\n\n".join(parts)


def numeric_module(options: NonholonomicOptions) -> ModuleType:
    """The generated numeric module for ``options`` (memory, disk cache, or derived now)."""
    key = options.key()
    return codegen.load_or_generate(
        f"nonholonomic_{options.constraints.replace('-', '_')}_{options.n_actuators}",
        key,
        lambda: generate_source(options, key),
    )


# --------------------------------------------------------------------------------------------
# The plant


@dataclass(frozen=True, eq=False)
class NonholonomicMatrices:
    """The matrices of Lotfiani's eq. (6)-(10) at one state.

    Attributes
    ----------
    q : ndarray, shape (n_q,)
        Redundant coordinates [x, y, phi, theta, psi, alpha_k, beta_k, gamma_k, chi_1..chi_n].
    qd : ndarray, shape (n_q,)
        Their rates, S u.
    M : ndarray, shape (n_q, n_q)
        Redundant mass matrix [SI: kg, kg m, kg m^2 by entry].
    H : ndarray, shape (n_q,)
        Redundant bias H(q, qd): Coriolis, centrifugal, gravity, friction.
    B : ndarray, shape (n_q, n)
        Input matrix of the motor torques.
    A : ndarray, shape (n_c, n_q)
        Constraint matrix, A qd = 0.
    S : ndarray, shape (n_q, n_u)
        Null-space matrix, A S = 0, qd = S u.
    S_dot_u : ndarray, shape (n_q,)
        S_dot u.
    M_r : ndarray, shape (n_u, n_u)
        S^T M S.
    H_r : ndarray, shape (n_u,)
        S^T (M S_dot u + H).
    B_r : ndarray, shape (n_u, n)
        S^T B.
    """

    q: np.ndarray
    qd: np.ndarray
    M: np.ndarray
    H: np.ndarray
    B: np.ndarray
    A: np.ndarray
    S: np.ndarray
    S_dot_u: np.ndarray
    M_r: np.ndarray
    H_r: np.ndarray
    B_r: np.ndarray


class NonholonomicBallbot:
    """The 3D ballbot in Lotfiani's formulation (implements :class:`ballbot.models.base.Plant`).

    Parameters
    ----------
    robot : RobotParams, str or Path
        The robot (loaded, a built-in name or a robot file).
    constraints : {"package", "lotfiani", "lotfiani-sphere"}
        ``"package"`` (default): the package's convention, identical in its equations of motion
        to :class:`ballbot.models.threed.Ballbot3D`. ``"lotfiani"``: Lotfiani's eq. (1)-(2), no
        sphere or body rotation about the body axis (4 DOF: psi_dot is then a function of the
        state, see :meth:`dynamics`). ``"lotfiani-sphere"``: eq. (2) alone.

    Attributes
    ----------
    robot : RobotParams
    name : str
        ``"nonholonomic"`` (with the constraint set appended unless it is ``"package"``).
    state : tuple of Signal
        The 10 states of :mod:`ballbot.models.states`.
    inputs : tuple of Signal
        One torque per actuator [N m] (for a direct drive, the drive torque on the ball in body
        axes).
    options : NonholonomicOptions
    parameters : ndarray
        :func:`parameter_vector` of the robot (read-only).
    redundant_coordinates : tuple of Signal
        The n_q coordinates of the redundant description.
    """

    def __init__(self, robot: RobotParams | str | Path, *, constraints: str = "package") -> None:
        from ballbot.robotfile import load_robot

        self.robot = load_robot(robot)
        drive = self.robot.drive
        self.options = NonholonomicOptions(drive.n_actuators, constraints)
        self.name = "nonholonomic" if constraints == "package" else f"nonholonomic-{constraints}"
        self.state: tuple[Signal, ...] = STATE
        self.inputs: tuple[Signal, ...] = actuator_signals(
            drive.n_actuators, direct=isinstance(drive, DirectDrive)
        )
        self.redundant_coordinates: tuple[Signal, ...] = COORDINATES + BALL_ANGLES + tuple(
            Signal(f"chi_{i + 1}", "rad", f"angle of actuator {i + 1} relative to the body")
            for i in range(drive.n_actuators)
        )
        self.parameters = parameter_vector(self.robot)
        self.parameters.setflags(write=False)
        self._p = self.parameters.tolist()
        self._num = numeric_module(self.options)
        self._nq = self.options.n_q
        self._nu = self.options.n_u
        self._n = drive.n_actuators

    def __repr__(self) -> str:
        return f"NonholonomicBallbot({self.robot.name!r}, constraints={self.options.constraints!r})"

    # -- evaluation ------------------------------------------------------------------------------

    def _q_u(
        self, x: np.ndarray, ball_angles: np.ndarray | None
    ) -> tuple[list[float], list[float]]:
        xa = np.asarray(x, dtype=float)
        if xa.shape != (10,):
            raise ValueError(f"state must have shape (10,), got {xa.shape}")
        a = [0.0, 0.0, 0.0] if ball_angles is None else [float(v) for v in ball_angles]
        if len(a) != 3:
            raise ValueError("ball_angles must have 3 entries")
        q = xa[:5].tolist() + a + [0.0] * self._n
        return q, xa[5:5 + self._nu].tolist()

    def _terms(self, q: list[float], u: list[float]) -> tuple[np.ndarray, ...]:
        nq, nu = self._nq, self._nu
        out = np.array(self._num.terms(q, u, self._p))
        m = out[: nq * nq].reshape(nq, nq)
        h = out[nq * nq: nq * nq + nq]
        s = out[nq * nq + nq: nq * nq + nq + nq * nu].reshape(nq, nu)
        sdu = out[nq * nq + nq + nq * nu:]
        return m, h, s, sdu

    def matrices(
        self, x: np.ndarray, ball_angles: np.ndarray | None = None
    ) -> NonholonomicMatrices:
        """All matrices of eq. (6)-(10) at a state.

        Parameters
        ----------
        x : ndarray, shape (10,)
            State [x, y, phi, theta, psi, rates] (:mod:`ballbot.models.states`).
        ball_angles : ndarray, shape (3,), optional
            The ball's orientation angles (alpha_k, beta_k, gamma_k) [rad]; zeros by default.
            The reduced matrices do not depend on them (nor on the actuator angles, set to 0).

        Returns
        -------
        NonholonomicMatrices
        """
        q, u = self._q_u(x, ball_angles)
        m, h, s, sdu = self._terms(q, u)
        a = np.array(self._num.constraint_matrix(q, self._p)).reshape(
            self.options.n_constraints, self._nq
        )
        b = np.zeros((self._nq, self._n))
        b[8:, :] = np.eye(self._n)
        return NonholonomicMatrices(
            q=np.array(q), qd=s @ np.array(u), M=m, H=h, B=b, A=a, S=s, S_dot_u=sdu,
            M_r=s.T @ m @ s, H_r=s.T @ (m @ sdu + h), B_r=s.T @ b,
        )

    def redundant_mass_matrix(self, x: np.ndarray) -> np.ndarray:
        """M(q) of the redundant coordinates, shape (n_q, n_q) (positive semidefinite)."""
        return self.matrices(x).M

    def constraint_matrix(self, x: np.ndarray) -> np.ndarray:
        """A(q), shape (n_c, n_q): the constraints A(q) q_dot = 0."""
        return self.matrices(x).A

    def null_space_matrix(self, x: np.ndarray) -> np.ndarray:
        """S(q), shape (n_q, n_u): q_dot = S(q) u, A S = 0."""
        return self.matrices(x).S

    def reduced_mass_matrix(self, x: np.ndarray) -> np.ndarray:
        """M_r = S^T M S, shape (n_u, n_u), symmetric positive definite."""
        return self.matrices(x).M_r

    def reduced_bias(self, x: np.ndarray) -> np.ndarray:
        """H_r = S^T (M S_dot u + H), shape (n_u,)."""
        return self.matrices(x).H_r

    def reduced_input_matrix(self, x: np.ndarray) -> np.ndarray:
        """B_r = S^T B, shape (n_u, n_inputs)."""
        return self.matrices(x).B_r

    def accelerations(
        self, x: np.ndarray, u: np.ndarray, q_ext: np.ndarray | None = None,
        ball_angles: np.ndarray | None = None,
    ) -> np.ndarray:
        """[x_ddot, y_ddot, phi_ddot, theta_ddot, psi_ddot], shape (5,).

        Solves M_r u_dot = B_r tau - H_r + S_s^T q_ext, with S_s the rows of S of the package
        coordinates, and returns s_ddot = S_s u_dot + (S_dot u)_s.

        Parameters
        ----------
        x : ndarray, shape (10,)
            State.
        u : ndarray, shape (n_inputs,)
            Motor torques [N m].
        q_ext : ndarray, shape (5,), optional
            External generalised forces conjugate to [x, y, phi, theta, psi].
        ball_angles : ndarray, shape (3,), optional
            Ball orientation at which the redundant matrices are evaluated (no effect on the
            result up to rounding).
        """
        q, uu = self._q_u(x, ball_angles)
        m, h, s, sdu = self._terms(q, uu)
        tau = np.asarray(u, dtype=float)
        rhs = s[8:, :].T @ tau - s.T @ (m @ sdu + h)
        if q_ext is not None:
            rhs = rhs + s[:5, :].T @ np.asarray(q_ext, dtype=float)
        ud = np.linalg.solve(s.T @ m @ s, rhs)
        return s[:5, :] @ ud + sdu[:5]

    def dynamics(
        self, t: float, x: np.ndarray, u: np.ndarray, q_ext: np.ndarray | None = None
    ) -> np.ndarray:
        """State derivative, shape (10,).

        Parameters
        ----------
        t : float
            Time [s] (unused).
        x : ndarray, shape (10,)
            State.
        u : ndarray, shape (n_inputs,)
            Motor torques [N m].
        q_ext : ndarray, shape (5,), optional
            External generalised forces (:meth:`external_generalized_force`).

        Returns
        -------
        ndarray, shape (10,)
            [s_dot, s_ddot]. For ``constraints="lotfiani"`` the yaw rate is not free: s_dot is
            S_s u with u = [x_dot, y_dot, phi_dot, theta_dot], so psi_dot is taken from the
            constraint, not from ``x[9]``.
        """
        xa = np.asarray(x, dtype=float)
        acc = self.accelerations(xa, u, q_ext)
        if self._nu == 5:
            rates = xa[5:10]
        else:
            q, uu = self._q_u(xa, None)
            rates = self._terms(q, uu)[2][:5, :] @ np.array(uu)
        return np.concatenate([rates, acc])

    def energy(self, x: np.ndarray) -> float:
        """Kinetic plus potential energy [J]; zero potential at the ball centre's height."""
        q, u = self._q_u(x, None)
        return float(self._num.energy(q, u, self._p)[0])

    def external_generalized_force(
        self, x: np.ndarray, force: np.ndarray, height: float, torque: np.ndarray
    ) -> np.ndarray:
        """Generalised forces, shape (5,), of a force and a torque acting on the body.

        Parameters
        ----------
        x : ndarray, shape (10,)
            State.
        force : ndarray, shape (3,)
            Force on the body in world axes [N], applied at ``height`` above the ball centre
            along the body's z axis.
        height : float
            Point of application along body z [m].
        torque : ndarray, shape (3,)
            Pure torque on the body in world axes [N m].

        Returns
        -------
        ndarray, shape (5,)
            Conjugate to [x, y, phi, theta, psi]: J_P^T force + J_w^T torque.
        """
        phi, theta, psi = (float(v) for v in np.asarray(x, dtype=float)[2:5])
        cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        cp, sp_ = math.cos(psi), math.sin(psi)
        rot = (np.array([[cp, -sp_, 0.0], [sp_, cp, 0.0], [0.0, 0.0, 1.0]])
               @ np.array([[ct, 0.0, st], [0.0, 1.0, 0.0], [-st, 0.0, ct]])
               @ np.array([[1.0, 0.0, 0.0], [0.0, cf, -sf], [0.0, sf, cf]]))
        e_body = np.array([[1.0, 0.0, -st], [0.0, cf, sf * ct], [0.0, -sf, cf * ct]])
        j_w = np.zeros((3, 5))
        j_w[:, 2:5] = rot @ e_body                     # omega_body (world) = J_w s_dot
        lever = height * rot[:, 2]
        skew = np.array([[0.0, -lever[2], lever[1]], [lever[2], 0.0, -lever[0]],
                         [-lever[1], lever[0], 0.0]])
        j_p = -skew @ j_w                              # omega x lever
        j_p[0, 0] += 1.0
        j_p[1, 1] += 1.0
        return j_p.T @ np.asarray(force, dtype=float) + j_w.T @ np.asarray(torque, dtype=float)

    def linearize(
        self, x0: np.ndarray | None = None, u0: np.ndarray | None = None, eps: float = 1e-6
    ) -> LinearModel:
        """Linear model by central finite differences of :meth:`dynamics`.

        Parameters
        ----------
        x0 : ndarray, shape (10,), optional
            Operating state (zeros by default).
        u0 : ndarray, shape (n_inputs,), optional
            Operating input (zeros by default).
        eps : float
            Relative step (:func:`ballbot.analysis.linearize.finite_difference_jacobians`).

        Returns
        -------
        LinearModel
        """
        from ballbot.core.linear import LinearModel, finite_difference_jacobians

        x0 = np.zeros(10) if x0 is None else np.asarray(x0, dtype=float)
        u0 = np.zeros(len(self.inputs)) if u0 is None else np.asarray(u0, dtype=float)
        a, b = finite_difference_jacobians(lambda x, u: self.dynamics(0.0, x, u), x0, u0, eps)
        return LinearModel(A=a, B=b, state=self.state, inputs=self.inputs, x0=x0, u0=u0)
