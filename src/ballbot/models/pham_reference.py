"""Pham et al. 2018's printed closed forms, as published and as corrected (docs/errata.md D).

D. B. Pham, H. Kim, J. Kim, S.-G. Lee, "Balancing and Transferring Control of a Ball Segway Using
a Double-Loop Approach", IEEE Control Systems Magazine 38(2), 2018. These functions are
*references*: the package's model is derived independently in :mod:`ballbot.models.planar`, and
the tests compare the two. Each function names its equation and the errata items it applies.

Every function takes a :class:`PhamParameters` (numbers, or SymPy symbols from
:meth:`PhamParameters.symbolic`), a :class:`~ballbot.params.RobotParams` or a built-in robot name,
and returns NumPy arrays / floats for numbers and SymPy matrices / expressions for symbols.
Pham's coordinates: q_x = [y_k, theta_x] (y-z plane, our [y, phi]), q_y = [x_k, theta_y] (x-z
plane, our [x, theta]), yaw theta_z (our psi); tau_x, tau_y, tau_z are Pham's virtual torques,
with the physical torque on the ball T = (r_k / r_w) [-tau_x, -tau_y, +tau_z] (errata D20,
:func:`ballbot.drives.pham_virtual_to_ball_torque`).

Friction differs in kind from the package's model: Pham's D(q_dot) puts the "ball-body" friction
b_rx, d_rx on theta_x_dot alone (b_ry, d_ry on theta_y_dot), whereas the package's ball-body
friction acts on the ball's rotation relative to the body, omega_rel_x = -y_dot/r_k - phi_dot.
The ball-ground terms (b_y, d_y on y_k_dot; b_x, d_x on x_k_dot) agree.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError
from ballbot.params import OmniwheelDrive, RobotParams

#: Numbers printed in the paper's "Numerical Simulation" section.
PRINTED_VALUES: dict[str, float] = {
    "g_r3(0)": 0.17, "g_p3(0)": 0.17, "K_pr": 6.0, "K_pp": 6.0, "K_ir": 36.0, "K_ip": 36.0,
    "xi": 0.2, "omega_n": 2.5,
}


@dataclass(frozen=True)
class PhamParameters:
    """The symbols of Pham et al.'s Table 1 (SI units, alpha in radians).

    Attributes
    ----------
    m_k, r_k, I_k : ball mass [kg], radius [m], inertia [kg m^2]
    m_a, l : body mass [kg], ball centre to body centre of mass [m]
    I_x, I_y, I_z : body inertias about its centre of mass [kg m^2]
    r_w, I_w : omniwheel radius [m] and axle inertia [kg m^2]
    alpha : zenith angle of the wheels [rad]
    g : gravitational acceleration [m/s^2]
    """

    m_k: Any
    r_k: Any
    I_k: Any
    m_a: Any
    l: Any  # noqa: E741 (Pham's symbol)
    I_x: Any
    I_y: Any
    I_z: Any
    r_w: Any
    I_w: Any
    alpha: Any
    g: Any

    @classmethod
    def from_robot(cls, robot: RobotParams | str) -> PhamParameters:
        """From a robot with three omniwheels (Pham's layout: 120 deg apart)."""
        from ballbot.robotfile import load_robot

        robot = load_robot(robot)
        d = robot.drive
        if not isinstance(d, OmniwheelDrive) or d.n_actuators != 3:
            raise BallbotInputError(
                f"robot '{robot.name}': Pham's closed forms need three omniwheels "
                f"(drive: {d.kind}, {d.n_actuators} actuators)"
            )
        ix, iy, iz = robot.body.inertia
        return cls(
            m_k=robot.ball.mass, r_k=robot.ball.radius, I_k=robot.ball.inertia,
            m_a=robot.body.mass, l=robot.body.com_height, I_x=ix, I_y=iy, I_z=iz,
            r_w=d.wheel_radius, I_w=d.wheel_inertia, alpha=d.zenith_angle, g=robot.gravity,
        )

    @classmethod
    def symbolic(cls) -> PhamParameters:
        """SymPy symbols (positive) named as the fields; m_k, r_k, ... equal those of
        :func:`ballbot.models.planar.parameter_symbols`."""
        import sympy as sp

        return cls(**{f.name: sp.Symbol(f.name, positive=True) for f in fields(cls)})

    @property
    def is_symbolic(self) -> bool:
        """Whether any field is a SymPy expression."""
        return _symbolic(*(getattr(self, f.name) for f in fields(self)))

    @property
    def wheel_coefficient(self) -> Any:
        """k = 3 I_w cos^2(alpha) / (2 r_w^2) [kg], the wheels' term of M_11 in eq. (7)."""
        return 3 * self.I_w * _ops(self).cos(self.alpha) ** 2 / (2 * self.r_w**2)


def _symbolic(*values: Any) -> bool:
    import sys

    sp = sys.modules.get("sympy")
    return sp is not None and any(isinstance(v, sp.Basic) for v in values)


class _Num:
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    sign = staticmethod(np.sign)

    @staticmethod
    def matrix(rows: list[list[Any]]) -> np.ndarray:
        return np.array(rows, dtype=float)

    @staticmethod
    def vector(items: list[Any]) -> np.ndarray:
        return np.array(items, dtype=float)


class _Sym:
    def __init__(self) -> None:
        import sympy as sp

        self.sin, self.cos, self.sign = sp.sin, sp.cos, sp.sign
        self.matrix = sp.Matrix
        self.vector = lambda items: sp.Matrix(items)


def _ops(p: PhamParameters, *values: Any) -> Any:
    return _Sym() if (p.is_symbolic or _symbolic(*values)) else _Num


def _params(p: PhamParameters | RobotParams | str) -> PhamParameters:
    return p if isinstance(p, PhamParameters) else PhamParameters.from_robot(p)


# ------------------------------------------------------------------------------------------
# Eq. (7): y-z plane, q_x = [y_k, theta_x]; eq. (8): x-z plane, q_y = [x_k, theta_y]
# ------------------------------------------------------------------------------------------


def mass_matrix_yz(p: PhamParameters | RobotParams | str, theta_x: Any) -> Any:
    """M(q_x) of eq. (7) (printed correctly in (7) and in the sidebar), shape (2, 2)."""
    p = _params(p)
    o = _ops(p, theta_x)
    k = p.wheel_coefficient
    m12 = k * p.r_k - p.m_a * p.l * o.cos(theta_x)
    return o.matrix([
        [p.m_k + p.I_k / p.r_k**2 + p.m_a + k, m12],
        [m12, p.m_a * p.l**2 + k * p.r_k**2 + p.I_x],
    ])


def coriolis_matrix_yz(p: PhamParameters | RobotParams | str, theta_x: Any,
                       theta_x_dot: Any) -> Any:
    """C(q_x, q_x_dot) of eq. (7): [[0, m_a l theta_x_dot sin theta_x], [0, 0]]."""
    p = _params(p)
    o = _ops(p, theta_x, theta_x_dot)
    return o.matrix([[0, p.m_a * p.l * theta_x_dot * o.sin(theta_x)], [0, 0]])


def gravity_vector_yz(p: PhamParameters | RobotParams | str, theta_x: Any, *,
                      printed: bool = False) -> Any:
    """G(q_x) of eq. (7): [0, -m_a g l sin theta_x].

    ``printed=True`` gives the sidebar's second listing, [0, -m_a g / sin theta_x] (errata D2);
    eq. (7) itself prints the correct form.
    """
    p = _params(p)
    o = _ops(p, theta_x)
    if printed:
        return o.vector([0, -p.m_a * p.g / o.sin(theta_x)])
    return o.vector([0, -p.m_a * p.g * p.l * o.sin(theta_x)])


def potential_energy_yz(p: PhamParameters | RobotParams | str, theta_x: Any, *,
                        printed: bool = False) -> Any:
    """V_x of the sidebar: m_a g l cos theta_x (errata D1); printed: m_a g / cos theta_x."""
    p = _params(p)
    o = _ops(p, theta_x)
    if printed:
        return p.m_a * p.g / o.cos(theta_x)
    return p.m_a * p.g * p.l * o.cos(theta_x)


def kinetic_energy_yz(p: PhamParameters | RobotParams | str, y_dot: Any, theta_x: Any,
                      theta_x_dot: Any) -> Any:
    """T_x = T_kx + T_ax + T_wx of the sidebar (printed correctly; l_w there reads I_w)."""
    p = _params(p)
    o = _ops(p, y_dot, theta_x, theta_x_dot)
    ball = (p.m_k + p.I_k / p.r_k**2) * y_dot**2 / 2
    body = (p.I_x * theta_x_dot**2 / 2
            + p.m_a * (y_dot - p.l * theta_x_dot * o.cos(theta_x)) ** 2 / 2
            + p.m_a * p.l**2 * theta_x_dot**2 * o.sin(theta_x) ** 2 / 2)
    wheels = p.wheel_coefficient * (y_dot + p.r_k * theta_x_dot) ** 2 / 2
    return ball + body + wheels


def friction_vector_yz(p: PhamParameters | RobotParams | str, y_dot: Any, theta_x_dot: Any,
                       b_y: Any = 0.0, b_rx: Any = 0.0, d_y: Any = 0.0,
                       d_rx: Any = 0.0) -> Any:
    """D(q_x_dot) of eq. (7): [b_y y_dot + d_y sign(y_dot), b_rx theta_dot + d_rx sign(theta_dot)].

    Note the "ball-body" terms act on theta_x_dot alone (the package's model uses omega_rel).
    """
    p = _params(p)
    o = _ops(p, y_dot, theta_x_dot, b_y, b_rx, d_y, d_rx)
    return o.vector([b_y * y_dot + d_y * o.sign(y_dot),
                     b_rx * theta_x_dot + d_rx * o.sign(theta_x_dot)])


def input_vector_yz(p: PhamParameters | RobotParams | str) -> Any:
    """Q_x / tau_x of eq. (7): [1/r_w, r_k/r_w] (errata D20 for the meaning of tau_x)."""
    p = _params(p)
    return _ops(p).vector([1 / p.r_w, p.r_k / p.r_w])


def mass_matrix_xz(p: PhamParameters | RobotParams | str, theta_y: Any) -> Any:
    """M(q_y) of eq. (8), shape (2, 2)."""
    p = _params(p)
    o = _ops(p, theta_y)
    k = p.wheel_coefficient
    m12 = p.m_a * p.l * o.cos(theta_y) - k * p.r_k
    return o.matrix([
        [p.m_k + p.I_k / p.r_k**2 + k + p.m_a, m12],
        [m12, k * p.r_k**2 + p.m_a * p.l**2 + p.I_y],
    ])


def coriolis_matrix_xz(p: PhamParameters | RobotParams | str, theta_y: Any,
                       theta_y_dot: Any) -> Any:
    """C(q_y, q_y_dot) of eq. (8): [[0, -m_a l theta_y_dot sin theta_y], [0, 0]]."""
    p = _params(p)
    o = _ops(p, theta_y, theta_y_dot)
    return o.matrix([[0, -p.m_a * p.l * theta_y_dot * o.sin(theta_y)], [0, 0]])


def gravity_vector_xz(p: PhamParameters | RobotParams | str, theta_y: Any, *,
                      printed: bool = False) -> Any:
    """G(q_y) of eq. (8): [0, -m_a g l sin theta_y] (errata D3); printed: [0, -m_a g sin]."""
    p = _params(p)
    o = _ops(p, theta_y)
    lever = 1 if printed else p.l
    return o.vector([0, -p.m_a * p.g * lever * o.sin(theta_y)])


def friction_vector_xz(p: PhamParameters | RobotParams | str, x_dot: Any, theta_y_dot: Any,
                       b_x: Any = 0.0, b_ry: Any = 0.0, d_x: Any = 0.0,
                       d_ry: Any = 0.0) -> Any:
    """D(q_y_dot) of eq. (8): [b_x x_dot + d_x sign(x_dot), b_ry theta_dot + d_ry sign(theta_dot)].

    The paper prints "b_y theta_y_dot" in the second entry; its text names that coefficient the
    ball-body damping of the x-z plane, i.e. b_ry (errata D23; a typesetting slip).
    """
    p = _params(p)
    o = _ops(p, x_dot, theta_y_dot, b_x, b_ry, d_x, d_ry)
    return o.vector([b_x * x_dot + d_x * o.sign(x_dot),
                     b_ry * theta_y_dot + d_ry * o.sign(theta_y_dot)])


def input_vector_xz(p: PhamParameters | RobotParams | str) -> Any:
    """Q_y / tau_y of eq. (8): [-1/r_w, r_k/r_w] (errata D20)."""
    p = _params(p)
    return _ops(p).vector([-1 / p.r_w, p.r_k / p.r_w])


# ------------------------------------------------------------------------------------------
# Eq. (11)-(12): f_r3 + g_r3 u_x etc., computed from (7)-(8) and as printed with Table 1
# ------------------------------------------------------------------------------------------


def _solve2(m: Any, rhs: Any) -> tuple[Any, Any]:
    det = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    return ((m[1, 1] * rhs[0] - m[0, 1] * rhs[1]) / det,
            (m[0, 0] * rhs[1] - m[1, 0] * rhs[0]) / det)


def _printed_den(o: Any, th: Any, printed_cos: bool = False) -> Any:
    c = o.cos(th)
    return 0.075 * c - 0.65 * (c if printed_cos else c**2) + 2.2


def g_r3(p: PhamParameters | RobotParams | str, theta_x: Any = 0.0, *,
         printed: bool = False) -> Any:
    """g_r3 of eq. (11): d y_k_ddot / d u_x = [M(q_x)^-1 Q_x]_1.

    ``printed=True``: (0.06 cos + 0.21) / (0.075 cos - 0.65 cos^2 + 2.2), the paper's numbers
    for Table 1 (errata D8: g_r3(0) computed from Table 1 differs from the printed 0.17).
    """
    p = _params(p)
    o = _ops(p, theta_x)
    if printed:
        return (0.06 * o.cos(theta_x) + 0.21) / _printed_den(o, theta_x)
    return _solve2(mass_matrix_yz(p, theta_x), input_vector_yz(p))[0]


def g_r4(p: PhamParameters | RobotParams | str, theta_x: Any = 0.0, *,
         printed: bool = False) -> Any:
    """g_r4 of eq. (11): d theta_x_ddot / d u_x; printed (0.25 cos + 0.21) / den."""
    p = _params(p)
    o = _ops(p, theta_x)
    if printed:
        return (0.25 * o.cos(theta_x) + 0.21) / _printed_den(o, theta_x)
    return _solve2(mass_matrix_yz(p, theta_x), input_vector_yz(p))[1]


def g_p3(p: PhamParameters | RobotParams | str, theta_y: Any = 0.0, *,
         printed: bool = False) -> Any:
    """g_p3 of eq. (12): d x_k_ddot / d u_y; printed -(0.06 cos + 0.21) / den.

    Negative (errata D8), although the text gives g_p3(0) = 0.17.
    """
    p = _params(p)
    o = _ops(p, theta_y)
    if printed:
        return -(0.06 * o.cos(theta_y) + 0.21) / _printed_den(o, theta_y)
    return _solve2(mass_matrix_xz(p, theta_y), input_vector_xz(p))[0]


def g_p4(p: PhamParameters | RobotParams | str, theta_y: Any = 0.0, *,
         printed: bool = False) -> Any:
    """g_p4 of eq. (12): d theta_y_ddot / d u_y; printed (0.25 cos + 0.21) / den."""
    p = _params(p)
    o = _ops(p, theta_y)
    if printed:
        return (0.25 * o.cos(theta_y) + 0.21) / _printed_den(o, theta_y)
    return _solve2(mass_matrix_xz(p, theta_y), input_vector_xz(p))[1]


def _drift_yz(p: PhamParameters, th: Any, thd: Any, yd: Any, b_y: Any, b_rx: Any, d_y: Any,
              d_rx: Any) -> tuple[Any, Any]:
    m = mass_matrix_yz(p, th)
    rhs = (-coriolis_matrix_yz(p, th, thd) @ _vec(p, [yd, thd])
           - friction_vector_yz(p, yd, thd, b_y, b_rx, d_y, d_rx) - gravity_vector_yz(p, th))
    return _solve2(m, rhs)


def _drift_xz(p: PhamParameters, th: Any, thd: Any, xd: Any, b_x: Any, b_ry: Any, d_x: Any,
              d_ry: Any) -> tuple[Any, Any]:
    m = mass_matrix_xz(p, th)
    rhs = (-coriolis_matrix_xz(p, th, thd) @ _vec(p, [xd, thd])
           - friction_vector_xz(p, xd, thd, b_x, b_ry, d_x, d_ry) - gravity_vector_xz(p, th))
    return _solve2(m, rhs)


def _vec(p: PhamParameters, items: list[Any]) -> Any:
    o = _ops(p, *items)
    return o.vector(items)


def f_r3(p: PhamParameters | RobotParams | str, theta_x: Any, theta_x_dot: Any,
         y_dot: Any = 0.0, b_y: Any = 0.0, b_rx: Any = 0.0, d_y: Any = 0.0, d_rx: Any = 0.0,
         *, printed: bool = False) -> Any:
    """f_r3 of eq. (11): y_k_ddot at zero input, [M^-1 (-C q_dot - D - G)]_1.

    ``printed=True``: the paper's numeric form for Table 1, with the friction symbols read as
    errata D4 says (b_y, d_y on y_k_dot; b_rx, d_rx on theta_x_dot). errata D5: its numerator is
    normalised by 1/1000, its denominator by about 1/1027, so it is about 2.7 % too large.
    """
    p = _params(p)
    if not printed:
        return _drift_yz(p, theta_x, theta_x_dot, y_dot, b_y, b_rx, d_y, d_rx)[0]
    o = _ops(p, theta_x, theta_x_dot, y_dot)
    s, c = o.sin(theta_x), o.cos(theta_x)
    num = (7.59 * s - 65.5 * o.sin(2 * theta_x) + 11.5 * theta_x_dot**2 * s
           + 0.45 * b_y * y_dot - 0.03 * b_rx * theta_x_dot + 0.52 * b_rx * theta_x_dot * c
           + 0.45 * d_y * o.sign(y_dot) - 0.03 * d_rx * o.sign(theta_x_dot)
           + 0.52 * d_rx * o.sign(theta_x_dot) * c)
    return -0.05 * num / _printed_den(o, theta_x)


def f_r4(p: PhamParameters | RobotParams | str, theta_x: Any, theta_x_dot: Any,
         y_dot: Any = 0.0, b_y: Any = 0.0, b_rx: Any = 0.0, d_y: Any = 0.0, d_rx: Any = 0.0,
         *, printed: bool = False) -> Any:
    """f_r4 of eq. (11): theta_x_ddot at zero input.

    ``printed=True`` keeps the printed "0.32 theta_x^2 sin 2theta_x" and the spurious last term
    (0.25 cos + 0.21)/den, which is g_r4 (errata D6: theta_x_dot^2, and no such term).
    """
    p = _params(p)
    if not printed:
        return _drift_yz(p, theta_x, theta_x_dot, y_dot, b_y, b_rx, d_y, d_rx)[1]
    o = _ops(p, theta_x, theta_x_dot, y_dot)
    s, c = o.sin(theta_x), o.cos(theta_x)
    num = (25.1 * s + 0.037 * theta_x_dot**2 * s - 0.32 * theta_x**2 * o.sin(2 * theta_x)
           - (0.1 * b_rx * theta_x_dot - 0.0015 * b_y * y_dot + 0.025 * b_y * y_dot * c)
           - (0.1 * d_rx * o.sign(theta_x_dot) - 0.0015 * d_y * o.sign(y_dot))
           + 0.025 * d_y * o.sign(y_dot) * c
           + 0.25 * c + 0.21)
    return num / _printed_den(o, theta_x)


def f_p3(p: PhamParameters | RobotParams | str, theta_y: Any, theta_y_dot: Any,
         x_dot: Any = 0.0, b_x: Any = 0.0, b_ry: Any = 0.0, d_x: Any = 0.0, d_ry: Any = 0.0,
         *, printed: bool = False) -> Any:
    """f_p3 of eq. (12): x_k_ddot at zero input.

    ``printed=True`` keeps the printed denominator 0.075 cos - 0.65 cos + 2.2 (errata D7:
    cos^2); the printed "0.44 b_x y_k_dot" is read as x_k_dot (there is no y_k in this plane).
    """
    p = _params(p)
    if not printed:
        return _drift_xz(p, theta_y, theta_y_dot, x_dot, b_x, b_ry, d_x, d_ry)[0]
    o = _ops(p, theta_y, theta_y_dot, x_dot)
    s, c = o.sin(theta_y), o.cos(theta_y)
    num = (65.5 * o.sin(2 * theta_y) - 7.59 * s - 11.3 * theta_y_dot**2 * s
           + 0.03 * b_ry * theta_y_dot + 0.44 * b_x * x_dot - 0.52 * b_ry * theta_y_dot * c
           + 0.03 * d_ry * o.sign(theta_y_dot) + 0.44 * d_x * o.sign(x_dot)
           - 0.52 * d_ry * o.sign(theta_y_dot) * c)
    return -0.05 * num / _printed_den(o, theta_y, printed_cos=True)


def f_p4(p: PhamParameters | RobotParams | str, theta_y: Any, theta_y_dot: Any,
         x_dot: Any = 0.0, b_x: Any = 0.0, b_ry: Any = 0.0, d_x: Any = 0.0, d_ry: Any = 0.0,
         *, printed: bool = False) -> Any:
    """f_p4 of eq. (12): theta_y_ddot at zero input (printed: with "0.32 theta_y^2", cf. D6)."""
    p = _params(p)
    if not printed:
        return _drift_xz(p, theta_y, theta_y_dot, x_dot, b_x, b_ry, d_x, d_ry)[1]
    o = _ops(p, theta_y, theta_y_dot, x_dot)
    s, c = o.sin(theta_y), o.cos(theta_y)
    num = (-25.1 * s - 0.037 * theta_y_dot**2 * s + 0.32 * theta_y**2 * o.sin(2 * theta_y)
           + 0.1 * b_ry * theta_y_dot + 0.0015 * b_x * x_dot - 0.025 * b_x * x_dot * c
           + 0.1 * d_ry * o.sign(theta_y_dot) + 0.0015 * d_x * o.sign(x_dot)
           - 0.025 * d_x * o.sign(x_dot) * c)
    return -num / _printed_den(o, theta_y)


def printed_coefficients() -> dict[str, float]:
    """The numeric coefficients of eq. (11) as printed (frictionless terms).

    Keys: ``den_cos``, ``den_cos2``, ``den_1`` (denominator 0.075 cos - 0.65 cos^2 + 2.2);
    ``g_r3_cos``, ``g_r3_1``; ``g_r4_cos``, ``g_r4_1``; ``f_r3_sin``, ``f_r3_sin2``,
    ``f_r3_thd2_sin`` (inside -0.05 {...}); ``f_r4_sin``, ``f_r4_thd2_sin``, ``f_r4_sin2``.
    """
    return {
        "den_cos": 0.075, "den_cos2": 0.65, "den_1": 2.2,
        "g_r3_cos": 0.06, "g_r3_1": 0.21, "g_r4_cos": 0.25, "g_r4_1": 0.21,
        "f_r3_sin": 7.59, "f_r3_sin2": 65.5, "f_r3_thd2_sin": 11.5,
        "f_r4_sin": 25.1, "f_r4_thd2_sin": 0.037, "f_r4_sin2": 0.32,
    }


def computed_coefficients(p: PhamParameters | RobotParams | str,
                          normalization: float | None = None) -> dict[str, float]:
    """The coefficients of :func:`printed_coefficients`, computed from eq. (7) and Table 1.

    Writing det M(q_x) = a cos + b cos^2 + c (b < 0), every term of eq. (11) is a trigonometric
    polynomial over det; the paper divides numerator and denominator by a common factor.
    ``normalization`` is that factor; the default, -b / 0.65 = m_a^2 l^2 / 0.65, reproduces the
    printed cos^2 coefficient (1027.24 for Table 1, errata D5). The f_r3 entries are given
    inside the printed -0.05 {...}.
    """
    p = _params(p)
    k = p.wheel_coefficient
    m11 = p.m_k + p.I_k / p.r_k**2 + p.m_a + k
    m22 = p.m_a * p.l**2 + k * p.r_k**2 + p.I_x
    mal = p.m_a * p.l
    n = mal**2 / 0.65 if normalization is None else normalization
    return {
        "den_cos": 2 * k * p.r_k * mal / n,
        "den_cos2": mal**2 / n,
        "den_1": (m11 * m22 - (k * p.r_k) ** 2) / n,
        "g_r3_cos": mal * p.r_k / p.r_w / n,
        "g_r3_1": (p.I_x + mal * p.l) / p.r_w / n,
        "g_r4_cos": mal / p.r_w / n,
        "g_r4_1": (m11 - k) * p.r_k / p.r_w / n,
        "f_r3_sin": k * p.r_k * mal * p.g / n / 0.05,
        "f_r3_sin2": mal**2 * p.g / 2 / n / 0.05,
        "f_r3_thd2_sin": m22 * mal / n / 0.05,
        "f_r4_sin": m11 * mal * p.g / n,
        "f_r4_thd2_sin": k * p.r_k * mal / n,
        "f_r4_sin2": mal**2 / 2 / n,
    }


def pi_gains(g3: float, xi: float = 0.2, omega_n: float = 2.5) -> tuple[float, float]:
    """PI gains of eq. (38)-(39) (or (41)-(42)): K_p = 2 xi omega_n / g3, K_i = omega_n^2 / g3.

    errata D9: the published K_p = 6, K_i = 36 fit no single g3 (K_p / K_i = 2 xi / omega_n =
    0.16, not 1/6); with g3 = g_p3(0) < 0 both x-z gains are negative.
    """
    return 2 * xi * omega_n / g3, omega_n**2 / g3


# ------------------------------------------------------------------------------------------
# Sidebar "Linear Model of the Two-Dimensional Ball Segway System": A_r, B_r, A_p, B_p
# ------------------------------------------------------------------------------------------


def mau_r(p: PhamParameters | RobotParams | str) -> Any:
    """mau_r of the linear-model sidebar, printed correctly: 2 r_w^2 r_k^2 det M(q_x = 0)."""
    p = _params(p)
    c2 = _ops(p).cos(p.alpha) ** 2
    m = p.m_a + p.m_k
    return (2 * p.r_w**2 * p.I_k * (p.I_x + p.m_a * p.l**2)
            + 3 * p.I_w * m * p.r_k**4 * c2
            + 2 * p.I_x * m * p.r_k**2 * p.r_w**2
            + 3 * (p.I_k + p.I_x + 2 * p.m_a * p.l * p.r_k) * p.I_w * p.r_k**2 * c2
            + 2 * p.m_a * p.m_k * p.l**2 * p.r_k**2 * p.r_w**2
            + 3 * p.I_w * p.m_a * p.l**2 * p.r_k**2 * c2)


def mau_p(p: PhamParameters | RobotParams | str, *, printed: bool = False) -> Any:
    """mau_p: 2 r_w^2 r_k^2 det M(q_y = 0); printed with "2 I_y (m_a + m_k) r_k^2 I_w^2" where
    r_w^2 belongs (errata D14)."""
    p = _params(p)
    c2 = _ops(p).cos(p.alpha) ** 2
    m = p.m_a + p.m_k
    third = p.I_w**2 if printed else p.r_w**2
    return (2 * p.r_w**2 * p.I_k * (p.I_y + p.m_a * p.l**2)
            + 3 * p.I_w * m * p.r_k**4 * c2
            + 2 * p.I_y * m * p.r_k**2 * third
            + 3 * (p.I_k + p.I_y + 2 * p.m_a * p.l * p.r_k) * p.I_w * p.r_k**2 * c2
            + 2 * p.m_a * p.m_k * p.l**2 * p.r_k**2 * p.r_w**2
            + 3 * p.I_w * p.m_a * p.l**2 * p.r_k**2 * c2)


def linear_model_r(p: PhamParameters | RobotParams | str, K_pr: Any, K_ir: Any,
                   b_y: Any = 0.0, b_rx: Any = 0.0, *, printed: bool = False) -> tuple[Any, Any]:
    """A_r (5x5) and B_r (5,) of eq. (45), y-z plane, x_ra = [y_k, theta_x, y_k_dot,
    theta_x_dot, x_5r], input v_y.

    The PI-closed model (44) with u_x = K_pr (v_y - y_k_dot) + K_ir (x_5r - y_k) and Pham's
    friction D(q_x) (b_y on y_k_dot, b_rx on theta_x_dot), linearised at 0.

    ``printed=False`` applies errata D10 (factor 2 in a_r31, a_r35), D11 (r_k for m_k in a_r35),
    D12 (l in a_r42) and D13 (r_w^2 in a_r33); ``printed=True`` is the sidebar as published.
    """
    p = _params(p)
    o = _ops(p, K_pr, K_ir, b_y, b_rx)
    c2 = o.cos(p.alpha) ** 2
    mau = mau_r(p)
    ma, mk, lc, rk, rw, Ik, Iw, Ix = p.m_a, p.m_k, p.l, p.r_k, p.r_w, p.I_k, p.I_w, p.I_x
    two = 1 if printed else 2
    body = ma * lc**2 + ma * rk * lc + Ix
    arm = 2 * ma * lc * rw**2 - 3 * Iw * rk * c2
    ball = Ik + (ma + mk) * rk**2 + ma * lc * rk
    tilt = 2 * Ik * rw**2 + 2 * (ma + mk) * rk**2 * rw**2 + 3 * Iw * rk**2 * c2
    a31 = -two * K_ir * rk**2 * rw * body / mau
    a32 = ma * p.g * lc * rk**2 * arm / mau
    a33 = -rk**2 * (2 * (Ix + ma * lc**2) * (K_pr * rw + b_y * (rw if printed else rw**2))
                    + 3 * Iw * b_y * rk**2 * c2 + 2 * K_pr * ma * lc * rk * rw) / mau
    a34 = -b_rx * rk**2 * arm / mau
    body35 = (ma * lc**2 + ma * mk * lc + Ix) if printed else body
    a35 = two * K_ir * rk**2 * rw * body35 / mau
    a41 = -2 * K_ir * rk * rw * ball / mau
    a42 = ma * p.g * (1 if printed else lc) * tilt / mau
    a43 = -rk * (2 * K_pr * rw * (Ik + ma * rk**2 + mk * rk**2 + ma * lc * rk)
                 - 3 * Iw * b_y * rk**2 * c2 + 2 * b_y * ma * lc * rk * rw**2) / mau
    a44 = -b_rx * tilt / mau
    a45 = 2 * K_ir * rk * rw * ball / mau
    b3 = 2 * K_pr * rk**2 * rw * body / mau
    b4 = 2 * K_pr * rk * rw * ball / mau
    a = o.matrix([
        [0, 0, 1, 0, 0],
        [0, 0, 0, 1, 0],
        [a31, a32, a33, a34, a35],
        [a41, a42, a43, a44, a45],
        [0, 0, 0, 0, 0],
    ])
    return a, o.vector([0, 0, b3, b4, 1])


def linear_model_p(p: PhamParameters | RobotParams | str, K_pp: Any, K_ip: Any,
                   b_x: Any = 0.0, b_ry: Any = 0.0, *, printed: bool = False) -> tuple[Any, Any]:
    """A_p (5x5) and B_p (5,) of eq. (45), x-z plane, x_pa = [x_k, theta_y, x_k_dot,
    theta_y_dot, x_5p], input v_x; u_y = K_pp (v_x - x_k_dot) + K_ip (x_5p - x_k).

    ``printed=False`` applies errata D10 (factor 2 in a_p31, a_p35, b_p3) and D14 (mau_p);
    ``printed=True`` is the sidebar as published.
    """
    p = _params(p)
    o = _ops(p, K_pp, K_ip, b_x, b_ry)
    c2 = o.cos(p.alpha) ** 2
    mau = mau_p(p, printed=printed)
    ma, mk, lc, rk, rw, Ik, Iw, Iy = p.m_a, p.m_k, p.l, p.r_k, p.r_w, p.I_k, p.I_w, p.I_y
    two = 1 if printed else 2
    body = ma * lc**2 + ma * rk * lc + Iy
    arm = 2 * ma * lc * rw**2 - 3 * Iw * rk * c2
    ball = Ik + (ma + mk) * rk**2 + ma * lc * rk
    tilt = 2 * Ik * rw**2 + 2 * (ma + mk) * rk**2 * rw**2 + 3 * Iw * rk**2 * c2
    a31 = two * K_ip * rk**2 * rw * body / mau
    a32 = -ma * p.g * lc * rk**2 * arm / mau
    a33 = 2 * rk**2 * (Iy * K_pp * rw - Iy * b_x * rw**2 - 1.5 * Iw * b_x * rk**2 * c2
                       + ma * lc**2 * rw * (K_pp - b_x * rw) + K_pp * ma * lc * rk * rw) / mau
    a34 = b_ry * rk**2 * arm / mau
    a35 = -two * K_ip * rk**2 * rw * body / mau
    a41 = -2 * K_ip * rk * rw * ball / mau
    a42 = ma * p.g * lc * tilt / mau
    a43 = -rk * (2 * K_pp * rw * (Ik + ma * rk**2 + mk * rk**2 + ma * lc * rk)
                 + 3 * Iw * b_x * rk**2 * c2 - 2 * b_x * ma * lc * rk * rw**2) / mau
    a44 = -b_ry * tilt / mau
    a45 = 2 * K_ip * rk * rw * ball / mau
    b3 = -two * K_pp * rk**2 * rw * body / mau
    b4 = 2 * K_pp * rk * rw * ball / mau
    a = o.matrix([
        [0, 0, 1, 0, 0],
        [0, 0, 0, 1, 0],
        [a31, a32, a33, a34, a35],
        [a41, a42, a43, a44, a45],
        [0, 0, 0, 0, 0],
    ])
    return a, o.vector([0, 0, b3, b4, 1])


# ------------------------------------------------------------------------------------------
# Eq. (13): yaw
# ------------------------------------------------------------------------------------------


def yaw_acceleration(p: PhamParameters | RobotParams | str, tau_z: Any, *,
                     printed: bool = False) -> Any:
    """theta_z_ddot of eq. (13) for the virtual yaw torque tau_z.

    Corrected (errata D18; free ball spin, wheels spinning at (r_k sin(alpha)/r_w) times the
    ball's spin relative to the body; sign for T_z = +(r_k/r_w) tau_z on the ball, D20):

        theta_z_ddot = -I_k r_k r_w tau_z / (r_w^2 I_k I_z + 3 I_w r_k^2 sin^2(alpha) (I_k + I_z)).

    ``printed=True`` reads the garbled print literally:
    I_k / (I_k I_z + 3 (I_k + I_z) I_w) * (r_k / r_w^2) * (r_k / r_w^2) * tau_z.
    """
    p = _params(p)
    o = _ops(p, tau_z)
    if printed:
        return (p.I_k / (p.I_k * p.I_z + 3 * (p.I_k + p.I_z) * p.I_w)
                * (p.r_k / p.r_w**2) ** 2 * tau_z)
    s2 = o.sin(p.alpha) ** 2
    return (-p.I_k * p.r_k * p.r_w * tau_z
            / (p.r_w**2 * p.I_k * p.I_z + 3 * p.I_w * p.r_k**2 * s2 * (p.I_k + p.I_z)))


__all__ = [
    "PRINTED_VALUES", "PhamParameters", "coriolis_matrix_xz", "coriolis_matrix_yz",
    "computed_coefficients", "f_p3", "f_p4", "f_r3", "f_r4", "friction_vector_xz",
    "friction_vector_yz", "g_p3", "g_p4", "g_r3", "g_r4", "gravity_vector_xz",
    "gravity_vector_yz", "input_vector_xz", "input_vector_yz", "kinetic_energy_yz",
    "linear_model_p", "linear_model_r", "mass_matrix_xz", "mass_matrix_yz", "mau_p", "mau_r",
    "pi_gains", "potential_energy_yz", "printed_coefficients", "yaw_acceleration",
]

