"""Bonci's 14-state linear ballbot model, as printed and as corrected (errata A7-A12, A14).

A. Bonci, "New dynamic model for a Ballbot system" (IEEE/ASME MESA 2016), section VIII,
linearises his Newton-Euler system (30) at the upright rest state into

    X_dot = A X + B U,   y = C X,   C = I_14,                                   (31)
    X = [phi, p, theta, q, psi, r, phi_b, p_b, theta_b, q_b, x_b, u_b, y_b, v_b],
    U = [u_1, u_2, u_3]  (motor torques T_i of eq. 4-5; our tau_i),

with closed-form coefficients (32)-(34). Here phi, theta, psi are the body's roll, pitch and yaw
(our q[2:5]) and p, q, r their rates; phi_b, theta_b and p_b, q_b the ball's rotation angles and
rates about x and y; x_b, y_b and u_b, v_b the ball centre's position and velocity. Under
rolling without slip these last eight are redundant: p_b = -v_b / R_b and q_b = u_b / R_b
(eq. 26 with errata A4), so X carries four combinations (x_b - R_b theta_b, u_b - R_b q_b,
y_b + R_b phi_b, v_b + R_b p_b) that no input or state can change: the 14-state model is
controllable only to rank 10 (errata A14). With C = I_14 it is trivially observable (rank 14),
against the paper's claim.

Bonci's model has no wheel inertia (the pendulum "including the three omniwheels" is one rigid
body, section VI-C, and Table I gives no wheel inertia), so compare it with our models with the
wheel inertia set to zero (:func:`without_wheel_inertia`).

Coefficients (D = I_p [I_b + R_b^2 (m_b + m_p)] + l^2 m_p (I_b + R_b^2 m_b), the determinant of
the planar mass matrix; errata A7):

    a  = g l m_p [I_b + R_b^2 (m_b + m_p)] / D                  a_{2,1} = a_{4,3}
    a~ = -g l m_p (R_b m_p l) / D                               a_{8,1} = a_{10,3}
    a^ = R_b a~                                                 a_{12,3} = -a_{14,1}
    b  = R_b cos(alpha) [I_b + R_b^2 (m_b + m_p) + R_b l m_p] / (R_w D)
    b- = -R_b sin(alpha) / (R_w I_pz)                           (yaw)
    b~ = -R_b cos(alpha) [I_p + m_p l (l + R_b)] / (R_w D)      (errata A8)
    b^ = R_b b~                                                 (errata A10)

The printed forms differ in a (denominator I_p [I_p + ...], A7), b~ (numerator
I_p + m_p l (I + R_b), A8: evaluated here with the glyph "I" read as I_p, the only inertia
symbol it can stand for; read as l it is the corrected form), b^ (printed R_b b-, A10, with b-
the yaw coefficient), b_{2,2} (printed -1/2, A9) and eq. (34) (A11, A12).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ballbot.models.states import Signal
from ballbot.params import OmniwheelDrive, RobotParams

STATE14: tuple[Signal, ...] = (
    Signal("phi", "rad", "body roll"),
    Signal("p", "rad/s", "body roll rate"),
    Signal("theta", "rad", "body pitch"),
    Signal("q", "rad/s", "body pitch rate"),
    Signal("psi", "rad", "body yaw"),
    Signal("r", "rad/s", "body yaw rate"),
    Signal("phi_b", "rad", "ball rotation angle about x"),
    Signal("p_b", "rad/s", "ball angular velocity about x"),
    Signal("theta_b", "rad", "ball rotation angle about y"),
    Signal("q_b", "rad/s", "ball angular velocity about y"),
    Signal("x_b", "m", "ball centre x"),
    Signal("u_b", "m/s", "ball centre velocity along x"),
    Signal("y_b", "m", "ball centre y"),
    Signal("v_b", "m/s", "ball centre velocity along y"),
)
"""Bonci's state vector X of eq. (31), in order."""

STATE14_NAMES: tuple[str, ...] = tuple(s.name for s in STATE14)
_I = {name: i for i, name in enumerate(STATE14_NAMES)}

VARIANTS = ("printed", "corrected")

#: Rank tolerance of :func:`numerical_rank`: singular values below RANK_TOL * sigma_max are zero.
RANK_TOL = 1e-9

_S3 = math.sqrt(3.0) / 2.0


@dataclass(frozen=True)
class BonciParameters:
    """The physical parameters of Bonci's Table III, SI units.

    Attributes
    ----------
    m_b, m_p : float
        Ball and pendulum (body) mass [kg].
    R_b, R_w : float
        Ball and wheel radius [m].
    l : float
        Ball centre to body centre of mass [m].
    I_b : float
        Ball inertia [kg m^2].
    I_p : float
        Body inertia about x and y through its centre of mass (I_px = I_py) [kg m^2].
    I_pz : float
        Body inertia about z [kg m^2] (not given in the paper, errata A13).
    alpha : float
        Zenith angle of the wheel contacts [rad].
    g : float
        Gravitational acceleration [m/s^2].
    """

    m_b: float
    m_p: float
    R_b: float
    R_w: float
    l: float  # noqa: E741 - Bonci's symbol
    I_b: float
    I_p: float
    I_pz: float
    alpha: float
    g: float

    @property
    def D(self) -> float:  # noqa: N802 - Bonci's symbol
        """I_p [I_b + R_b^2 (m_b + m_p)] + l^2 m_p (I_b + R_b^2 m_b) [kg^2 m^4]."""
        return (self.I_p * (self.I_b + self.R_b**2 * (self.m_b + self.m_p))
                + self.l**2 * self.m_p * (self.I_b + self.R_b**2 * self.m_b))

    @classmethod
    def from_robot(cls, robot: RobotParams) -> BonciParameters:
        """Bonci's parameters of a robot that fits his model.

        Raises
        ------
        ValueError
            Unless the robot has three omniwheels at azimuths 0, 120 and 240 deg (Bonci's
            beta = 0, beta + 2 pi / 3, beta - 2 pi / 3), I_x = I_y and no products of inertia.
            The wheel inertia is ignored (Bonci has none).
        """
        d = robot.drive
        if not isinstance(d, OmniwheelDrive) or d.n_actuators != 3:
            raise ValueError("Bonci's model needs three omniwheels")
        want = (0.0, 2 * math.pi / 3, 4 * math.pi / 3)
        got = tuple(a % (2 * math.pi) for a in d.azimuths)
        if any(abs(a - b) > 1e-9 for a, b in zip(got, want, strict=True)):
            raise ValueError("Bonci's model needs wheel azimuths 0, 120, 240 deg (beta = 0)")
        ix, iy, iz = robot.body.inertia
        if abs(ix - iy) > 1e-12 * max(ix, iy) or any(robot.body.products_of_inertia):
            raise ValueError("Bonci's model needs I_x = I_y and no products of inertia")
        return cls(
            m_b=robot.ball.mass, m_p=robot.body.mass, R_b=robot.ball.radius,
            R_w=d.wheel_radius, l=robot.body.com_height, I_b=robot.ball.inertia, I_p=ix,
            I_pz=iz, alpha=d.zenith_angle, g=robot.gravity,
        )


def without_wheel_inertia(robot: RobotParams) -> RobotParams:
    """The robot with zero actuator inertia, as in Bonci's model (``dataclasses.replace``)."""
    d = robot.drive
    if isinstance(d, OmniwheelDrive):
        return replace(robot, drive=replace(d, wheel_inertia=0.0))
    if hasattr(d, "roller_inertia"):
        return replace(robot, drive=replace(d, roller_inertia=0.0))
    return robot


def coefficients(params: BonciParameters, variant: str = "corrected") -> dict[str, float]:
    """Bonci's named coefficients of eq. (32)-(33).

    Parameters
    ----------
    params : BonciParameters
    variant : {"corrected", "printed"}
        ``"printed"`` evaluates the formulas as printed (see the module docstring for how the
        ambiguous ones are read); ``"corrected"`` applies errata A7, A8, A10.

    Returns
    -------
    dict
        ``a``, ``a_tilde``, ``a_hat`` [1/s^2 or m/s^2 per rad], ``b``, ``b_bar``, ``b_tilde``
        [1/(kg m^2)], ``b_hat`` [1/(kg m)].
    """
    _check_variant(variant)
    p = params
    m11 = p.I_b + p.R_b**2 * (p.m_b + p.m_p)
    d = p.D
    ca, sa = math.cos(p.alpha), math.sin(p.alpha)
    k = p.R_b / p.R_w
    a_tilde = -p.g * p.l * p.m_p * (p.R_b * p.m_p * p.l) / d
    b = k * ca * (m11 + p.R_b * p.l * p.m_p) / d
    b_bar = -k * sa / p.I_pz
    if variant == "corrected":
        a = p.g * p.l * p.m_p * m11 / d
        b_tilde = -k * ca * (p.I_p + p.m_p * p.l * (p.l + p.R_b)) / d
        b_hat = p.R_b * b_tilde
    else:
        d_printed = (p.I_p * (p.I_p + p.R_b**2 * (p.m_b + p.m_p))
                     + p.l**2 * p.m_p * (p.I_b + p.R_b**2 * p.m_b))
        a = p.g * p.l * p.m_p * m11 / d_printed
        b_tilde = -k * ca * (p.I_p + p.m_p * p.l * (p.I_p + p.R_b)) / d
        b_hat = p.R_b * b_bar
    return {"a": a, "a_tilde": a_tilde, "a_hat": p.R_b * a_tilde, "b": b, "b_bar": b_bar,
            "b_tilde": b_tilde, "b_hat": b_hat}


def state_space(
    params: BonciParameters, variant: str = "corrected"
) -> tuple[np.ndarray, np.ndarray]:
    """Bonci's A (14, 14) and B (14, 3) of eq. (31).

    ``"corrected"``: every entry per errata A7-A12. ``"printed"``: the entries listed in (33),
    and for those (33) does not list (b_{2,3}, b_{4,3}, b_{6,2}, b_{6,3}, b_{8,3}, b_{10,3},
    b_{12,3}, b_{14,3}) the coefficients of eq. (34), all with the printed coefficient values.

    Returns
    -------
    A : ndarray, shape (14, 14)
    B : ndarray, shape (14, 3)
    """
    c = coefficients(params, variant)
    a = np.zeros((14, 14))
    for pos, rate in (("phi", "p"), ("theta", "q"), ("psi", "r"), ("phi_b", "p_b"),
                      ("theta_b", "q_b"), ("x_b", "u_b"), ("y_b", "v_b")):
        a[_I[pos], _I[rate]] = 1.0
    a[_I["p"], _I["phi"]] = a[_I["q"], _I["theta"]] = c["a"]
    a[_I["p_b"], _I["phi"]] = a[_I["q_b"], _I["theta"]] = c["a_tilde"]
    a[_I["u_b"], _I["theta"]] = c["a_hat"]
    a[_I["v_b"], _I["phi"]] = -c["a_hat"]
    bb, bbar, bt, bh = c["b"], c["b_bar"], c["b_tilde"], c["b_hat"]
    b = np.zeros((14, 3))
    b[_I["r"]] = [bbar, bbar, bbar]
    if variant == "corrected":
        b[_I["p"]] = [bb, -bb / 2, -bb / 2]
        b[_I["q"]] = [0.0, _S3 * bb, -_S3 * bb]
        b[_I["p_b"]] = [bt, -bt / 2, -bt / 2]
        b[_I["q_b"]] = [0.0, _S3 * bt, -_S3 * bt]
        b[_I["u_b"]] = [0.0, _S3 * bh, -_S3 * bh]
        b[_I["v_b"]] = [-bh, bh / 2, bh / 2]
    else:
        b[_I["p"]] = [bb, -0.5, -bb / 2]              # b_{2,2} = -1/2 (33); b_{2,3} (34)
        b[_I["q"]] = [0.0, _S3 * bb, -_S3 * bb]       # (33); b_{4,3} (34)
        b[_I["p_b"]] = [bt, -bt / 2, -bbar / 2]       # (33); b_{8,3} = -b-/2 (34)
        b[_I["q_b"]] = [0.0, _S3 * bt, -_S3 * bbar]   # (33); b_{10,3} = -sqrt3/2 b- (34)
        b[_I["u_b"]] = [0.0, _S3 * bh, -_S3 * bh]     # (33); b_{12,3} (34)
        b[_I["v_b"]] = [-bh, bh / 2, bh / 2]          # (33), b^ = R_b b-; b_{14,3} (34)
    return a, b


# ------------------------------------------------------------------------------------------
# From our 10-state linearisation to Bonci's coordinates
# ------------------------------------------------------------------------------------------


def embedding(ball_radius: float) -> np.ndarray:
    """T (14, 10) with X = T x for a rolling state x = [q, q_dot] (angles zero at x = y = 0).

    phi_b = -y / R_b, p_b = -y_dot / R_b, theta_b = x / R_b, q_b = x_dot / R_b (the ball
    rolls: omega_ball = [-y_dot / R_b, x_dot / R_b, 0]).
    """
    r = ball_radius
    t = np.zeros((14, 10))
    rows = {
        "phi": (2, 1.0), "p": (7, 1.0), "theta": (3, 1.0), "q": (8, 1.0), "psi": (4, 1.0),
        "r": (9, 1.0), "phi_b": (1, -1.0 / r), "p_b": (6, -1.0 / r), "theta_b": (0, 1.0 / r),
        "q_b": (5, 1.0 / r), "x_b": (0, 1.0), "u_b": (5, 1.0), "y_b": (1, 1.0), "v_b": (6, 1.0),
    }
    for name, (col, val) in rows.items():
        t[_I[name], col] = val
    return t


def to_bonci_coordinates(
    a10: np.ndarray, b10: np.ndarray, ball_radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Write a 10-state linearisation in Bonci's 14 coordinates.

    Since X = T x has four redundant entries, the 14-state A is not determined by the 10-state
    one: any two choices differ by terms that vanish on rolling states. This returns Bonci's
    structure: kinematic rows as in (31) (phi_dot = p, ..., phi_b_dot = p_b, x_b_dot = u_b, ...)
    and each rate row d/dt (T x) = T A10 P X + T B10 U with the left inverse P that reads
    x = [x_b, y_b, phi, theta, psi] and q_dot = [u_b, v_b, p, q, r] (ball translation and body
    states; the ball angles are not read). For a frictionless model the rate rows depend on the
    tilt angles only, as in Bonci's A.

    Parameters
    ----------
    a10 : ndarray, shape (10, 10)
    b10 : ndarray, shape (10, n)
    ball_radius : float
        R_b [m].

    Returns
    -------
    A : ndarray, shape (14, 14)
    B : ndarray, shape (14, n)
    """
    t = embedding(ball_radius)
    p = np.zeros((10, 14))
    for col, name in enumerate(("x_b", "y_b", "phi", "theta", "psi",
                                "u_b", "v_b", "p", "q", "r")):
        p[col, _I[name]] = 1.0
    a14 = t @ np.asarray(a10) @ p
    b14 = t @ np.asarray(b10)
    for pos, rate in (("phi", "p"), ("theta", "q"), ("psi", "r"), ("phi_b", "p_b"),
                      ("theta_b", "q_b"), ("x_b", "u_b"), ("y_b", "v_b")):
        a14[_I[pos]] = 0.0
        a14[_I[pos], _I[rate]] = 1.0
        b14[_I[pos]] = 0.0
    return a14, b14


def coefficients_from_linearization(
    a10: np.ndarray, b10: np.ndarray, ball_radius: float
) -> dict[str, float]:
    """Bonci's named coefficients read from a 10-state linearisation at the upright rest state.

    a = d phi_ddot / d phi, a~ = d p_b_dot / d phi = -(d y_ddot / d phi) / R_b,
    a^ = d x_ddot / d theta, b = d phi_ddot / d tau_1, b- = d psi_ddot / d tau_1,
    b~ = d p_b_dot / d tau_1 = -(d y_ddot / d tau_1) / R_b, b^ = -d y_ddot / d tau_1.
    """
    a, b = np.asarray(a10), np.asarray(b10)
    r = ball_radius
    return {
        "a": float(a[7, 2]), "a_tilde": float(-a[6, 2] / r), "a_hat": float(a[5, 3]),
        "b": float(b[7, 0]), "b_bar": float(b[9, 0]), "b_tilde": float(-b[6, 0] / r),
        "b_hat": float(-b[6, 0]),
    }


def linearization_without_wheel_inertia(
    robot: RobotParams, model: str = "3d"
) -> tuple[np.ndarray, np.ndarray]:
    """Our A (10, 10), B (10, 3) at the upright rest state, wheel inertia set to zero.

    Parameters
    ----------
    robot : RobotParams
    model : {"3d", "newton-euler"}
        :class:`ballbot.models.threed.Ballbot3D` (analytic Jacobians) or
        :class:`ballbot.models.newton_euler.NewtonEulerBallbot` (complex-step Jacobians).
    """
    bare = without_wheel_inertia(robot)
    x0, u0 = np.zeros(10), np.zeros(bare.drive.n_actuators)
    if model == "3d":
        from ballbot.models.threed import Ballbot3D

        return Ballbot3D(bare).jacobians(x0, u0)
    if model == "newton-euler":
        from ballbot.models.newton_euler import NewtonEulerBallbot

        return NewtonEulerBallbot(bare).jacobians(x0, u0)
    raise ValueError(f"model must be '3d' or 'newton-euler', not {model!r}")


@dataclass(frozen=True)
class CoefficientRow:
    """One row of :func:`coefficient_table`.

    Attributes
    ----------
    name : str
        The coefficient and where it appears.
    printed, corrected, ours : float
        As printed, as corrected (errata), and read from our numeric linearisation.
    verdict : str
        ``"printed ok, corrected ok"`` etc.: agreement with ``ours`` to ``rtol`` relative.
    """

    name: str
    printed: float
    corrected: float
    ours: float
    verdict: str

    def as_tuple(self) -> tuple[str, float, float, float, str]:
        """(name, printed, corrected, ours, verdict)."""
        return (self.name, self.printed, self.corrected, self.ours, self.verdict)


def coefficient_table(
    robot: RobotParams, *, model: str = "3d", rtol: float = 1e-6
) -> list[CoefficientRow]:
    """Bonci's coefficients as printed, as corrected and from our linearisation.

    Parameters
    ----------
    robot : RobotParams
        A robot that fits Bonci's model (:meth:`BonciParameters.from_robot`); its wheel
        inertia is set to zero for the comparison (Bonci has none).
    model : {"3d", "newton-euler"}
        Which of our models is linearised (:func:`linearization_without_wheel_inertia`).
    rtol : float
        Relative tolerance of the verdicts.

    Returns
    -------
    list of CoefficientRow
        The named coefficients of (32)-(33), the entries that errata A9-A12 correct, b_{4,2}
        (printed right) as a control and b_{14,2} = b^/2 (printed with the b^ of A10).
        Units: A entries 1/s^2 (rate rows of angles) or m/(s^2 rad); B entries 1/(kg m^2) or
        1/(kg m).
    """
    prm = BonciParameters.from_robot(robot)
    a10, b10 = linearization_without_wheel_inertia(robot, model)
    a_pr, b_pr = state_space(prm, "printed")
    a_co, b_co = state_space(prm, "corrected")
    a_us, b_us = to_bonci_coordinates(a10, b10, prm.R_b)
    c_pr, c_co = coefficients(prm, "printed"), coefficients(prm, "corrected")
    c_us = coefficients_from_linearization(a10, b10, prm.R_b)
    rows: list[tuple[str, float, float, float]] = []
    labels = {
        "a": "a = a_{2,1} = a_{4,3} (A7)", "a_tilde": "a~ = a_{8,1} = a_{10,3}",
        "a_hat": "a^ = a_{12,3} = -a_{14,1}", "b": "b = b_{2,1}", "b_bar": "b- = b_{6,1}",
        "b_tilde": "b~ = b_{8,1} (A8)", "b_hat": "b^ = R_b b~ (A10)",
    }
    for key, label in labels.items():
        rows.append((label, c_pr[key], c_co[key], c_us[key]))
    entries = {
        "b_{2,2} (A9)": (("p", 1), b_pr, b_co, b_us),
        "b_{4,2}": (("q", 1), b_pr, b_co, b_us),
        "b_{14,1} (A10)": (("v_b", 0), b_pr, b_co, b_us),
        "b_{14,2}": (("v_b", 1), b_pr, b_co, b_us),
    }
    for label, ((row, col), mp, mc, mu) in entries.items():
        rows.append((label, mp[_I[row], col], mc[_I[row], col], mu[_I[row], col]))
    # Eq. (34) prints three entries differently from (33) (A11, A12).
    rows.append(("(34) p_b_dot, u_2: -b-/2 (A11)", -c_pr["b_bar"] / 2, b_co[_I["p_b"], 1],
                 b_us[_I["p_b"], 1]))
    rows.append(("(34) q_b_dot, u_2: sqrt3/2 b- (A11)", _S3 * c_pr["b_bar"],
                 b_co[_I["q_b"], 1], b_us[_I["q_b"], 1]))
    rows.append(("(34) u_b_dot, u_2: sqrt3/2 b (A12)", _S3 * c_pr["b"], b_co[_I["u_b"], 1],
                 b_us[_I["u_b"], 1]))
    del a_pr, a_co, a_us
    out = []
    for name, pr, co, us in rows:
        verdict = (f"printed {'ok' if _close(pr, us, rtol) else 'differs'}, "
                   f"corrected {'ok' if _close(co, us, rtol) else 'differs'}")
        out.append(CoefficientRow(name, float(pr), float(co), float(us), verdict))
    return out


def format_table(rows: Sequence[CoefficientRow]) -> str:
    """A Markdown table of :func:`coefficient_table` rows (6 significant digits)."""
    lines = ["| coefficient | printed | corrected | ours | verdict |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.name} | {r.printed:.6g} | {r.corrected:.6g} | {r.ours:.6g} | "
                     f"{r.verdict} |")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------
# Controllability and observability
# ------------------------------------------------------------------------------------------


def numerical_rank(matrix: np.ndarray, tol: float = RANK_TOL) -> tuple[int, np.ndarray]:
    """Rank as the number of singular values above ``tol * sigma_max``.

    Returns
    -------
    rank : int
    singular_values : ndarray
        In decreasing order.
    """
    s = np.linalg.svd(np.asarray(matrix, dtype=float), compute_uv=False)
    if s.size == 0 or s[0] == 0.0:
        return 0, s
    return int(np.sum(s > tol * s[0])), s


def controllability_matrix(a: np.ndarray, b: np.ndarray, normalise: bool = True) -> np.ndarray:
    """[B, A B, ..., A^(n-1) B] (python-control's ``ctrb``), optionally time-scaled.

    With ``normalise`` A is divided by its spectral norm and B by its own: a change of time
    unit and of input unit, which leaves the rank unchanged but keeps the blocks A^k B of
    comparable size, so that a relative SVD tolerance is meaningful.
    """
    import control

    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if normalise:
        na, nb = np.linalg.norm(a, 2), np.linalg.norm(b, 2)
        a = a / na if na > 0 else a
        b = b / nb if nb > 0 else b
    return np.asarray(control.ctrb(a, b))


def observability_matrix(a: np.ndarray, c: np.ndarray, normalise: bool = True) -> np.ndarray:
    """[C; C A; ...; C A^(n-1)] (python-control's ``obsv``), time-scaled like
    :func:`controllability_matrix`."""
    import control

    a = np.asarray(a, dtype=float)
    c = np.asarray(c, dtype=float)
    if normalise:
        na = np.linalg.norm(a, 2)
        a = a / na if na > 0 else a
    return np.asarray(control.obsv(a, c))


def uncontrollable_directions(ball_radius: float) -> np.ndarray:
    """The four left null vectors of the 14-state controllability matrix (errata A14), (4, 14).

    Rows: x_b - R_b theta_b, u_b - R_b q_b, y_b + R_b phi_b, v_b + R_b p_b. Each combination
    stays constant (the velocity ones) or drifts at the constant velocity one (the position
    ones): they only say that the ball's angles and position are redundant.
    """
    r = ball_radius
    out = np.zeros((4, 14))
    for row, (pos, ang, sign) in enumerate((("x_b", "theta_b", -1), ("u_b", "q_b", -1),
                                            ("y_b", "phi_b", 1), ("v_b", "p_b", 1))):
        out[row, _I[pos]] = 1.0
        out[row, _I[ang]] = sign * r
    return out


def rank_report(robot: RobotParams, *, model: str = "3d",
                tol: float = RANK_TOL) -> dict[str, Any]:
    """Controllability and observability ranks of Bonci's and our models.

    Returns
    -------
    dict
        For each of ``printed``, ``corrected`` (Bonci's 14-state A, B) and ``ours`` (our
        linearisation in Bonci's coordinates, :func:`to_bonci_coordinates`): the controllability
        rank and the observability rank with C = I_14; ``ours_10``: the controllability rank of
        our 10-state model; ``bonci_10``: of Bonci's first ten states (corrected), his "10x10
        system"; ``tol``: the relative SVD tolerance used (on time-scaled matrices, see
        :func:`controllability_matrix`).
    """
    prm = BonciParameters.from_robot(robot)
    a10, b10 = linearization_without_wheel_inertia(robot, model)
    mats = {
        "printed": state_space(prm, "printed"),
        "corrected": state_space(prm, "corrected"),
        "ours": to_bonci_coordinates(a10, b10, prm.R_b),
    }
    out: dict[str, Any] = {"tol": tol}
    for key, (a, b) in mats.items():
        out[key] = {
            "controllability_rank": numerical_rank(controllability_matrix(a, b), tol)[0],
            "observability_rank": numerical_rank(observability_matrix(a, np.eye(14)), tol)[0],
        }
    out["ours_10"] = numerical_rank(controllability_matrix(a10, b10), tol)[0]
    a_c, b_c = mats["corrected"]
    out["bonci_10"] = numerical_rank(controllability_matrix(a_c[:10, :10], b_c[:10]), tol)[0]
    return out


def _close(a: float, b: float, rtol: float) -> bool:
    return abs(a - b) <= rtol * max(abs(a), abs(b))


def _check_variant(variant: str) -> None:
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {', '.join(VARIANTS)}, not {variant!r}")
