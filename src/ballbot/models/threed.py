"""The 3D nonlinear ballbot: ball rolling without slip on flat ground, a rigid body on top.

Generalised coordinates q = [x, y, phi, theta, psi] (:mod:`ballbot.models.states`): the ball
centre in world axes and the body's Tait-Bryan angles, R = Rz(psi) Ry(theta) Rx(phi) from body to
world. The equations are derived with Kane's method (:class:`sympy.physics.mechanics.KanesMethod`,
generalised speeds u = q_dot) into the manipulator form

    M(q) q_ddot + h(q, q_dot) = B(q) tau + q_ext,

printed once as scalar Python code (common subexpressions eliminated) and cached on disk by
:mod:`ballbot.models.codegen`. Importing this module derives nothing; the first
:class:`Ballbot3D` of a given structure loads (or, the very first time, derives and writes) the
generated module.

One derivation serves every drive: the drive enters only through the wheel-inertia matrix
K = I_a W^T W (a run-time parameter, 6 numbers) and the drive torque on the ball T = W^T tau
(body axes, computed numerically before the generated code is called), with W from
:func:`ballbot.drives.wheel_speed_matrix`. The derivation, every assumption and the conventions
are written down in ``docs/model-3d.md``.

Options (each a different generated module):

* ``ball_spin="neglected"`` (default, 5 DOF): the ball does not spin about the world vertical,
  omega_ball = [-y_dot / r, x_dot / r, 0] (world axes), as in all four papers.
* ``ball_spin="free"`` (6 DOF): the ball's spin rate about the vertical is a further generalised
  speed, resisted by viscous pivot friction; the state gets two more entries at its end
  (``sigma``, ``sigma_dot``).
* friction on or off: chosen from the robot (off when :attr:`Friction.is_frictionless` and no
  pivot friction), so frictionless robots run the shorter code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from ballbot.drives import wheel_speed_matrix
from ballbot.errors import BallbotInputError
from ballbot.models import codegen
from ballbot.models.states import STATE, Signal, actuator_signals
from ballbot.params import DirectDrive, RobotParams

if TYPE_CHECKING:
    from ballbot.core.linear import LinearModel

BALL_SPIN_OPTIONS = ("neglected", "free")

PARAMETER_NAMES: tuple[str, ...] = (
    "g", "m_k", "r_k", "I_k", "m_a", "l",
    "J_xx", "J_yy", "J_zz", "J_xy", "J_xz", "J_yz",
    "K_xx", "K_yy", "K_zz", "K_xy", "K_xz", "K_yz",
    "b_g", "d_g", "b_b", "d_b", "v_s", "b_p",
)
"""Order of the run-time parameter vector (see :func:`parameter_vector`)."""

SPIN_STATE: tuple[Signal, ...] = (
    Signal("sigma", "rad", "ball spin angle about the world vertical (ball_spin='free')"),
    Signal("sigma_dot", "rad/s", "ball spin rate about the world vertical (ball_spin='free')"),
)

_MODEL_VERSION = 1  # bump when the equations change (the source hash below also guards this)


@dataclass(frozen=True)
class ModelOptions:
    """What decides the structure of the generated code (one cache entry per value).

    Attributes
    ----------
    ball_spin : {"neglected", "free"}
        Whether the ball's spin about the world vertical is held at zero (5 DOF) or free (6 DOF).
    friction : bool
        Whether the friction terms are generated.
    """

    ball_spin: str = "neglected"
    friction: bool = True

    def __post_init__(self) -> None:
        if self.ball_spin not in BALL_SPIN_OPTIONS:
            raise BallbotInputError(
                f"ball_spin must be one of {', '.join(BALL_SPIN_OPTIONS)}, not {self.ball_spin!r}"
            )

    @property
    def n_q(self) -> int:
        """Number of generalised coordinates (5 or 6)."""
        return 6 if self.ball_spin == "free" else 5

    @property
    def n_x(self) -> int:
        """Length of the state vector (10 or 12)."""
        return 2 * self.n_q

    def key(self) -> str:
        """Cache key of the generated module (:func:`ballbot.models.codegen.cache_key`)."""
        return codegen.cache_key(
            {
                "model": "threed",
                "model_version": _MODEL_VERSION,
                "ball_spin": self.ball_spin,
                "friction": self.friction,
                "source_sha256": codegen.source_digest(Path(__file__)),
            }
        )


def parameter_vector(robot: RobotParams, *, pivot_friction: float = 0.0) -> np.ndarray:
    """The run-time parameters of the generated code, in the order of :data:`PARAMETER_NAMES`.

    Parameters
    ----------
    robot : RobotParams
        The robot.
    pivot_friction : float
        Viscous friction of the ball's spin about the vertical [N m s/rad] (``ball_spin="free"``
        only).

    Returns
    -------
    ndarray, shape (24,)
        SI units. J_* are the entries of the body's inertia tensor about its centre of mass
        (``Body.inertia_tensor``, so J_xy = -I_xy); K_* are the entries of K = I_a W^T W.
    """
    w = wheel_speed_matrix(robot.drive, robot.ball.radius)
    k = robot.drive.actuator_inertia * (w.T @ w)
    j = robot.body.inertia_tensor
    f = robot.friction
    return np.array(
        [
            robot.gravity, robot.ball.mass, robot.ball.radius, robot.ball.inertia,
            robot.body.mass, robot.body.com_height,
            j[0, 0], j[1, 1], j[2, 2], j[0, 1], j[0, 2], j[1, 2],
            k[0, 0], k[1, 1], k[2, 2], k[0, 1], k[0, 2], k[1, 2],
            f.ball_ground_viscous, f.ball_ground_coulomb, f.ball_body_viscous,
            f.ball_body_coulomb, f.smoothing_velocity, pivot_friction,
        ],
        dtype=float,
    )


# --------------------------------------------------------------------------------------------
# Derivation (SymPy; only ever run to generate the cached module)


@dataclass(frozen=True)
class Derivation:
    """The symbolic model, in plain symbols (no functions of time).

    Attributes
    ----------
    options : ModelOptions
    q, u : tuple of Symbol
        Generalised coordinates and speeds (u = q_dot), length n_q.
    state : tuple of Symbol
        The plant's state vector in order: [x, y, phi, theta, psi, rates] and, for a free ball
        spin, [sigma, sigma_dot] at the end.
    params : tuple of Symbol
        In the order of :data:`PARAMETER_NAMES`.
    torque : tuple of Symbol
        (T_x, T_y, T_z), the drive torque on the ball in body axes.
    mass_matrix : Matrix, shape (n_q, n_q)
    forcing : Matrix, shape (n_q, 1)
        M(q) u_dot = forcing(q, u, T): gravity, gyroscopic, friction and drive terms.
    omega_rel : Matrix, shape (3, 1)
        Ball angular velocity relative to the body, body axes.
    energy : Expr
        Kinetic plus potential energy (potential zero with the body's centre of mass at the
        height of the ball centre).
    point_jacobian_0, point_jacobian_1 : Matrix, shape (3, n_q)
        d v_P / d u = J0 + h J1 for the body point P at height h on the body z axis (world axes).
    body_rotation_jacobian : Matrix, shape (3, n_q)
        d omega_body / d u, world axes.
    """

    options: ModelOptions
    q: tuple[Any, ...]
    u: tuple[Any, ...]
    state: tuple[Any, ...]
    params: tuple[Any, ...]
    torque: tuple[Any, ...]
    mass_matrix: Any
    forcing: Any
    omega_rel: Any
    energy: Any
    point_jacobian_0: Any
    point_jacobian_1: Any
    body_rotation_jacobian: Any


def derive(options: ModelOptions) -> Derivation:
    """Derive the equations of motion symbolically (a few seconds).

    Parameters
    ----------
    options : ModelOptions

    Returns
    -------
    Derivation
    """
    import sympy as sp
    import sympy.physics.mechanics as me

    free = options.ball_spin == "free"
    names = ["x", "y", "phi", "theta", "psi"] + (["sigma"] if free else [])
    qf = list(me.dynamicsymbols(" ".join(names)))
    uf = list(me.dynamicsymbols(" ".join(f"{n}_dot" for n in names)))
    phi, theta, psi = qf[2:5]
    ux, uy = uf[0], uf[1]

    pars = sp.symbols(" ".join(PARAMETER_NAMES), real=True)
    (g, m_k, r_k, i_k, m_a, ell, jxx, jyy, jzz, jxy, jxz, jyz,
     kxx, kyy, kzz, kxy, kxz, kyz, b_g, d_g, b_b, d_b, v_s, b_p) = pars
    torque = sp.symbols("T_x T_y T_z", real=True)

    n_frame = me.ReferenceFrame("N")
    body = me.ReferenceFrame("B")
    body.orient_body_fixed(n_frame, (psi, theta, phi), "ZYX")  # R = Rz(psi) Ry(theta) Rx(phi)
    kd = {qi.diff(me.dynamicsymbols._t): ui for qi, ui in zip(qf, uf, strict=True)}
    body.set_ang_vel(n_frame, body.ang_vel_in(n_frame).xreplace(kd))

    # The ball: only its angular velocity is needed (its inertia is isotropic, its orientation
    # never enters), so its frame is given an angular velocity and no orientation.
    ball = me.ReferenceFrame("K")
    spin = uf[5] if free else 0
    omega_k = -uy / r_k * n_frame.x + ux / r_k * n_frame.y + spin * n_frame.z
    ball.set_ang_vel(n_frame, omega_k)

    centre = me.Point("O")
    centre.set_vel(n_frame, ux * n_frame.x + uy * n_frame.y)
    com = centre.locatenew("G", ell * body.z)
    com.v2pt_theory(centre, n_frame, body)

    ball_body = me.RigidBody(
        "ball", centre, ball, m_k, (me.inertia(n_frame, i_k, i_k, i_k), centre)
    )
    body_body = me.RigidBody(
        "body", com, body, m_a, (me.inertia(body, jxx, jyy, jzz, jxy, jyz, jxz), com)
    )

    omega_rel_vec = omega_k - body.ang_vel_in(n_frame)
    w = sp.Matrix([omega_rel_vec.dot(body.x), omega_rel_vec.dot(body.y),
                   omega_rel_vec.dot(body.z)])
    w = w.applyfunc(sp.expand)

    drive = torque[0] * body.x + torque[1] * body.y + torque[2] * body.z
    contact = me.Vector(0)  # ball-body friction torque on the ball (body axes)
    loads: list[tuple[Any, Any]] = [(com, -m_a * g * n_frame.z)]
    pivot = me.Vector(0)
    if options.friction:
        # Viscous + smoothed Coulomb, per component (as the planar model: docs/model-3d.md).
        def ground_law(v: Any) -> Any:
            return b_g * v + d_g * sp.tanh(v / v_s)

        def contact_law(v: Any) -> Any:
            return b_b * v + d_b * sp.tanh(v / v_s)

        loads.append((centre, -ground_law(ux) * n_frame.x - ground_law(uy) * n_frame.y))
        contact = -(contact_law(w[0]) * body.x + contact_law(w[1]) * body.y
                    + contact_law(w[2]) * body.z)
        if free:
            pivot = -b_p * spin * n_frame.z
    loads += [(ball, drive + contact + pivot), (body, -(drive + contact))]

    km = me.KanesMethod(
        n_frame, q_ind=qf, u_ind=uf, kd_eqs=[qd - ui for qd, ui in kd.items()]
    )
    km.kanes_equations([ball_body, body_body], loads)
    mass = km.mass_matrix
    forcing = km.forcing

    # Wheels: kinetic energy 1/2 w^T K w of their spin relative to the body. Each wheel is a
    # rotor with speed W_i w; its generalised inertia force (Kane, as for any body) is
    # -(d psi_i/du)^T I_a psi_i_ddot, which sums to -A^T K (A u_dot + A_dot u), A = dw/du.
    kmat = sp.Matrix([[kxx, kxy, kxz], [kxy, kyy, kyz], [kxz, kyz, kzz]])
    a_mat = w.jacobian(uf)
    w_dot_0 = sum((w.diff(qi) * ui for qi, ui in zip(qf, uf, strict=True)), sp.zeros(3, 1))
    mass = mass + a_mat.T * kmat * a_mat
    forcing = forcing - a_mat.T * kmat * w_dot_0

    # Energy and the Jacobians of external loads on the body.
    v_o = centre.vel(n_frame)
    v_g = com.vel(n_frame)
    omega_b = body.ang_vel_in(n_frame)
    kinetic = (
        m_k * v_o.dot(v_o) / 2 + i_k * omega_k.dot(omega_k) / 2 + m_a * v_g.dot(v_g) / 2
        + omega_b.dot(body_body.central_inertia.dot(omega_b)) / 2
        + (w.T * kmat * w)[0, 0] / 2
    )
    potential = m_a * g * ell * body.z.dot(n_frame.z)
    lever = omega_b.cross(body.z)
    jp0 = v_o.to_matrix(n_frame).jacobian(uf)
    jp1 = lever.to_matrix(n_frame).jacobian(uf)
    jw = omega_b.to_matrix(n_frame).jacobian(uf)

    qs = sp.symbols(" ".join(names), real=True)
    us = sp.symbols(" ".join(f"{n}_dot" for n in names), real=True)
    plain = dict(zip(uf, us, strict=True)) | dict(zip(qf, qs, strict=True))

    def to_plain(e: Any) -> Any:
        return me.msubs(e, plain)

    state = qs[:5] + us[:5] + ((qs[5], us[5]) if free else ())
    return Derivation(
        options=options, q=tuple(qs), u=tuple(us), state=tuple(state), params=tuple(pars),
        torque=tuple(torque), mass_matrix=to_plain(mass), forcing=to_plain(forcing),
        omega_rel=to_plain(w), energy=to_plain(kinetic + potential),
        point_jacobian_0=to_plain(jp0), point_jacobian_1=to_plain(jp1),
        body_rotation_jacobian=to_plain(jw),
    )


def generate_source(options: ModelOptions, key: str | None = None) -> str:
    """Derive the model and print its numeric module (the text cached by :mod:`codegen`).

    Parameters
    ----------
    options : ModelOptions
    key : str, optional
        The cache key written into the module; :meth:`ModelOptions.key` by default.

    Returns
    -------
    str
        Python source defining ``rhs``, ``mass_matrix``, ``forcing``, ``energy``,
        ``drive_jacobian``, ``external_jacobians`` and ``linear_terms`` (see the module
        docstring it carries).
    """
    import sympy as sp

    d = derive(options)
    key = options.key() if key is None else key
    n = options.n_q
    nx = options.n_x
    m_mat, f_vec = d.mass_matrix, d.forcing
    x_arg = codegen.Arg("x", d.state)
    p_arg = codegen.Arg("p", d.params)
    t_arg = codegen.Arg("T", d.torque)
    qext = sp.symbols(f"Q_0:{n}", real=True)
    q_arg = codegen.Arg("Q", qext)
    lower = [(i, j) for i in range(n) for j in range(i + 1)]
    state_index = {s: k for k, s in enumerate(d.state)}
    u_pos = [state_index[s] for s in d.u]
    q_pos = [state_index[s] for s in d.q]

    parts: list[str] = []
    # rhs: M and F, then L D L^T in scalar code.
    exprs = [m_mat[i, j] for i, j in lower] + [f_vec[i] + qext[i] for i in range(n)]
    lines, res = codegen.cse_block(exprs, [x_arg, t_arg, q_arg, p_arg])
    body = lines[:]
    for (i, j), r in zip(lower, res[: len(lower)], strict=True):
        body.append(f"    M_{i}_{j} = {r}")
    for i, r in enumerate(res[len(lower):]):
        body.append(f"    F_{i} = {r}")
    body += codegen.ldl_solve_lines(n, lambda i, j: f"M_{i}_{j}", lambda i: f"F_{i}",
                                    lambda i: f"A_{i}")
    xdot = ["0.0"] * nx
    for k in range(n):
        xdot[q_pos[k]] = f"x_{u_pos[k]}"
        xdot[u_pos[k]] = f"A_{k}"
    for k in range(n):  # the rates are read from x even if no expression used them
        unpack = f"    x_{u_pos[k]} = x[{u_pos[k]}]"
        if unpack not in body:
            body.insert(0, unpack)
    parts.append(
        "def rhs(x, T, Q, p):\n"
        '    """State derivative: x_dot = [u, M^-1 (F + Q)], in the order of STATE."""\n'
        + "\n".join(body) + "\n    return (" + ", ".join(xdot) + ")\n"
    )
    parts.append(codegen.function_source(
        "mass_matrix", [x_arg, p_arg], [m_mat[i, j] for i, j in lower],
        f"Lower triangle of M ({n}x{n}), row by row: M[0,0], M[1,0], M[1,1], M[2,0], ...",
    ))
    parts.append(codegen.function_source(
        "forcing", [x_arg, t_arg, p_arg], list(f_vec),
        f"F ({n}): M u_dot = F(x, T) (+ Q).",
    ))
    parts.append(codegen.function_source(
        "energy", [x_arg, p_arg], [d.energy], "(Kinetic + potential energy,)."
    ))
    parts.append(codegen.function_source(
        "drive_jacobian", [x_arg, p_arg], list(d.omega_rel.jacobian(d.u)),
        f"A = d omega_rel / d u (row-major, 3x{n}); B(q) = A^T W^T.",
    ))
    parts.append(codegen.function_source(
        "external_jacobians", [x_arg, p_arg],
        list(d.point_jacobian_0) + list(d.point_jacobian_1) + list(d.body_rotation_jacobian),
        f"J0, J1, Jw (each row-major 3x{n}): v_P = (J0 + h J1) u, omega_body = Jw u.",
    ))
    xs = list(d.state)
    dm = [m_mat[i, j].diff(xs[k]) for i in range(n) for j in range(n) for k in range(nx)]
    df = [f_vec[i].diff(xs[k]) for i in range(n) for k in range(nx)]
    parts.append(codegen.function_source(
        "linear_terms", [x_arg, t_arg, p_arg], dm + df,
        f"dM/dx (row-major {n}x{n}x{nx}) followed by dF/dx ({n}x{nx}).",
    ))

    spin = options.ball_spin
    details = (
        f"Model: 3D ballbot, ball_spin={spin!r}, friction={options.friction}.\n"
        f"State x ({nx}): {', '.join(str(s) for s in d.state)}.\n"
        f"Parameters p ({len(d.params)}): {', '.join(PARAMETER_NAMES)}.\n"
        "T (3): drive torque on the ball in body axes. Q: external generalised forces."
    )
    header = codegen.module_header("Numeric code of the 3D ballbot model.", key, details)
    meta = (
        f"N_Q = {n}\nN_X = {nx}\nBALL_SPIN = {spin!r}\nFRICTION = {options.friction}\n"
        f"PARAMETER_NAMES = {PARAMETER_NAMES!r}\n\n\n"
    )
    return header + meta + "\n\n".join(parts)


def numeric_module(options: ModelOptions) -> ModuleType:
    """The generated numeric module for ``options``, from memory, the disk cache or derived.

    Parameters
    ----------
    options : ModelOptions

    Returns
    -------
    module
    """
    key = options.key()
    return codegen.load_or_generate(
        f"threed_{options.ball_spin}_{'fric' if options.friction else 'nofric'}",
        key,
        lambda: generate_source(options, key),
    )


# --------------------------------------------------------------------------------------------
# The plant


class Ballbot3D:
    """The 3D nonlinear ballbot model (implements :class:`ballbot.models.base.Plant`).

    Parameters
    ----------
    robot : RobotParams, str or Path
        The robot (a loaded robot, a built-in name or a robot file).
    ball_spin : {"neglected", "free"}
        ``"neglected"``: 5 DOF, no ball spin about the vertical (the default and the papers'
        assumption). ``"free"``: 6 DOF, the spin is free up to viscous pivot friction; the state
        then has 12 entries, :data:`~ballbot.models.states.STATE` followed by ``sigma`` and
        ``sigma_dot``.
    pivot_friction : float
        Viscous pivot friction of the ball's spin [N m s/rad] (``ball_spin="free"`` only).

    Attributes
    ----------
    robot : RobotParams
    name : str
        ``"3d"``, or ``"3d-free-spin"``.
    state : tuple of Signal
        The state vector's signals.
    inputs : tuple of Signal
        One torque per actuator (motor torque at the wheel axle [N m]); for a direct drive the
        three components of the drive torque on the ball in body axes.
    options : ModelOptions
        The structure of the generated code in use.
    n_q : int
        Number of generalised coordinates.
    wheel_speed_matrix : ndarray, shape (n_inputs, 3)
        W of :func:`ballbot.drives.wheel_speed_matrix`.
    parameters : ndarray, shape (24,)
        :func:`parameter_vector` of the robot.

    Notes
    -----
    ``M(q) q_ddot + h(q, q_dot) = B(q) tau + q_ext`` with ``B(q) = A(q)^T W^T`` and
    ``A = d omega_rel / d q_dot``. The mass matrix is singular at theta = +-90 deg (the
    Tait-Bryan singularity).
    """

    def __init__(
        self, robot: RobotParams | str | Path, *, ball_spin: str = "neglected",
        pivot_friction: float = 0.0,
    ) -> None:
        from ballbot.robotfile import load_robot

        self.robot = load_robot(robot)
        if pivot_friction < 0.0 or not math.isfinite(pivot_friction):
            raise BallbotInputError(
                f"pivot_friction must be finite and >= 0 N m s/rad, not {pivot_friction}"
            )
        if pivot_friction and ball_spin != "free":
            raise BallbotInputError("pivot_friction applies only with ball_spin='free'")
        friction = not self.robot.friction.is_frictionless or pivot_friction > 0.0
        self.options = ModelOptions(ball_spin=ball_spin, friction=friction)
        self.n_q = self.options.n_q
        self.name = "3d" if ball_spin == "neglected" else "3d-free-spin"
        self.state: tuple[Signal, ...] = STATE + (SPIN_STATE if ball_spin == "free" else ())
        drive = self.robot.drive
        self.inputs: tuple[Signal, ...] = actuator_signals(
            drive.n_actuators, direct=isinstance(drive, DirectDrive)
        )
        self.wheel_speed_matrix = wheel_speed_matrix(drive, self.robot.ball.radius)
        self._wt = np.ascontiguousarray(self.wheel_speed_matrix.T)
        self.parameters = parameter_vector(self.robot, pivot_friction=pivot_friction)
        self.parameters.setflags(write=False)
        self._p = self.parameters.tolist()
        self._num = numeric_module(self.options)
        self._zero_q = [0.0] * self.n_q
        self._zero_t = [0.0, 0.0, 0.0]
        nx = self.options.n_x
        self._u_pos = np.array([*range(5, 10), 11][: self.n_q])
        self._q_pos = np.array([*range(5), 10][: self.n_q])
        self._nx = nx
        self._tril = np.tril_indices(self.n_q)

    def __repr__(self) -> str:
        return f"Ballbot3D({self.robot.name!r}, ball_spin={self.options.ball_spin!r})"

    def __getstate__(self) -> dict[str, Any]:
        # The generated module is not picklable; it is reloaded (from the cache) on unpickling,
        # so plants can be sent to worker processes.
        state = self.__dict__.copy()
        del state["_num"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._num = numeric_module(self.options)

    # -- evaluation ----------------------------------------------------------------------------

    def _xlist(self, x: np.ndarray) -> list[float]:
        xl = x.tolist() if isinstance(x, np.ndarray) else [float(v) for v in x]
        if len(xl) != self._nx:
            raise ValueError(f"state must have {self._nx} entries, got {len(xl)}")
        return xl

    def ball_torque(self, u: np.ndarray) -> np.ndarray:
        """Drive torque on the ball in body axes, T = W^T tau, shape (3,) [N m]."""
        return self._wt @ np.asarray(u, dtype=float)

    def dynamics(
        self, t: float, x: np.ndarray, u: np.ndarray, q_ext: np.ndarray | None = None
    ) -> np.ndarray:
        """State derivative.

        Parameters
        ----------
        t : float
            Time [s] (unused: the model is time-invariant).
        x : ndarray, shape (n_x,)
            State, in the order of :attr:`state`.
        u : ndarray, shape (n_inputs,)
            Actuator torques [N m].
        q_ext : ndarray, shape (n_q,), optional
            External generalised forces (:meth:`external_generalized_force`).

        Returns
        -------
        ndarray, shape (n_x,)
        """
        xl = self._xlist(x)
        tq = (self._wt @ u).tolist()
        qe = self._zero_q if q_ext is None else np.asarray(q_ext, dtype=float).tolist()
        try:
            return np.array(self._num.rhs(xl, tq, qe, self._p))
        except ZeroDivisionError:
            raise FloatingPointError(
                f"singular mass matrix at phi, theta, psi = {xl[2]:g}, {xl[3]:g}, {xl[4]:g} rad "
                "(theta = +-pi/2 is the Tait-Bryan singularity)"
            ) from None

    def mass_matrix(self, x: np.ndarray) -> np.ndarray:
        """M(q), shape (n_q, n_q), symmetric positive definite away from theta = +-pi/2."""
        return self._mass(self._xlist(x))

    def _mass(self, xl: list[float]) -> np.ndarray:
        m = np.empty((self.n_q, self.n_q))
        m[self._tril] = self._num.mass_matrix(xl, self._p)
        m.T[self._tril] = m[self._tril]
        return m

    def forcing(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """F(q, q_dot, tau) = B tau - h, shape (n_q,), so that M q_ddot = F (+ q_ext)."""
        tq = self._zero_t if u is None else (self._wt @ u).tolist()
        return np.array(self._num.forcing(self._xlist(x), tq, self._p))

    def bias(self, x: np.ndarray) -> np.ndarray:
        """h(q, q_dot): Coriolis, centrifugal, gravity and friction terms, shape (n_q,)."""
        return -self.forcing(x)

    def drive_jacobian(self, x: np.ndarray) -> np.ndarray:
        """A(q) = d omega_rel / d q_dot, shape (3, n_q): omega_rel = A q_dot (body axes)."""
        return np.array(self._num.drive_jacobian(self._xlist(x), self._p)).reshape(3, self.n_q)

    def input_matrix(self, x: np.ndarray) -> np.ndarray:
        """B(q) = A(q)^T W^T, shape (n_q, n_inputs)."""
        return self.drive_jacobian(x).T @ self._wt

    def energy(self, x: np.ndarray) -> float:
        """Kinetic plus potential energy [J]; zero potential at the ball centre's height."""
        return float(self._num.energy(self._xlist(x), self._p)[0])

    def relative_angular_velocity(self, x: np.ndarray) -> np.ndarray:
        """omega_rel, the ball's angular velocity relative to the body in body axes [rad/s]."""
        xa = np.asarray(x, dtype=float)
        return self.drive_jacobian(xa) @ xa[self._u_pos]

    def wheel_speeds(self, x: np.ndarray) -> np.ndarray:
        """Actuator speeds relative to the body, W omega_rel, shape (n_inputs,) [rad/s]."""
        return self.wheel_speed_matrix @ self.relative_angular_velocity(x)

    def external_generalized_force(
        self, x: np.ndarray, force: np.ndarray, height: float, torque: np.ndarray
    ) -> np.ndarray:
        """Generalised forces of a force and a torque acting on the body.

        Parameters
        ----------
        x : ndarray, shape (n_x,)
            State.
        force : ndarray, shape (3,)
            Force on the body in world axes [N], applied at ``height`` above the ball centre
            along the body's z axis.
        height : float
            Point of application above the ball centre along body z [m].
        torque : ndarray, shape (3,)
            Pure torque on the body in world axes [N m].

        Returns
        -------
        ndarray, shape (n_q,)
            Q = J_P^T force + J_w^T torque with the point and rotation Jacobians of the body.
        """
        n = self.n_q
        j = np.array(self._num.external_jacobians(self._xlist(x), self._p)).reshape(3, 3, n)
        jp = j[0] + height * j[1]
        return jp.T @ np.asarray(force, dtype=float) + j[2].T @ np.asarray(torque, dtype=float)

    # -- linearisation ---------------------------------------------------------------------------

    def jacobians(
        self, x0: np.ndarray, u0: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Analytic Jacobians of :meth:`dynamics` at any (x0, u0).

        d q_ddot / dx = M^-1 (dF/dx - sum_k dM/dx_k q_ddot_k), d q_ddot / d tau = M^-1 A^T W^T,
        with dM/dx and dF/dx differentiated symbolically in the generated code.

        Returns
        -------
        a : ndarray, shape (n_x, n_x)
        b : ndarray, shape (n_x, n_inputs)
        """
        n, nx = self.n_q, self._nx
        xl = self._xlist(x0)
        u0 = np.asarray(u0, dtype=float)
        tq = (self._wt @ u0).tolist()
        m = self._mass(xl)
        f = np.array(self._num.forcing(xl, tq, self._p))
        qdd = np.linalg.solve(m, f)
        lt = np.array(self._num.linear_terms(xl, tq, self._p))
        dm = lt[: n * n * nx].reshape(n, n, nx)
        df = lt[n * n * nx:].reshape(n, nx)
        dqdd_dx = np.linalg.solve(m, df - np.einsum("ijk,j->ik", dm, qdd))
        dqdd_du = np.linalg.solve(m, self.input_matrix(x0))
        a = np.zeros((nx, nx))
        b = np.zeros((nx, len(self.inputs)))
        a[self._q_pos, self._u_pos] = 1.0
        a[self._u_pos, :] = dqdd_dx
        b[self._u_pos, :] = dqdd_du
        return a, b

    def linearize(
        self, x0: np.ndarray | None = None, u0: np.ndarray | None = None
    ) -> LinearModel:
        """Linear model x_dot ~ f(x0, u0) + A (x - x0) + B (u - u0).

        Exact (analytic) Jacobians (:meth:`jacobians`), valid at any point; at an equilibrium
        (upright at any yaw, or rolling upright at constant velocity without ground friction)
        f(x0, u0) = [q_dot0, 0]. Coulomb friction linearises to its slope d / v_s at zero
        velocity.

        Parameters
        ----------
        x0 : ndarray, shape (n_x,), optional
            Operating state; zeros (upright at rest, psi = 0) by default.
        u0 : ndarray, shape (n_inputs,), optional
            Operating input; zeros by default.

        Returns
        -------
        LinearModel
            A (n_x, n_x), B (n_x, n_inputs), with this plant's state and input signals.
        """
        from ballbot.core.linear import LinearModel

        x0 = np.zeros(self._nx) if x0 is None else np.asarray(x0, dtype=float)
        u0 = np.zeros(len(self.inputs)) if u0 is None else np.asarray(u0, dtype=float)
        if x0.shape != (self._nx,) or u0.shape != (len(self.inputs),):
            raise ValueError(f"x0 must have shape ({self._nx},) and u0 ({len(self.inputs)},)")
        a, b = self.jacobians(x0, u0)
        return LinearModel(A=a, B=b, state=self.state, inputs=self.inputs, x0=x0, u0=u0)
