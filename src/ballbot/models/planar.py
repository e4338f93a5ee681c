"""Planar (decoupled) ballbot model after Pham et al. 2018, derived from first principles (SymPy).

The 3D ballbot is split, as in Pham et al. (eq. 7-13 and the sidebar "Nonlinear Dynamic Equation
of the Two-Dimensional Ball Segway"), into three independent planar systems:

* the y-z plane, coordinates (y, phi)   -- Pham's q_x = [y_k, theta_x];
* the x-z plane, coordinates (x, theta) -- Pham's q_y = [x_k, theta_y];
* yaw, coordinate psi                   -- Pham's theta_z.

Each plane is derived symbolically (Euler-Lagrange on a Lagrangian built from positions and
angular velocities, see :func:`derive_plane`) with *symbolic* parameters, so one derivation serves
every robot; numeric parameters are passed at run time. The result is exposed in manipulator form

    M(q) q_ddot + C(q, q_dot) q_dot + D(q_dot) + G(q) = Q T

per plane (:class:`PlaneEquations`) and for the assembled 5-DOF system
(:func:`manipulator_form`), where T = [T_x, T_y, T_z] is the drive torque on the ball in body
axes. Fast numeric functions are generated once per process with ``lambdify(..., cse=True)``, on
first use (importing this module derives nothing and does not even import SymPy).

Conventions (:mod:`ballbot.models.states`, :mod:`ballbot.params`):

* y-z plane: ball centre at horizontal position y, body centre of mass at
  (y - l sin(phi), l cos(phi)) relative to the ball centre's height; ball angular velocity about
  x is -y_dot / r_k (rolling without slip).
* x-z plane: body centre of mass at (x + l sin(theta), l cos(theta)); ball angular velocity about
  y is +x_dot / r_k.
* Ball angular velocity relative to the body (body axes, decoupled):
  omega_rel = [-y_dot / r_k - phi_dot, x_dot / r_k - theta_dot, -psi_dot] (the ball's spin about
  the vertical is locked at zero, as in the 5-DOF 3D model).
* Drive: actuator speeds psi_dot_i = W omega_rel (:func:`ballbot.drives.wheel_speed_matrix`);
  the drive torque on the ball is T = W^T tau (tau: motor torques at the wheel axles, the plant
  inputs), with the reaction -T on the body. Its generalised forces follow from the virtual power
  T . omega_rel.
* Actuator kinetic energy: 1/2 I_a |W omega_rel|^2 with I_a the axle inertia of one wheel
  (roller). Only the wheels' spin *relative to the body* is counted, as Pham does: their rotation
  together with the body is part of the body's inertia. So only K = I_a W^T W enters. The
  decoupled model keeps its diagonal K_xx (y-z plane), K_yy (x-z plane), K_zz (yaw) and drops the
  off-diagonal entries, which couple the planes (they are zero for symmetric layouts of three or
  more equally spaced omniwheels). For Pham's robot K_xx = 3/2 I_w (r_k cos(alpha) / r_w)^2,
  which reproduces Pham's T_wx, and K_zz = 3 I_w (r_k sin(alpha) / r_w)^2.
* Friction (:class:`ballbot.params.Friction`): ball-ground viscous b_g and Coulomb d_g act on the
  ball centre's horizontal velocity, per plane (force on the ball); ball-body viscous b_b and
  Coulomb d_b act on omega_rel, per component (torque on the ball, reaction on the body). Pham's
  D(q_dot) instead puts the "ball-body" friction on theta_x (theta_y) alone; the relative rotation
  used here is what a bearing-like contact between ball and body dissipates (zero when ball and
  body turn together). See :func:`coulomb` for the smoothing of the Coulomb law.

Limits of the decoupled model: the planes ignore each other and the yaw angle (exact for motion in
one plane at psi = 0, Pham's assumption); the body's products of inertia and the off-diagonal
actuator inertia are dropped; the ball's spin about the vertical is locked. For large yaw angles
or combined tilts use the 3D plant.
"""

from __future__ import annotations

import functools
import math
import operator
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from ballbot.drives import wheel_speed_matrix
from ballbot.models import codegen, states
from ballbot.models.states import Signal
from ballbot.params import DirectDrive, RobotParams

if TYPE_CHECKING:
    import sympy as sp

    from ballbot.core.linear import LinearModel

#: Symbolic parameters of the derivation, in the order of the numeric parameter vector.
PARAMETERS: tuple[Signal, ...] = (
    Signal("m_k", "kg", "ball mass"),
    Signal("r_k", "m", "ball radius"),
    Signal("I_k", "kg m^2", "ball moment of inertia"),
    Signal("m_a", "kg", "body mass"),
    Signal("l", "m", "ball centre to body centre of mass"),
    Signal("I_x", "kg m^2", "body inertia about x through its centre of mass"),
    Signal("I_y", "kg m^2", "body inertia about y through its centre of mass"),
    Signal("I_z", "kg m^2", "body inertia about z through its centre of mass"),
    Signal("K_xx", "kg m^2", "actuator inertia I_a (W^T W)_xx seen by omega_rel_x"),
    Signal("K_yy", "kg m^2", "actuator inertia I_a (W^T W)_yy seen by omega_rel_y"),
    Signal("K_zz", "kg m^2", "actuator inertia I_a (W^T W)_zz seen by omega_rel_z"),
    Signal("g", "m/s^2", "gravitational acceleration"),
    Signal("b_g", "N s/m", "ball-ground viscous friction"),
    Signal("d_g", "N", "ball-ground Coulomb friction"),
    Signal("b_b", "N m s/rad", "ball-body viscous friction on omega_rel"),
    Signal("d_b", "N m", "ball-body Coulomb friction on omega_rel"),
    Signal("v_s", "m/s or rad/s", "Coulomb smoothing velocity"),
)
PARAMETER_NAMES: tuple[str, ...] = tuple(p.name for p in PARAMETERS)

#: Generalised coordinates of each plane, as indices into q = [x, y, phi, theta, psi].
PLANE_COORDINATES: dict[str, tuple[int, ...]] = {"xz": (0, 3), "yz": (1, 2), "yaw": (4,)}
#: Which drive-torque component (index into T = [T_x, T_y, T_z]) drives each plane.
PLANE_TORQUE: dict[str, int] = {"yz": 0, "xz": 1, "yaw": 2}


def omega_rel_jacobian(ball_radius: float) -> np.ndarray:
    """J such that omega_rel = J @ q_dot (body axes, decoupled), shape (3, 5).

    Its transpose maps the drive torque on the ball to generalised forces (virtual power
    T . omega_rel).
    """
    r = ball_radius
    return np.array([
        [0.0, -1.0 / r, -1.0, 0.0, 0.0],
        [1.0 / r, 0.0, 0.0, -1.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, -1.0],
    ])


def coulomb(velocity: Any, coefficient: Any, smoothing: Any) -> Any:
    """Smoothed Coulomb friction, d * tanh(v / v_s) (SymPy or NumPy).

    The ideal law d * sign(v) is discontinuous at v = 0: the right-hand side of the ODE is then
    not Lipschitz, a sticking phase needs a set-valued law (or event handling), and
    error-controlled integrators (RK45, DOP853, LSODA) shrink their step to nothing while chattering
    around v = 0. The smooth law d * tanh(v / v_s) is analytic, bounded by d, equals d sign(v) to
    within 0.1 % for |v| > 4 v_s, and acts as a stiff viscous damper of slope d / v_s near rest
    (so true sticking becomes slow creep, of speed about v_s * F / d under a force F < d). A small
    v_s (``friction.smoothing_velocity``, default 1e-3) is closer to the ideal law but stiffer.

    Parameters
    ----------
    velocity : sympy expression or float or ndarray
        The sliding velocity v [m/s or rad/s].
    coefficient : sympy expression or float
        Coulomb force or torque d [N or N m].
    smoothing : sympy expression or float
        v_s [m/s or rad/s], > 0.
    """
    if _is_sympy(velocity, coefficient, smoothing):
        import sympy as sp

        return coefficient * sp.tanh(velocity / smoothing)
    return coefficient * np.tanh(np.asarray(velocity) / smoothing)


def _is_sympy(*values: Any) -> bool:
    import sys

    sp = sys.modules.get("sympy")  # a SymPy value implies SymPy is imported; never import it here
    return sp is not None and any(isinstance(v, sp.Basic) for v in values)


# --------------------------------------------------------------------------------------------
# Symbolic derivation
# --------------------------------------------------------------------------------------------


@functools.cache
def parameter_symbols() -> dict[str, sp.Symbol]:
    """The symbolic parameters (:data:`PARAMETERS`), by name; all positive reals."""
    import sympy as sp

    return {name: sp.Symbol(name, positive=True) for name in PARAMETER_NAMES}


@functools.cache
def coordinate_symbols() -> dict[str, tuple[sp.Symbol, ...]]:
    """Symbols of q, q_dot, q_ddot (``"q"``, ``"qd"``, ``"qdd"``), the drive torque on the ball
    ``"T"`` = (T_x, T_y, T_z) [N m, body axes] and external generalised forces ``"Q_ext"``, in
    the order of :data:`ballbot.models.states.COORDINATES`; plus ``"phi_z"`` (ball spin about the
    vertical, its rate and acceleration) for the free-spin yaw variant."""
    import sympy as sp

    names = [s.name for s in states.COORDINATES]
    return {
        "q": tuple(sp.Symbol(n, real=True) for n in names),
        "qd": tuple(sp.Symbol(f"{n}_dot", real=True) for n in names),
        "qdd": tuple(sp.Symbol(f"{n}_ddot", real=True) for n in names),
        "T": tuple(sp.Symbol(f"T_{a}", real=True) for a in "xyz"),
        "Q_ext": tuple(sp.Symbol(f"Q_ext_{n}", real=True) for n in names),
        "phi_z": tuple(sp.Symbol(n, real=True) for n in ("phi_z", "phi_z_dot", "phi_z_ddot")),
    }


@dataclass(frozen=True, eq=False)
class PlaneEquations:
    """One planar subsystem in manipulator form, symbolic (SymPy).

    M(q) q_ddot + C(q, q_dot) q_dot + D(q_dot) + G(q) = Q * torque

    Attributes
    ----------
    name : str
        ``"yz"``, ``"xz"``, ``"yaw"`` or ``"yaw-free-spin"``.
    q, qd, qdd : tuple of sympy.Symbol
        Coordinates of the plane, their rates and accelerations.
    torque : sympy.Symbol
        The drive-torque component on the ball (body axes) that drives the plane [N m].
    omega_rel : sympy.Expr
        The component of the ball's angular velocity relative to the body that the plane sees.
    kinetic_energy, potential_energy : sympy.Expr
        T and V [J]; V is zero at the ball centre's height.
    M : sympy.Matrix, shape (n, n)
        Mass matrix, the Hessian of T in q_dot.
    C : sympy.Matrix, shape (n, n)
        Coriolis-centrifugal matrix from the Christoffel symbols of M (so M_dot - 2 C is skew).
    D : sympy.Matrix, shape (n, 1)
        Friction: minus the generalised friction forces (viscous + smoothed Coulomb).
    G : sympy.Matrix, shape (n, 1)
        Gravity vector dV/dq.
    Q : sympy.Matrix, shape (n, 1)
        Generalised force per unit drive torque, d omega_rel / d q_dot.
    """

    name: str
    q: tuple[sp.Symbol, ...]
    qd: tuple[sp.Symbol, ...]
    qdd: tuple[sp.Symbol, ...]
    torque: sp.Symbol
    omega_rel: sp.Expr
    kinetic_energy: sp.Expr
    potential_energy: sp.Expr
    M: sp.Matrix
    C: sp.Matrix
    D: sp.Matrix
    G: sp.Matrix
    Q: sp.Matrix

    def forcing(self) -> sp.Matrix:
        """Q * torque - C q_dot - D - G, so that M q_ddot = forcing."""
        import sympy as sp

        return self.Q * self.torque - self.C * sp.Matrix(self.qd) - self.D - self.G

    def residual(self) -> sp.Matrix:
        """M q_ddot - forcing (zero along solutions)."""
        import sympy as sp

        return self.M * sp.Matrix(self.qdd) - self.forcing()

    def accelerations(self) -> sp.Matrix:
        """q_ddot solved symbolically, M^-1 forcing (small systems only)."""
        import sympy as sp

        return sp.simplify(self.M.LUsolve(self.forcing()))

    def lagrange_residual(self) -> sp.Matrix:
        """d/dt dL/dq_dot - dL/dq + D - Q torque, computed directly from L = T - V.

        An independent check of M, C and G: it equals :meth:`residual` identically.
        """
        import sympy as sp

        lag = self.kinetic_energy - self.potential_energy
        out = []
        for i, (qi, qdi) in enumerate(zip(self.q, self.qd, strict=True)):
            p = sp.diff(lag, qdi)
            dpdt = sum(
                sp.diff(p, qj) * qdj + sp.diff(p, qdj) * qddj
                for qj, qdj, qddj in zip(self.q, self.qd, self.qdd, strict=True)
            )
            out.append(dpdt - sp.diff(lag, qi) + self.D[i] - self.Q[i] * self.torque)
        return sp.Matrix(out)


def _manipulator(
    name: str,
    q: Sequence[sp.Symbol],
    qd: Sequence[sp.Symbol],
    qdd: Sequence[sp.Symbol],
    kinetic: sp.Expr,
    potential: sp.Expr,
    omega_rel: sp.Expr,
    ground_velocity: sp.Expr | None,
    torque: sp.Symbol,
) -> PlaneEquations:
    """Euler-Lagrange by hand: M = Hessian of T, C from Christoffel symbols, G = grad V, and the
    generalised forces of drive and friction from the virtual power (partial velocities)."""
    import sympy as sp

    p = parameter_symbols()
    n = len(q)
    kinetic = sp.expand(kinetic)
    M = sp.Matrix(n, n, lambda i, j: sp.trigsimp(sp.diff(kinetic, qd[i], qd[j])))
    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = sp.simplify(sum(
                (sp.diff(M[k, j], q[i]) + sp.diff(M[k, i], q[j]) - sp.diff(M[i, j], q[k]))
                * qd[i] / 2
                for i in range(n)
            ))
    G = sp.Matrix([sp.diff(potential, qi) for qi in q])
    # Partial velocities: the drive torque and the ball-body friction torque act through
    # omega_rel, the ground friction force through the ball centre's horizontal velocity.
    d_omega = sp.Matrix([sp.diff(omega_rel, v) for v in qd])
    friction_torque = -p["b_b"] * omega_rel - coulomb(omega_rel, p["d_b"], p["v_s"])
    generalised_friction = friction_torque * d_omega
    if ground_velocity is not None:
        d_ground = sp.Matrix([sp.diff(ground_velocity, v) for v in qd])
        ground_force = -p["b_g"] * ground_velocity - coulomb(ground_velocity, p["d_g"], p["v_s"])
        generalised_friction += ground_force * d_ground
    return PlaneEquations(
        name=name, q=tuple(q), qd=tuple(qd), qdd=tuple(qdd), torque=torque,
        omega_rel=omega_rel, kinetic_energy=kinetic, potential_energy=potential,
        M=M, C=C, D=-generalised_friction, G=G, Q=d_omega,
    )


@functools.cache
def derive_plane(plane: str) -> PlaneEquations:
    """Derive the y-z (``"yz"``) or x-z (``"xz"``) planar ballbot, symbolically.

    Ball (mass m_k, inertia I_k, rolling without slip on a horizontal floor), body (mass m_a,
    centre of mass at distance l from the ball centre, inertia I_x or I_y about its centre of mass)
    and the actuators' spin relative to the body (inertia K_xx or K_yy seen by omega_rel):

    * y-z: q = (y, phi), COM (y - l sin phi, l cos phi), omega_ball = -y_dot/r_k,
      omega_rel = -y_dot/r_k - phi_dot, driven by T_x;
    * x-z: q = (x, theta), COM (x + l sin theta, l cos theta), omega_ball = x_dot/r_k,
      omega_rel = x_dot/r_k - theta_dot, driven by T_y.

    T = 1/2 m_k v^2 + 1/2 I_k omega_ball^2 + 1/2 m_a |v_com|^2 + 1/2 I omega_body^2
    + 1/2 K omega_rel^2 and V = m_a g z_com; see :func:`_manipulator` for the rest.
    """
    import sympy as sp

    if plane not in ("yz", "xz"):
        raise ValueError(f"unknown plane '{plane}' (planes: 'yz', 'xz')")
    p = parameter_symbols()
    c = coordinate_symbols()
    i_s, i_a = PLANE_COORDINATES[plane]
    q = (c["q"][i_s], c["q"][i_a])
    qd = (c["qd"][i_s], c["qd"][i_a])
    qdd = (c["qdd"][i_s], c["qdd"][i_a])
    s, a = q
    if plane == "yz":
        com = sp.Matrix([s - p["l"] * sp.sin(a), p["l"] * sp.cos(a)])
        omega_ball = -qd[0] / p["r_k"]
        inertia, k_act = p["I_x"], p["K_xx"]
    else:
        com = sp.Matrix([s + p["l"] * sp.sin(a), p["l"] * sp.cos(a)])
        omega_ball = qd[0] / p["r_k"]
        inertia, k_act = p["I_y"], p["K_yy"]
    v_com = com.jacobian(sp.Matrix(q)) * sp.Matrix(qd)
    omega_rel = omega_ball - qd[1]
    kinetic = (
        p["m_k"] * qd[0] ** 2 / 2
        + p["I_k"] * omega_ball**2 / 2
        + p["m_a"] * v_com.dot(v_com) / 2
        + inertia * qd[1] ** 2 / 2
        + k_act * omega_rel**2 / 2
    )
    potential = p["m_a"] * p["g"] * com[1]
    return _manipulator(plane, q, qd, qdd, kinetic, potential, omega_rel, qd[0],
                        c["T"][PLANE_TORQUE[plane]])


@functools.cache
def derive_yaw(free_ball_spin: bool = False) -> PlaneEquations:
    """Derive the yaw subsystem, symbolically.

    Locked ball spin (the plant's model): q = (psi,), T = 1/2 (I_z + K_zz) psi_dot^2 with
    omega_rel_z = -psi_dot, so (I_z + K_zz) psi_ddot = -T_z - friction.

    Free ball spin (``free_ball_spin=True``, Pham's eq. 13 as corrected in errata D18): an extra
    coordinate phi_z, the ball's spin about the vertical (inertia I_k, no friction with the floor),
    q = (phi_z, psi), omega_rel_z = phi_z_dot - psi_dot,
    T = 1/2 I_k phi_z_dot^2 + 1/2 I_z psi_dot^2 + 1/2 K_zz omega_rel_z^2.
    """
    p = parameter_symbols()
    c = coordinate_symbols()
    psi, psid, psidd = c["q"][4], c["qd"][4], c["qdd"][4]
    if free_ball_spin:
        phz, phzd, phzdd = c["phi_z"]
        omega_rel = phzd - psid
        kinetic = (p["I_k"] * phzd**2 + p["I_z"] * psid**2 + p["K_zz"] * omega_rel**2) / 2
        return _manipulator("yaw-free-spin", (phz, psi), (phzd, psid), (phzdd, psidd), kinetic,
                            0, omega_rel, None, c["T"][2])
    omega_rel = -psid
    kinetic = (p["I_z"] * psid**2 + p["K_zz"] * omega_rel**2) / 2
    return _manipulator("yaw", (psi,), (psid,), (psidd,), kinetic, 0, omega_rel, None, c["T"][2])


@dataclass(frozen=True, eq=False)
class ManipulatorForm:
    """The assembled 5-DOF decoupled model, symbolic.

    M(q) q_ddot + C(q, q_dot) q_dot + D(q_dot) + G(q) = Q T + Q_ext, with q = [x, y, phi, theta,
    psi] and T = [T_x, T_y, T_z] the drive torque on the ball in body axes.

    Attributes
    ----------
    M, C : sympy.Matrix, shape (5, 5)
    D, G : sympy.Matrix, shape (5, 1)
    Q : sympy.Matrix, shape (5, 3)
        Equal to :func:`omega_rel_jacobian` transposed.
    kinetic_energy, potential_energy : sympy.Expr
    planes : dict of str to PlaneEquations
    """

    M: sp.Matrix
    C: sp.Matrix
    D: sp.Matrix
    G: sp.Matrix
    Q: sp.Matrix
    kinetic_energy: sp.Expr
    potential_energy: sp.Expr
    planes: dict[str, PlaneEquations]

    def forcing(self) -> sp.Matrix:
        """Q T + Q_ext - C q_dot - D - G, with the symbols of :func:`coordinate_symbols`."""
        import sympy as sp

        c = coordinate_symbols()
        return (self.Q * sp.Matrix(c["T"]) + sp.Matrix(c["Q_ext"]) - self.C * sp.Matrix(c["qd"])
                - self.D - self.G)


@functools.cache
def manipulator_form() -> ManipulatorForm:
    """Assemble the planes of :func:`derive_plane` and :func:`derive_yaw` into 5-DOF form."""
    import sympy as sp

    planes = {"xz": derive_plane("xz"), "yz": derive_plane("yz"), "yaw": derive_yaw(False)}
    M, C = sp.zeros(5, 5), sp.zeros(5, 5)
    D, G, Q = sp.zeros(5, 1), sp.zeros(5, 1), sp.zeros(5, 3)
    for name, eqs in planes.items():
        idx = PLANE_COORDINATES[name]
        for a, i in enumerate(idx):
            D[i], G[i] = eqs.D[a], eqs.G[a]
            Q[i, PLANE_TORQUE[name]] = eqs.Q[a]
            for b, j in enumerate(idx):
                M[i, j], C[i, j] = eqs.M[a, b], eqs.C[a, b]
    return ManipulatorForm(
        M=M, C=C, D=D, G=G, Q=Q,
        kinetic_energy=sum((e.kinetic_energy for e in planes.values()), sp.Integer(0)),
        potential_energy=sum((e.potential_energy for e in planes.values()), sp.Integer(0)),
        planes=planes,
    )


# --------------------------------------------------------------------------------------------
# Generated numeric code
# --------------------------------------------------------------------------------------------


_MODEL_VERSION = 1
"""Version of the planar derivation; bump it when the equations change for the same inputs."""


def numeric_key() -> str:
    """Cache key of the generated module (:func:`ballbot.models.codegen.cache_key`)."""
    return codegen.cache_key({"model": "planar", "model_version": _MODEL_VERSION,
                              "source_sha256": codegen.source_digest(Path(__file__))})


def generate_source(key: str) -> str:
    """Derive the planar model and print its numeric module (scalar code, see ``codegen``).

    Functions, all on flat float sequences (q, qd, T, Q: coordinates, rates, drive torque on the
    ball, external generalised forces; p: :data:`PARAMETER_NAMES` values):

    * ``blocks(q, qd, T, Q, p)``: per block xz, yz, yaw the upper triangle of M and the forcing
      (12 values, the order :meth:`PlanarPlant._solve_blocks` reads);
    * ``energy(q, qd, p)``: (kinetic + potential energy,);
    * ``jac_forcing(q, qd, T, Q, p)``: dF/dx (5x10) then dF/dT (5x3), row-major;
    * ``jac_inertial(q, a, p)``: d(M a)/dq (5x5), row-major.
    """
    import sympy as sp

    c = coordinate_symbols()
    p = [parameter_symbols()[n] for n in PARAMETER_NAMES]
    q, qd, qdd, T, qe = (list(c[k]) for k in ("q", "qd", "qdd", "T", "Q_ext"))
    args = {"q": codegen.Arg("q", q), "qd": codegen.Arg("qd", qd), "T": codegen.Arg("T", T),
            "Q": codegen.Arg("Q", qe), "a": codegen.Arg("a", qdd), "p": codegen.Arg("p", p)}
    form = manipulator_form()
    forcing = form.forcing()
    blocks = []
    for name in ("xz", "yz", "yaw"):
        idx = PLANE_COORDINATES[name]
        blocks += [form.M[i, j] for a, i in enumerate(idx) for j in idx[a:]]
        blocks += [forcing[i] for i in idx]
    x = sp.Matrix(q + qd)
    jac_forcing = list(forcing.jacobian(x)) + list(forcing.jacobian(sp.Matrix(T)))
    jac_inertial = list((form.M * sp.Matrix(qdd)).jacobian(sp.Matrix(q)))
    a = args
    parts = [
        codegen.function_source("blocks", [a["q"], a["qd"], a["T"], a["Q"], a["p"]], blocks,
                                "M (upper triangle) and forcing of the xz, yz and yaw blocks."),
        codegen.function_source("energy", [a["q"], a["qd"], a["p"]],
                                [form.kinetic_energy + form.potential_energy],
                                "(Kinetic + potential energy,)."),
        codegen.function_source("jac_forcing", [a["q"], a["qd"], a["T"], a["Q"], a["p"]],
                                jac_forcing, "dF/dx (5x10) then dF/dT (5x3), row-major."),
        codegen.function_source("jac_inertial", [a["q"], a["a"], a["p"]], jac_inertial,
                                "d(M a)/dq (5x5), row-major."),
    ]
    details = (f"Model: decoupled planar ballbot (xz, yz, yaw).\n"
               f"Parameters p ({len(p)}): {', '.join(PARAMETER_NAMES)}.")
    header = codegen.module_header("Numeric code of the planar ballbot model.", key, details)
    return header + "\n\n".join(parts)


@functools.cache
def _numeric() -> ModuleType:
    """The generated numeric module, from memory, the disk cache, or derived (SymPy) once."""
    key = numeric_key()
    return codegen.load_or_generate("planar", key, lambda: generate_source(key))


def actuator_inertia_matrix(robot: RobotParams) -> np.ndarray:
    """K = I_a W^T W, the actuators' kinetic energy 1/2 omega_rel^T K omega_rel, shape (3, 3).

    [kg m^2]. The planar model uses its diagonal only.
    """
    w = wheel_speed_matrix(robot.drive, robot.ball.radius)
    return robot.drive.actuator_inertia * w.T @ w


def numeric_parameters(robot: RobotParams) -> dict[str, float]:
    """Values of the symbolic parameters (:data:`PARAMETERS`) for a robot, SI units."""
    k = actuator_inertia_matrix(robot)
    f = robot.friction
    ix, iy, iz = robot.body.inertia
    return {
        "m_k": robot.ball.mass, "r_k": robot.ball.radius, "I_k": robot.ball.inertia,
        "m_a": robot.body.mass, "l": robot.body.com_height, "I_x": ix, "I_y": iy, "I_z": iz,
        "K_xx": float(k[0, 0]), "K_yy": float(k[1, 1]), "K_zz": float(k[2, 2]),
        "g": robot.gravity,
        "b_g": f.ball_ground_viscous, "d_g": f.ball_ground_coulomb,
        "b_b": f.ball_body_viscous, "d_b": f.ball_body_coulomb, "v_s": f.smoothing_velocity,
    }


_ZERO5 = [0.0] * 5


class PlanarPlant:
    """Pham et al.'s decoupled planar ballbot as a :class:`ballbot.models.base.Plant`.

    Parameters
    ----------
    robot : RobotParams
        The robot. Any drive works: its actuator inertia enters through K = I_a W^T W (diagonal
        only), its torques through T = W^T tau.

    Attributes
    ----------
    robot : RobotParams
    name : str
        ``"planar"``.
    state : tuple of Signal
        :data:`ballbot.models.states.STATE`.
    inputs : tuple of Signal
        Motor torques at the wheel axles (or T_x, T_y, T_z for a direct drive) [N m].
    parameters : dict of str to float
        The numeric parameters (:func:`numeric_parameters`).
    ball_torque_matrix : ndarray, shape (3, n_inputs)
        W^T: drive torque on the ball (body axes) per unit input.

    Notes
    -----
    The symbolic derivation and code generation run on the first plant method call in a process
    (about a second), never at import.
    """

    name = "planar"

    def __init__(self, robot: RobotParams) -> None:
        self.robot = robot
        self.state = states.STATE
        drive = robot.drive
        self.inputs = states.actuator_signals(drive.n_actuators,
                                              direct=isinstance(drive, DirectDrive))
        self.parameters = numeric_parameters(robot)
        self._p = [self.parameters[n] for n in PARAMETER_NAMES]
        self.ball_torque_matrix = wheel_speed_matrix(drive, robot.ball.radius).T
        self._wt_rows = self.ball_torque_matrix.tolist()
        self._n_inputs = len(self.inputs)
        self._B = omega_rel_jacobian(robot.ball.radius).T @ self.ball_torque_matrix
        self._B.setflags(write=False)

    def _torque(self, u: Any) -> list[float]:
        uu = np.asarray(u, dtype=float).tolist()
        if len(uu) != self._n_inputs:
            raise ValueError(f"u must have {self._n_inputs} entries, got {len(uu)}")
        # map(mul) sums in the same order as a generator expression, at a third of its cost
        return [sum(map(operator.mul, row, uu)) for row in self._wt_rows]

    def _blocks(self, x: Any, torque: list[float], q_ext: Any) -> list[float]:
        xs = np.asarray(x, dtype=float).tolist()
        qe = _ZERO5 if q_ext is None else np.asarray(q_ext, dtype=float).tolist()
        return _numeric().blocks(xs[:5], xs[5:], torque, qe, self._p)

    @staticmethod
    def _solve_blocks(b: list[float]) -> tuple[float, float, float, float, float]:
        """q_ddot from the block outputs (2x2 solves by Cramer's rule, exact and fast)."""
        m11, m12, m22, f1, f2, n11, n12, n22, h1, h2, mz, fz = b
        det = m11 * m22 - m12 * m12
        xdd = (m22 * f1 - m12 * f2) / det
        thdd = (m11 * f2 - m12 * f1) / det
        det = n11 * n22 - n12 * n12
        ydd = (n22 * h1 - n12 * h2) / det
        phdd = (n11 * h2 - n12 * h1) / det
        return xdd, ydd, phdd, thdd, fz / mz

    def dynamics(
        self, t: float, x: np.ndarray, u: np.ndarray, q_ext: np.ndarray | None = None
    ) -> np.ndarray:
        """State derivative, shape (10,).

        Parameters
        ----------
        t : float
            Time [s] (unused).
        x : ndarray, shape (10,)
            State, :data:`ballbot.models.states.STATE`.
        u : ndarray, shape (n_inputs,)
            Motor torques [N m].
        q_ext : ndarray, shape (5,), optional
            External generalised forces (:meth:`external_generalized_force`).
        """
        xs = np.asarray(x, dtype=float).tolist()
        qe = _ZERO5 if q_ext is None else np.asarray(q_ext, dtype=float).tolist()
        b = _numeric().blocks(xs[:5], xs[5:], self._torque(u), qe, self._p)
        return np.array(xs[5:] + list(self._solve_blocks(b)))

    def external_generalized_force(
        self, x: np.ndarray, force: np.ndarray, height: float, torque: np.ndarray
    ) -> np.ndarray:
        """Generalised forces, shape (5,), of a force and a torque on the body (world axes).

        Per plane, the force acts at (y - h sin phi, h cos phi) (y-z) and
        (x + h sin theta, h cos theta) (x-z), h = ``height``:
        Q_x = F_x, Q_y = F_y, Q_phi = -F_y h cos(phi) - F_z h sin(phi) + M_x,
        Q_theta = F_x h cos(theta) - F_z h sin(theta) + M_y, Q_psi = M_z.
        """
        fx, fy, fz = (float(v) for v in force)
        mx, my, mz = (float(v) for v in torque)
        phi, theta = float(x[2]), float(x[3])
        h = float(height)
        return np.array([
            fx,
            fy,
            -fy * h * math.cos(phi) - fz * h * math.sin(phi) + mx,
            fx * h * math.cos(theta) - fz * h * math.sin(theta) + my,
            mz,
        ])

    def energy(self, x: np.ndarray) -> float:
        """Kinetic plus potential energy of the decoupled model [J].

        The sum of the three planes' energies (each conserved on its own without friction and
        input), so the body's mass appears in both tilting planes. The potential is zero with
        the body's centre of mass at the ball centre's height, so the upright rest state has
        energy 2 m_a g l (one m_a g l cos per tilting plane).
        """
        xs = np.asarray(x, dtype=float).tolist()
        return float(_numeric().energy(xs[:5], xs[5:], self._p)[0])

    def mass_matrix(self, x: np.ndarray) -> np.ndarray:
        """M(q), shape (5, 5) [kg, kg m, kg m^2]."""
        b = self._blocks(x, [0.0, 0.0, 0.0], None)
        m = np.zeros((5, 5))
        for k, name in enumerate(("xz", "yz")):
            i, j = PLANE_COORDINATES[name]
            m11, m12, m22 = b[5 * k: 5 * k + 3]
            m[i, i], m[i, j], m[j, i], m[j, j] = m11, m12, m12, m22
        m[4, 4] = b[10]
        return m

    def bias(self, x: np.ndarray) -> np.ndarray:
        """h(q, q_dot) = C q_dot + D + G, shape (5,), so that M q_ddot + h = B u."""
        b = self._blocks(x, [0.0, 0.0, 0.0], None)
        h = np.zeros(5)
        for k, name in enumerate(("xz", "yz")):
            i, j = PLANE_COORDINATES[name]
            h[i], h[j] = -b[5 * k + 3], -b[5 * k + 4]
        h[4] = -b[11]
        return h

    def input_matrix(self, x: np.ndarray | None = None) -> np.ndarray:
        """B = J_rel^T W^T, shape (5, n_inputs): generalised forces per unit motor torque.

        Constant (independent of ``x``).
        """
        return self._B

    def linearize(
        self, x0: np.ndarray | None = None, u0: np.ndarray | None = None
    ) -> LinearModel:
        """Jacobians of :meth:`dynamics` at (x0, u0) from the symbolic derivatives.

        With M(q) q_ddot = F(x, T), d q_ddot / dx = M^-1 (dF/dx - d(M a)/dx at a = q_ddot), all
        derivatives generated symbolically (no finite differences). Defaults: upright at rest,
        zero torque. Coulomb friction linearises to the viscous slope d / v_s at zero velocity.

        Returns
        -------
        LinearModel
            A (10, 10), B (10, n_inputs), with this plant's state and input signals.
        """
        from ballbot.core.linear import LinearModel

        x0 = np.zeros(states.N_X) if x0 is None else np.asarray(x0, dtype=float)
        u0 = np.zeros(len(self.inputs)) if u0 is None else np.asarray(u0, dtype=float)
        if x0.shape != (states.N_X,) or u0.shape != (len(self.inputs),):
            raise ValueError(f"x0 must have shape ({states.N_X},) and u0 ({len(self.inputs)},)")
        torque = self._torque(u0)
        q, qd = x0[:5].tolist(), x0[5:].tolist()
        qdd = self.dynamics(0.0, x0, u0)[5:]
        num = _numeric()
        jac = np.array(num.jac_forcing(q, qd, torque, _ZERO5, self._p))
        dfdx, dfdt = jac[:50].reshape(5, 10), jac[50:].reshape(5, 3)
        dmdq = np.array(num.jac_inertial(q, qdd.tolist(), self._p)).reshape(5, 5)
        dfdx[:, :5] -= dmdq
        m = self.mass_matrix(x0)
        a = np.zeros((states.N_X, states.N_X))
        a[:5, 5:] = np.eye(5)
        a[5:, :] = np.linalg.solve(m, dfdx)
        b = np.zeros((states.N_X, len(self.inputs)))
        b[5:, :] = np.linalg.solve(m, np.asarray(dfdt, dtype=float) @ self.ball_torque_matrix)
        return LinearModel(A=a, B=b, state=self.state, inputs=self.inputs, x0=x0, u0=u0)
