"""The 3D ballbot by Newton-Euler: momentum balances of ball and body with reaction forces.

An independent formulation of the 5-DOF 3D ballbot (A. Bonci, "New dynamic model for a Ballbot
system", system (30), with errata A4-A6 applied), written from first principles and assembled
numerically at each call. It shares the package's conventions (:mod:`ballbot.params`,
:mod:`ballbot.models.states`) and so must give the same accelerations as the Lagrangian
:class:`ballbot.models.threed.Ballbot3D`; on top of those it yields the constraint reactions:
the ground contact force, the ground's pivot torque about the vertical, the force between ball
and body and, for omniwheels, each wheel's normal and driving force.

Model (all vectors in world axes unless said otherwise)
-------------------------------------------------------
* Ball: mass m_b, radius r, inertia I_b (isotropic); centre c = [x, y, r]. It rolls without slip
  and its spin about the vertical is held at zero, so its angular velocity is
  omega_b = [-y_dot / r, x_dot / r, 0] and its angular acceleration alpha_b = [-y_ddot / r,
  x_ddot / r, 0].
* Body: mass m_p, inertia I_p about its centre of mass (body axes), attitude
  R = Rz(psi) Ry(theta) Rx(phi); its centre of mass is at p = c + rho with rho = R [0, 0, l].
  Angular velocity omega = E(q) [phi_dot, theta_dot, psi_dot] (world axes), body axes
  Omega = R^T omega.
* Joint: the body's point at the ball centre coincides with the ball centre (Bonci eq. 21-25),
  so a_p = a_c + alpha x rho + omega x (omega x rho).
* Drive: actuator i (wheel or roller, axle inertia I_a, radius r_a) turns at
  psi_dot_i = W_i . omega_rel relative to the body, omega_rel = R^T omega_b - Omega (body
  axes), W = :func:`ballbot.drives.wheel_speed_matrix`. Its axle balance
  I_a psi_ddot_i = tau_i - s_i leaves the torque s_i = r_a F_i that it passes on to the ball
  through the tangential contact force F_i (a direct drive has I_a = 0, s = tau). The drive's
  torque on the ball is W^T s (body axes) and the body feels minus it: Bonci's U = -W^T s acts
  on the body (errata A5). Each wheel's spin is a one-degree-of-freedom rotor (kinetic energy
  1/2 I_a psi_dot_i^2 with psi_i a true coordinate; no gyroscopic coupling with the body's
  rotation, whose effect on the wheels is part of the body's inertia), as in the Kane
  derivation of :mod:`ballbot.models.threed`. See ``docs/model-newton-euler.md`` for why an
  "angular momentum K omega_rel exchanged between ball and body" gives a different model.
* Reactions (the unknowns besides q_ddot and s): the ground force R_t on the ball at the
  contact point c - r e_z; the ground's pivot torque tau_p e_z on the ball that keeps its
  vertical spin zero; the force R_v that the ball exerts on the body at the ball centre
  (Bonci's R_v; the ball feels -R_v). With these the rolling, spin and joint constraints are
  built into the kinematics above, and the balances

      ball:  m_b a_c        = R_t - R_v + m_b g + F_g
             I_b alpha_b    = (-r e_z) x R_t + tau_p e_z + R W^T s + R tau_f
      body:  m_p a_p        = R_v + m_p g + F_e
             R (I_p Omega_dot + Omega x I_p Omega)
                            = (-rho) x R_v - R W^T s - R tau_f + M_e + (rho_e - rho) x F_e
      axles: I_a W omega_rel_dot + s = tau

  form a (12 + n) x (12 + n) linear system in [q_ddot (5), R_t (3), tau_p, R_v (3), s (n)],
  solved with :func:`numpy.linalg.solve`. tau_f is the ball-body friction torque on the ball
  (body axes), F_g the ball-ground rolling resistance (a force on the ball centre), F_e, M_e an
  external force (at rho_e from the ball centre) and torque on the body.

Generalised forces q_ext (:meth:`NewtonEulerBallbot.dynamics`) are realised as the body wrench
that has them: a horizontal force [Q_x, Q_y, 0] at the ball centre and the torque
E^-T [Q_phi, Q_theta, Q_psi] (any other wrench with the same generalised forces gives the same
accelerations; reactions depend on the wrench, see :meth:`NewtonEulerBallbot.reactions`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ballbot.drives import contact_geometry, wheel_speed_matrix
from ballbot.models import states
from ballbot.models.states import Signal
from ballbot.params import DirectDrive, MouseBallDrive, OmniwheelDrive, RobotParams

_EZ = np.array([0.0, 0.0, 1.0])

#: Names of the first twelve unknowns of the linear system, in order (the transmitted actuator
#: torques s_1 .. s_n follow).
UNKNOWNS: tuple[str, ...] = (
    "x_ddot", "y_ddot", "phi_ddot", "theta_ddot", "psi_ddot",
    "R_t_x", "R_t_y", "R_t_z", "tau_p", "R_v_x", "R_v_y", "R_v_z",
)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (faster than :func:`numpy.cross` for single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]x such that [v]x w = v x w, shape (3, 3)."""
    z = np.zeros((), dtype=v.dtype)
    return np.array([[z, -v[2], v[1]], [v[2], z, -v[0]], [-v[1], v[0], z]])


def rotation(phi: Any, theta: Any, psi: Any) -> np.ndarray:
    """R = Rz(psi) Ry(theta) Rx(phi), body to world, shape (3, 3) (real or complex angles)."""
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    return np.array([
        [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
        [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
        [-st, ct * sf, ct * cf],
    ])


def euler_rate_matrix(theta: Any, psi: Any) -> np.ndarray:
    """E such that the body's angular velocity in world axes is E @ [phi_dot, theta_dot, psi_dot].

    Columns: Rz(psi) Ry(theta) e_x, Rz(psi) e_y, e_z (the axes of the three elementary
    rotations). Singular at cos(theta) = 0.
    """
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    z = np.zeros_like(ct)
    return np.array([[cp * ct, -sp, z], [sp * ct, cp, z], [-st, z, z + 1.0]])


def euler_rate_bias(theta: Any, psi: Any, rates: np.ndarray) -> np.ndarray:
    """E_dot @ [phi_dot, theta_dot, psi_dot]: the part of alpha that is not E @ q_ddot."""
    phd, thd, psd = rates
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    col1 = np.array([-sp * ct * psd - cp * st * thd, cp * ct * psd - sp * st * thd, -ct * thd])
    col2 = np.array([-cp * psd, -sp * psd, 0.0 * psd])
    return phd * col1 + thd * col2


class NewtonEulerBallbot:
    """The 3D ballbot by Newton-Euler, with its constraint reactions (a :class:`Plant`).

    Parameters
    ----------
    robot : RobotParams, str or Path
        The robot (loaded, a built-in name or a robot file); any drive.

    Attributes
    ----------
    robot : RobotParams
    name : str
        ``"newton-euler"``.
    state : tuple of Signal
        :data:`ballbot.models.states.STATE`.
    inputs : tuple of Signal
        Motor torques at the wheel axles (T_x, T_y, T_z for a direct drive) [N m].
    wheel_speed_matrix : ndarray, shape (n_inputs, 3)
        W (:func:`ballbot.drives.wheel_speed_matrix`).
    actuator_inertia_matrix : ndarray, shape (3, 3)
        K = I_a W^T W [kg m^2], body axes.

    Notes
    -----
    Every method works on complex inputs as well (complex-step differentiation, see
    :meth:`jacobians`). Each call assembles and solves one (12 + n) x (12 + n) system
    (n actuators); there is no symbolic work and nothing is cached.
    """

    name = "newton-euler"

    def __init__(self, robot: RobotParams | str | Path) -> None:
        from ballbot.robotfile import load_robot

        robot = load_robot(robot)
        self.robot = robot
        self.state = states.STATE
        drive = robot.drive
        self.inputs: tuple[Signal, ...] = states.actuator_signals(
            drive.n_actuators, direct=isinstance(drive, DirectDrive))
        r = robot.ball.radius
        self.wheel_speed_matrix = wheel_speed_matrix(drive, r)
        self.actuator_inertia_matrix = (
            drive.actuator_inertia * self.wheel_speed_matrix.T @ self.wheel_speed_matrix)
        self._ip = robot.body.inertia_tensor
        self._n_act = drive.n_actuators
        # omega_b = _ball_rate @ [x_dot, y_dot] (world axes, rolling and zero spin)
        self._ball_rate = np.array([[0.0, -1.0 / r], [1.0 / r, 0.0], [0.0, 0.0]])
        for arr in (self.wheel_speed_matrix, self.actuator_inertia_matrix):
            arr.setflags(write=False)

    # ------------------------------------------------------------------------------------
    # Kinematics shared by every method
    # ------------------------------------------------------------------------------------

    def _kinematics(self, x: np.ndarray) -> dict[str, Any]:
        q, qd = x[:5], x[5:]
        phi, theta, psi = q[2], q[3], q[4]
        rmat = rotation(phi, theta, psi)
        e = euler_rate_matrix(theta, psi)
        omega = e @ qd[2:]
        omega_b = self._ball_rate @ qd[:2]
        rho = rmat @ np.array([0.0, 0.0, self.robot.body.com_height])
        big_omega = rmat.T @ omega
        omega_rel = rmat.T @ omega_b - big_omega
        return {
            "R": rmat, "E": e, "omega": omega, "omega_b": omega_b, "rho": rho,
            "Omega": big_omega, "omega_rel": omega_rel,
            "alpha0": euler_rate_bias(theta, psi, qd[2:]),
        }

    def _friction(self, x: np.ndarray, omega_rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ground rolling resistance on the ball centre (world, (3,)) and ball-body friction
        torque on the ball (body axes, (3,))."""
        f = self.robot.friction
        v = x[5:7]
        vs = f.smoothing_velocity
        fg = -(f.ball_ground_viscous * v + f.ball_ground_coulomb * np.tanh(v / vs))
        ground = np.concatenate([fg, 0.0 * v[:1]])
        tau_f = -(f.ball_body_viscous * omega_rel
                  + f.ball_body_coulomb * np.tanh(omega_rel / vs))
        return ground, tau_f

    def _q_ext_wrench(self, kin: dict[str, Any], q_ext: np.ndarray) -> tuple[np.ndarray,
                                                                            np.ndarray]:
        """Body wrench (force at the ball centre, torque) with generalised forces q_ext."""
        force = np.concatenate([q_ext[:2], 0.0 * q_ext[:1]])
        torque = np.linalg.solve(kin["E"].T, q_ext[2:5])
        return force, torque

    # ------------------------------------------------------------------------------------
    # The linear system
    # ------------------------------------------------------------------------------------

    def system(
        self,
        x: np.ndarray,
        u: np.ndarray,
        q_ext: np.ndarray | None = None,
        *,
        force: np.ndarray | None = None,
        height: float = 0.0,
        torque: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The Newton-Euler equations as a linear system ``M z = f``.

        Parameters
        ----------
        x : ndarray, shape (10,)
            State.
        u : ndarray, shape (n_inputs,)
            Motor torques [N m].
        q_ext : ndarray, shape (5,), optional
            Extra generalised forces (realised as described in the module docstring).
        force : ndarray, shape (3,), optional
            A force on the body, world axes [N], at ``height`` above the ball centre along the
            body's z axis.
        height : float
            Point of application of ``force`` [m].
        torque : ndarray, shape (3,), optional
            A pure torque on the body, world axes [N m].

        Returns
        -------
        matrix : ndarray, shape (12 + n, 12 + n)
        rhs : ndarray, shape (12 + n,)
            Rows: ball linear momentum (3), ball angular momentum about its centre (3), body
            linear momentum (3), body angular momentum about its centre of mass (3), all world
            axes, then each actuator's axle balance (n = number of actuators). Unknowns:
            :data:`UNKNOWNS` followed by the transmitted actuator torques s (n).
        """
        x = np.asarray(x)
        u = np.asarray(u)
        if x.shape != (states.N_X,) or u.shape != (self._n_act,):
            raise ValueError(f"x must have shape ({states.N_X},) and u ({self._n_act},), "
                             f"not {x.shape} and {u.shape}")
        dtype = np.result_type(x, u, float)
        if q_ext is not None:
            dtype = np.result_type(dtype, np.asarray(q_ext))
        for extra in (force, torque):
            if extra is not None:
                dtype = np.result_type(dtype, np.asarray(extra))
        x = x.astype(dtype)
        rb = self.robot
        m_b, m_p, r, i_b = rb.ball.mass, rb.body.mass, rb.ball.radius, rb.ball.inertia
        gvec = np.array([0.0, 0.0, -rb.gravity])
        kin = self._kinematics(x)
        rmat, rho, omega = kin["R"], kin["rho"], kin["omega"]
        omega_rel, alpha0 = kin["omega_rel"], kin["alpha0"]

        # Accelerations as linear functions of q_ddot: a = J q_ddot + a0.
        j_c = np.zeros((3, 5))
        j_c[0, 0] = j_c[1, 1] = 1.0
        j_b = np.zeros((3, 5))
        j_b[:, :2] = self._ball_rate
        j_a = np.zeros((3, 5), dtype=dtype)
        j_a[:, 2:] = kin["E"]
        rho_x = _skew(rho)
        j_p = j_c - rho_x @ j_a
        a_p0 = -rho_x @ alpha0 + cross(omega, cross(omega, rho))
        # omega_rel_dot = (R^T (J_b - J_a)) q_ddot + w0 (body axes)
        j_rel = rmat.T @ (j_b - j_a)
        w0 = -cross(kin["Omega"], rmat.T @ kin["omega_b"]) - rmat.T @ alpha0
        i_world = rmat @ self._ip @ rmat.T
        # Torque on the ball through the actuators, world axes: R W^T s (per unit s).
        g_world = rmat @ self.wheel_speed_matrix.T

        # Loads
        f_g, tau_f_body = self._friction(x, omega_rel)
        tau_f = rmat @ tau_f_body
        f_e = np.zeros(3, dtype=dtype)
        m_e = np.zeros(3, dtype=dtype)
        if q_ext is not None:
            fq, mq = self._q_ext_wrench(kin, np.asarray(q_ext, dtype=dtype))
            f_e = f_e + fq
            m_e = m_e + mq
        if force is not None:
            fv = np.asarray(force, dtype=dtype)
            f_e = f_e + fv
            m_e = m_e + cross(rmat @ np.array([0.0, 0.0, height]), fv)
        if torque is not None:
            m_e = m_e + np.asarray(torque, dtype=dtype)
        # m_e holds the external moment about the ball centre; about the centre of mass add
        # (0 - rho) x F_e.
        m_e = m_e - cross(rho, f_e)

        n_a = self._n_act
        size = 12 + n_a
        mat = np.zeros((size, size), dtype=dtype)
        rhs = np.zeros(size, dtype=dtype)
        eye = np.eye(3)
        # Ball, linear: m_b a_c - R_t + R_v = m_b g + F_g
        mat[0:3, 0:5] = m_b * j_c
        mat[0:3, 5:8] = -eye
        mat[0:3, 9:12] = eye
        rhs[0:3] = m_b * gvec + f_g
        # Ball, angular about its centre:
        # I_b alpha_b - (-r e_z) x R_t - tau_p e_z - R W^T s = R tau_f
        mat[3:6, 0:5] = i_b * j_b
        mat[3:6, 5:8] = _skew(r * _EZ)
        mat[3:6, 8] = -_EZ
        mat[3:6, 12:] = -g_world
        rhs[3:6] = tau_f
        # Body, linear: m_p a_p - R_v = m_p g + F_e
        mat[6:9, 0:5] = m_p * j_p
        mat[6:9, 9:12] = -eye
        rhs[6:9] = m_p * gvec + f_e - m_p * a_p0
        # Body, angular about its centre of mass:
        # I alpha + omega x I omega + rho x R_v + R W^T s = -R tau_f + M_e
        mat[9:12, 0:5] = i_world @ j_a
        mat[9:12, 9:12] = rho_x
        mat[9:12, 12:] = g_world
        rhs[9:12] = -i_world @ alpha0 - cross(omega, i_world @ omega) - tau_f + m_e
        # Actuators, about their axles: I_a psi_ddot_i + s_i = tau_i,
        # psi_ddot = W omega_rel_dot.
        i_a = self.robot.drive.actuator_inertia
        mat[12:, 0:5] = i_a * self.wheel_speed_matrix @ j_rel
        mat[12:, 12:] = np.eye(n_a)
        rhs[12:] = u.astype(dtype) - i_a * self.wheel_speed_matrix @ w0
        return mat, rhs

    def _solve(self, x: np.ndarray, u: np.ndarray, q_ext: np.ndarray | None = None,
               **wrench: Any) -> np.ndarray:
        mat, rhs = self.system(x, u, q_ext, **wrench)
        return np.linalg.solve(mat, rhs)

    # ------------------------------------------------------------------------------------
    # Plant interface
    # ------------------------------------------------------------------------------------

    def accelerations(
        self, x: np.ndarray, u: np.ndarray, q_ext: np.ndarray | None = None
    ) -> np.ndarray:
        """q_ddot, shape (5,) [m/s^2, rad/s^2].

        Parameters
        ----------
        x : ndarray, shape (10,)
            State.
        u : ndarray, shape (n_inputs,)
            Motor torques [N m].
        q_ext : ndarray, shape (5,), optional
            Extra generalised forces [N, N, N m, N m, N m].
        """
        return self._solve(x, u, q_ext)[:5]

    def dynamics(
        self, t: float, x: np.ndarray, u: np.ndarray, q_ext: np.ndarray | None = None
    ) -> np.ndarray:
        """State derivative [q_dot, q_ddot], shape (10,) (``t`` is unused)."""
        x = np.asarray(x)
        return np.concatenate([x[5:], self.accelerations(x, u, q_ext)])

    def external_generalized_force(
        self, x: np.ndarray, force: np.ndarray, height: float, torque: np.ndarray
    ) -> np.ndarray:
        """Generalised forces, shape (5,), of a force at ``height`` on the body axis and a torque
        on the body (both world axes): Q = J_h^T F + [0, 0, E^T M], with J_h the Jacobian of the
        point c + R [0, 0, h] with respect to q_dot."""
        x = np.asarray(x, dtype=float)
        rmat = rotation(*x[2:5])
        e = euler_rate_matrix(x[3], x[4])
        arm = rmat @ np.array([0.0, 0.0, float(height)])
        f = np.asarray(force, dtype=float)
        m = np.asarray(torque, dtype=float)
        # velocity of the point: [x_dot, y_dot, 0] + omega x arm, omega = E q_dot_angles
        q_ang = e.T @ (cross(arm, f) + m)
        return np.concatenate([f[:2], q_ang])

    def energy(self, x: np.ndarray) -> float:
        """Kinetic plus potential energy [J].

        T = 1/2 m_b |v_c|^2 + 1/2 I_b |omega_b|^2 + 1/2 m_p |v_p|^2 + 1/2 Omega^T I_p Omega
        + 1/2 omega_rel^T K omega_rel; V = m_p g l cos(phi) cos(theta) (zero with the body's
        centre of mass at the ball centre's height; the ball's constant potential is left out).
        """
        x = np.asarray(x, dtype=float)
        kin = self._kinematics(x)
        rb = self.robot
        v_c = np.array([x[5], x[6], 0.0])
        v_p = v_c + cross(kin["omega"], kin["rho"])
        om, rel = kin["Omega"], kin["omega_rel"]
        kinetic = 0.5 * (
            rb.ball.mass * v_c @ v_c + rb.ball.inertia * kin["omega_b"] @ kin["omega_b"]
            + rb.body.mass * v_p @ v_p + om @ self._ip @ om
            + rel @ self.actuator_inertia_matrix @ rel
        )
        return float(kinetic + rb.body.mass * rb.gravity * kin["rho"][2])

    # ------------------------------------------------------------------------------------
    # Reactions
    # ------------------------------------------------------------------------------------

    def reactions(
        self,
        x: np.ndarray,
        u: np.ndarray,
        q_ext: np.ndarray | None = None,
        *,
        force: np.ndarray | None = None,
        height: float = 0.0,
        torque: np.ndarray | None = None,
    ) -> dict[str, Any]:
        """Constraint reactions and contact forces at a state.

        Parameters
        ----------
        x : ndarray, shape (10,)
            State.
        u : ndarray, shape (n_inputs,)
            Motor torques [N m].
        q_ext : ndarray, shape (5,), optional
            Generalised forces, realised as the body wrench of the module docstring.
        force, height, torque : optional
            A physical force (world axes, at ``height`` along body z) and torque on the body;
            unlike ``q_ext`` these fix the reactions completely (a vertical push, for example,
            changes the normal force but no generalised force).

        Returns
        -------
        dict
            ``q_ddot`` (5,); ``ground_force`` (3,) [N]: total force of the ground on the ball,
            world axes (the contact reaction plus the rolling resistance ``rolling_resistance``
            (3,)); ``ground_normal_force`` [N]; ``ground_tangential_force`` (2,) [N];
            ``ground_friction_ratio``: |tangential| / normal (inf if the normal force is not
            positive); ``ground_pivot_torque`` [N m]: torque of the ground on the ball about the
            vertical that keeps the ball's spin zero; ``ball_body_force`` (3,) [N]: force of the
            ball on the body at the ball centre, world axes (Bonci's R_v; the ball feels minus
            it) and ``ball_body_force_body_axes`` (3,); ``transmitted_torques`` (n,) [N m]:
            s_i = tau_i - I_a psi_ddot_i, the part of each motor torque passed on to the ball;
            ``drive_torque`` (3,) [N m]: R W^T s, the drive's torque on the ball, world axes
            (the body feels minus it). Drives with contact geometry add
            ``wheel_tangential_forces`` (n,) [N]: driving force s_i / r_a of each wheel
            (roller) on the ball along its drive direction u_i. Omniwheels add
            ``wheel_normal_forces`` (n,) [N]:
            force pressing each wheel on the ball towards its centre (unique for three wheels,
            the minimum-norm distribution for more, which are statically indeterminate) and
            ``wheel_friction_ratios`` (n,): |tangential| / normal.
        """
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        z = self._solve(x, u, q_ext, force=force, height=height, torque=torque)
        qdd = z[:5]
        r_t, tau_p, r_v, s_act = z[5:8], float(z[8]), z[9:12], z[12:]
        kin = self._kinematics(x)
        rmat = kin["R"]
        f_g, _ = self._friction(x, kin["omega_rel"])
        ground = r_t + f_g
        normal = float(ground[2])
        tangential = ground[:2].copy()
        out: dict[str, Any] = {
            "q_ddot": qdd,
            "ground_force": ground,
            "rolling_resistance": f_g,
            "ground_normal_force": normal,
            "ground_tangential_force": tangential,
            "ground_friction_ratio": _ratio(float(np.hypot(*tangential)), normal),
            "ground_pivot_torque": tau_p,
            "ball_body_force": r_v,
            "ball_body_force_body_axes": rmat.T @ r_v,
            "transmitted_torques": s_act,
            "drive_torque": rmat @ (self.wheel_speed_matrix.T @ s_act),
        }
        drive = self.robot.drive
        if isinstance(drive, OmniwheelDrive | MouseBallDrive):
            tangential_w = s_act / drive.actuator_radius
            out["wheel_tangential_forces"] = tangential_w
            if isinstance(drive, OmniwheelDrive):
                points, directions = contact_geometry(drive, self.robot.ball.radius)
                normals = points / self.robot.ball.radius
                # Force of the body on the ball, body axes: -R^T R_v = sum(-N_i n_i + F_i u_i)
                target = rmat.T @ r_v + directions.T @ tangential_w
                n_w = np.linalg.lstsq(normals.T, target, rcond=None)[0]
                out["wheel_normal_forces"] = n_w
                out["wheel_friction_ratios"] = np.array(
                    [_ratio(abs(f), n) for f, n in zip(tangential_w, n_w, strict=True)])
        return out

    def friction_cone_margin(
        self, x: np.ndarray, u: np.ndarray, mu: float, wheel_mu: float | None = None,
        q_ext: np.ndarray | None = None,
    ) -> dict[str, Any]:
        """How far each contact is from slipping: mu N - |F_t| [N] (> 0: no slip).

        Parameters
        ----------
        x : ndarray, shape (10,)
        u : ndarray, shape (n_inputs,)
        mu : float
            Ground-ball friction coefficient.
        wheel_mu : float, optional
            Wheel-ball friction coefficient (defaults to ``mu``). For omniwheels only the
            driving direction is checked: the rollers let the ball slide freely across.
        q_ext : ndarray, shape (5,), optional

        Returns
        -------
        dict
            ``ground`` (float) and ``wheels`` (ndarray (n,), omniwheels only, else None).
            The ground's pivot torque is not part of the point-contact cone; see
            :meth:`reactions`.
        """
        rx = self.reactions(x, u, q_ext)
        mu_w = mu if wheel_mu is None else wheel_mu
        ground = mu * rx["ground_normal_force"] - float(np.hypot(*rx["ground_tangential_force"]))
        wheels = None
        if "wheel_normal_forces" in rx:
            wheels = mu_w * rx["wheel_normal_forces"] - np.abs(rx["wheel_tangential_forces"])
        return {"ground": ground, "wheels": wheels}

    # ------------------------------------------------------------------------------------
    # Linearisation
    # ------------------------------------------------------------------------------------

    def jacobians(
        self, x0: np.ndarray | None = None, u0: np.ndarray | None = None, step: float = 1e-30
    ) -> tuple[np.ndarray, np.ndarray]:
        """A = d f / d x and B = d f / d u of :meth:`dynamics` by complex-step differentiation.

        Complex-step derivatives have no subtractive cancellation, so they are exact to
        rounding (about 1e-15 relative) for any ``step`` small enough; Coulomb friction enters
        through its smooth tanh law (slope d / v_s at zero velocity).

        Returns
        -------
        A : ndarray, shape (10, 10)
        B : ndarray, shape (10, n_inputs)
        """
        x0 = np.zeros(states.N_X) if x0 is None else np.asarray(x0, dtype=float)
        u0 = np.zeros(len(self.inputs)) if u0 is None else np.asarray(u0, dtype=float)
        n_u = len(self.inputs)
        a = np.zeros((states.N_X, states.N_X))
        b = np.zeros((states.N_X, n_u))
        for i in range(states.N_X):
            dx = np.zeros(states.N_X, dtype=complex)
            dx[i] = 1j * step
            a[:, i] = self.dynamics(0.0, x0 + dx, u0.astype(complex)).imag / step
        for j in range(n_u):
            du = np.zeros(n_u, dtype=complex)
            du[j] = 1j * step
            b[:, j] = self.dynamics(0.0, x0.astype(complex), u0 + du).imag / step
        return a, b

    def linearize(self, x0: np.ndarray | None = None, u0: np.ndarray | None = None) -> Any:
        """:meth:`jacobians` as a :class:`ballbot.analysis.linearize.LinearModel`."""
        from ballbot.core.linear import LinearModel

        x0 = np.zeros(states.N_X) if x0 is None else np.asarray(x0, dtype=float)
        u0 = np.zeros(len(self.inputs)) if u0 is None else np.asarray(u0, dtype=float)
        a, b = self.jacobians(x0, u0)
        return LinearModel(A=a, B=b, state=self.state, inputs=self.inputs, x0=x0, u0=u0)


def _ratio(tangential: float, normal: float) -> float:
    return tangential / normal if normal > 0.0 else math.inf
