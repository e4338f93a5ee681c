"""Zhou & Hong's decoupled linear x, y, z subsystems in closed form, as printed and corrected.

Zhou Aiguo, Hong Jia, "Modeling and Control Design for a Ballbot", Mechatronics 2012, section 3:
the 5-DOF model q = [phi_x, phi_y, phi_z, theta_x, theta_y] linearised at upright, with state
[q, q_dot] (rows a_{k,j}, b_{k,j} numbered 1..10), splits into

    x: x_x = [phi_x, theta_x, phi_x_dot, theta_x_dot],  A_x rows a_{6,1}, a_{9,1},
       B_x = [0, 0, b_{6,3}, b_{9,3}] (u_3 + u_2 - 2 u_1);
    y: x_y = [phi_y, theta_y, phi_y_dot, theta_y_dot],  A_y rows a_{7,2}, a_{10,2},
       B_y = [0, 0, b_{7,3}, b_{10,3}] (u_3 - u_2)      (printed "... b_{7,3}, 1": errata B10);
    z: x_z = [phi_z, phi_z_dot],  B_z = [0, b_{8,1}] (u_1 + u_2 + u_3)   (printed "b_0 z").

Coordinates. phi = [phi_x, phi_y, phi_z] are the body's angles, R_2 = Rx(phi_x) Ry(phi_y)
Rz(phi_z) (equal to the package's phi, theta, psi to first order); theta = [theta_x, theta_y] are
the *ball's rotation angles*, R_1 = Rx(theta_x) Ry(theta_y), not positions. The ball centre moves
with v_O = [r cos(theta_x) theta_y_dot, -r theta_x_dot, 0], so to first order

    x = r theta_y,   y = -r theta_x,   phi = phi_x,   theta = phi_y,   psi = phi_z.

Hence, against a package linear model (states x, y, phi, theta, psi and rates):

* a_{6,1} = d phi_ddot / d phi,        a_{9,1} = -(1/r) d y_ddot / d phi,
* a_{7,2} = d theta_ddot / d theta,    a_{10,2} = (1/r) d x_ddot / d theta,
* b_{6,j} = d phi_ddot / d u_j,        b_{9,j} = -(1/r) d y_ddot / d u_j,
* b_{7,j} = d theta_ddot / d u_j,      b_{10,j} = (1/r) d x_ddot / d u_j,
* b_{8,j} = d psi_ddot / d u_j.

Zhou's wheel torques have the package's sign and numbering (wheel i at azimuth 0, 120, 240 deg:
B(0) of eq. 10 equals the package's input matrix, errata B6).

The printed coefficients belong to a model whose body kinetic energy is 1/2 m_B |v_O|^2 instead of
1/2 m_B |v_O + omega_B x r_OB|^2 (errata B8); the corrected closed forms restore m_B l^2 in M_pp
and m_B r l in M_pt. Zhou's model also has a wheel mass m_R, each wheel centre at r + r_R from the
ball centre, on top of m_B, whose Table 1 value already includes the wheels; the package lumps
the wheels into the body (m_R = 0 here) and keeps only their spin relative to the body (inertia
I_R), so the corrected forms with m_R = 0 must equal the package's linearisation exactly, and
those with Table 1's m_R = 0.5 kg differ by a modelling choice. :func:`coefficient_table` compares
all three with a package linear model.

Zhou's closed forms assume a solid ball (I_b = 2/5 m_b r^2: the 7/5 m_b), three wheels at
azimuths 0, 120, 240 deg and 45 deg zenith angle (the factors 1/sqrt(2) and 3/4); the functions
here refuse robots that differ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from ballbot.params import OmniwheelDrive, RobotParams

if TYPE_CHECKING:
    from ballbot.core.linear import LinearModel

SQ2 = math.sqrt(2.0)
SQ3 = math.sqrt(3.0)
SQ6 = math.sqrt(6.0)


@dataclass(frozen=True)
class ZhouParameters:
    """Zhou & Hong's Table 1 symbols, SI units.

    Attributes
    ----------
    r : float
        Ball radius [m].
    r_R : float
        Omniwheel radius [m].
    m_R : float
        Mass of one omniwheel [kg].
    m_b : float
        Ball mass [kg].
    m_B : float
        Body mass [kg] (Table 1: including the omniwheels).
    I_xx, I_yy, I_zz : float
        Body inertias [kg m^2] (about the body's centre of mass in the corrected model).
    I_R : float
        Omniwheel inertia about its axle [kg m^2].
    l : float
        Ball centre to the body's centre of mass [m].
    g : float
        Gravitational acceleration [m/s^2].
    """

    r: float
    r_R: float
    m_R: float
    m_b: float
    m_B: float
    I_xx: float
    I_yy: float
    I_zz: float
    I_R: float
    l: float  # noqa: E741 - Zhou's symbol
    g: float

    @property
    def k(self) -> float:
        """r / (sqrt(2) r_R): wheel speed per unit relative rotation rate (Zhou eq. 8, 10)."""
        return self.r / (SQ2 * self.r_R)


def zhou_parameters(robot: RobotParams) -> ZhouParameters:
    """Zhou's symbols from a robot's parameters.

    Raises
    ------
    ValueError
        If the drive is not three omniwheels at 0, 120, 240 deg with a 45 deg zenith angle, or
        the ball is not a solid sphere (I = 2/5 m r^2), which the closed forms assume.
    """
    d = robot.drive
    if not isinstance(d, OmniwheelDrive) or d.n_actuators != 3:
        raise ValueError("Zhou's closed forms need three omniwheels")
    az = np.degrees(np.asarray(d.azimuths)) % 360.0
    if not np.allclose(az, [0.0, 120.0, 240.0], atol=1e-9) or \
            abs(d.zenith_angle - math.pi / 4) > 1e-12:
        raise ValueError("Zhou's closed forms need wheels at azimuths 0, 120, 240 deg and a "
                         "45 deg zenith angle")
    ball = robot.ball
    if abs(ball.inertia - 0.4 * ball.mass * ball.radius**2) > 1e-9 * ball.inertia:
        raise ValueError("Zhou's closed forms assume a solid ball, inertia 2/5 m r^2")
    ix, iy, iz = robot.body.inertia
    return ZhouParameters(
        r=ball.radius, r_R=d.wheel_radius, m_R=d.wheel_mass, m_b=ball.mass, m_B=robot.body.mass,
        I_xx=ix, I_yy=iy, I_zz=iz, I_R=d.wheel_inertia, l=robot.body.com_height,
        g=robot.gravity,
    )


# --------------------------------------------------------------------------------------------
# The closed forms


def printed_coefficients(p: ZhouParameters) -> dict[str, float]:
    """The coefficients exactly as printed in section 3 (with errata B10's b_{10,3}, b_{8,1}).

    Returns
    -------
    dict of str to float
        ``a_6_1``, ``a_9_1``, ``a_7_2``, ``a_10_2``, ``b_6_1`` .. ``b_10_3``, ``b_8_1`` ..
        ``b_8_3`` [SI: 1/s^2 per rad, 1/(kg m^2 s^0) per N m] and ``vartheta_xx``,
        ``vartheta_yy`` (the printed denominators).
    """
    r, rr, mr, mb, mbb, ir, ell, g = p.r, p.r_R, p.m_R, p.m_b, p.m_B, p.I_R, p.l, p.g

    def vartheta(inertia: float) -> float:
        return (
            4 * (7 * mb + 5 * mbb) * (9 * mr * rr**2 * (r + rr) ** 2 + 3 * r**2 * ir
                                      + 4 * rr**2 * inertia)
            + 15 * (12 * mr**2 * rr**2 * (r + rr) ** 2
                    + mr * (3 * (7 + 4 * SQ2) * r**2 * ir + 6 * (3 + 2 * SQ2) * r * rr * ir
                            + rr**2 * (9 * ir + 16 * inertia))
                    + 4 * ir * inertia)
        )

    out: dict[str, float] = {}
    for plane, inertia in (("x", p.I_xx), ("y", p.I_yy)):
        v = vartheta(inertia)
        a_p = 4 * g * ell * mbb * (28 * mb * rr**2 + 20 * mbb * rr**2 + 60 * mr * rr**2
                                 + 15 * ir) / v
        a_t = -60 * g * ell * mbb * (2 * SQ2 * mr * rr**2 * (1 + rr / r) - ir) / v
        bracket_p = 7 * SQ2 * mb * r + 5 * SQ2 * mbb * r + 15 * mr * (SQ2 * r + r + rr)
        bracket_t = 3 * mr * (r + rr) * ((3 + 2 * SQ2) * r + 3 * rr) + 4 * inertia
        if plane == "x":
            out["vartheta_xx"] = v
            out["a_6_1"], out["a_9_1"] = a_p, a_t
            b62 = -4 * rr * bracket_p / v
            out["b_6_1"], out["b_6_2"], out["b_6_3"] = -2 * b62, b62, b62
            b92 = 5 * SQ2 * rr * bracket_t / r / v
            out["b_9_1"], out["b_9_2"], out["b_9_3"] = -2 * b92, b92, b92
        else:
            out["vartheta_yy"] = v
            out["a_7_2"], out["a_10_2"] = a_p, a_t
            b72 = 4 * SQ3 * rr * bracket_p / v
            out["b_7_1"], out["b_7_2"], out["b_7_3"] = 0.0, b72, -b72
            b103 = 5 * SQ6 * (rr / r) * bracket_t / v
            out["b_10_1"], out["b_10_2"], out["b_10_3"] = 0.0, -b103, b103
    b8 = -SQ2 * r * rr / (3 * mr * rr**2 * (r + rr) ** 2 + 3 * r**2 * ir + 2 * rr**2 * p.I_zz)
    out["b_8_1"] = out["b_8_2"] = out["b_8_3"] = b8
    return out


def mass_terms(p: ZhouParameters, *, com_offset: bool = True) -> dict[str, float]:
    """M_tt, M_pp (x and y planes), M_pt, M_zz and the determinants D (errata B8).

    Parameters
    ----------
    p : ZhouParameters
    com_offset : bool
        True: the corrected model (body kinetic energy with the centre-of-mass offset, adding
        m_B l^2 to M_pp and m_B r l to M_pt). False: the published model.

    Returns
    -------
    dict of str to float
        ``M_tt`` [kg m^2] (ball-angle entry), ``M_pp_x``, ``M_pp_y`` (body-angle entries),
        ``M_pt`` (coupling), ``M_zz`` (yaw), ``D_x``, ``D_y`` [kg^2 m^4].
    """
    r, rr, mr, ir = p.r, p.r_R, p.m_R, p.I_R
    spin = 0.75 * ir * r**2 / rr**2
    c = 1.0 if com_offset else 0.0
    m_tt = r**2 * (1.4 * p.m_b + p.m_B + 3 * mr) + spin
    m_pt = c * p.m_B * r * p.l + 3 / SQ2 * mr * r * (r + rr) - spin
    out = {"M_tt": m_tt, "M_pt": m_pt}
    for plane, inertia in (("x", p.I_xx), ("y", p.I_yy)):
        m_pp = inertia + c * p.m_B * p.l**2 + 2.25 * mr * (r + rr) ** 2 + spin
        out[f"M_pp_{plane}"] = m_pp
        out[f"D_{plane}"] = m_tt * m_pp - m_pt**2
    out["M_zz"] = p.I_zz + 1.5 * mr * (r + rr) ** 2 + 1.5 * ir * r**2 / rr**2
    return out


def corrected_coefficients(p: ZhouParameters, *, com_offset: bool = True) -> dict[str, float]:
    """The closed forms of errata B8 (same keys as :func:`printed_coefficients`, less the
    vartheta entries, plus :func:`mass_terms`).

    With ``com_offset=False`` they reproduce the printed coefficients (errata B9: the printed
    ones are these with the two m_B terms deleted).
    """
    m = mass_terms(p, com_offset=com_offset)
    k, mgl = p.k, p.m_B * p.g * p.l
    out = dict(m)
    for plane in ("x", "y"):
        d, m_pp = m[f"D_{plane}"], m[f"M_pp_{plane}"]
        a_p = mgl * m["M_tt"] / d
        a_t = -mgl * m["M_pt"] / d
        b_p = k * (m["M_tt"] + m["M_pt"]) / d          # phi_ddot per unit generalised force
        b_t = -k * (m_pp + m["M_pt"]) / d              # theta_ddot likewise
        if plane == "x":
            out["a_6_1"], out["a_9_1"] = a_p, a_t
            out["b_6_1"], out["b_6_2"], out["b_6_3"] = b_p, -b_p / 2, -b_p / 2
            out["b_9_1"], out["b_9_2"], out["b_9_3"] = b_t, -b_t / 2, -b_t / 2
        else:
            out["a_7_2"], out["a_10_2"] = a_p, a_t
            h = SQ3 / 2
            out["b_7_1"], out["b_7_2"], out["b_7_3"] = 0.0, h * b_p, -h * b_p
            out["b_10_1"], out["b_10_2"], out["b_10_3"] = 0.0, h * b_t, -h * b_t
    b8 = -k / m["M_zz"]
    out["b_8_1"] = out["b_8_2"] = out["b_8_3"] = b8
    return out


def subsystems(coefficients: dict[str, float]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Zhou's A_x, B_x, A_y, B_y, A_z, B_z from a coefficient dictionary.

    B is given per motor torque (3 columns), i.e. B_x = [0, 0, b_6, b_9] with b_6 = [b_{6,1},
    b_{6,2}, b_{6,3}], which equals the printed B_x (u_3 + u_2 - 2 u_1) form.

    Returns
    -------
    dict of str to (A, B)
        ``"x"``, ``"y"``: A (4, 4), B (4, 3) on [phi, theta_ball, rates]; ``"z"``: A (2, 2),
        B (2, 3) on [phi_z, phi_z_dot].
    """
    c = coefficients
    out = {}
    for plane, (ap, at, bp, bt) in {"x": ("a_6_1", "a_9_1", "b_6", "b_9"),
                                    "y": ("a_7_2", "a_10_2", "b_7", "b_10")}.items():
        a = np.zeros((4, 4))
        a[0, 2] = a[1, 3] = 1.0
        a[2, 0], a[3, 0] = c[ap], c[at]
        b = np.zeros((4, 3))
        b[2] = [c[f"{bp}_{j}"] for j in (1, 2, 3)]
        b[3] = [c[f"{bt}_{j}"] for j in (1, 2, 3)]
        out[plane] = (a, b)
    az = np.array([[0.0, 1.0], [0.0, 0.0]])
    bz = np.zeros((2, 3))
    bz[1] = [c[f"b_8_{j}"] for j in (1, 2, 3)]
    out["z"] = (az, bz)
    return out


# --------------------------------------------------------------------------------------------
# Against the package's linearisation


def ours_from_linear_model(
    robot: RobotParams, linear: LinearModel, mass_matrix: np.ndarray | None = None
) -> dict[str, float]:
    """Zhou's coefficients read from a package linear model (see the module docstring).

    Parameters
    ----------
    robot : RobotParams
    linear : LinearModel
        Of a plant with the states of :mod:`ballbot.models.states` and three motor torques,
        linearised at upright.
    mass_matrix : ndarray, shape (5, 5), optional
        The plant's mass matrix at upright (``Ballbot3D.mass_matrix``). Without it the M entries
        are recovered from A and B: z_ddot = M^-1 (G z + B_g u) with G = diag(m_B g l, 0) and
        B_g's first column k [1, -1] (Zhou's B(0), which the package's drive reproduces) give
        M^-1 e_1 = A[:, 0] / (m_B g l) and M^-1 e_2 = M^-1 e_1 - B[:, 0] / k.

    Returns
    -------
    dict of str to float
    """
    p = zhou_parameters(robot)
    r = p.r
    i = {n: linear.state_index(n) for n in ("x", "y", "phi", "theta", "psi", "x_dot",
                                              "y_dot", "phi_dot", "theta_dot", "psi_dot")}
    a, b = linear.A, linear.B
    out = {
        "a_6_1": a[i["phi_dot"], i["phi"]],
        "a_9_1": -a[i["y_dot"], i["phi"]] / r,
        "a_7_2": a[i["theta_dot"], i["theta"]],
        "a_10_2": a[i["x_dot"], i["theta"]] / r,
    }
    for j in range(3):
        out[f"b_6_{j + 1}"] = b[i["phi_dot"], j]
        out[f"b_9_{j + 1}"] = -b[i["y_dot"], j] / r
        out[f"b_7_{j + 1}"] = b[i["theta_dot"], j]
        out[f"b_10_{j + 1}"] = b[i["x_dot"], j] / r
        out[f"b_8_{j + 1}"] = b[i["psi_dot"], j]
    if mass_matrix is not None:
        mm = np.asarray(mass_matrix, dtype=float)
        out["M_tt"] = r**2 * mm[1, 1]              # theta_x = -y / r
        out["M_pt"] = -r * mm[1, 2]
        out["M_pp_x"] = mm[2, 2]
        out["M_tt_y"] = r**2 * mm[0, 0]            # theta_y = x / r
        out["M_pt_y"] = r * mm[0, 3]
        out["M_pp_y"] = mm[3, 3]
        out["M_zz"] = mm[4, 4]
    else:
        mgl = p.m_B * p.g * p.l
        for plane, (ap, at, bp, bt) in {"x": ("a_6_1", "a_9_1", "b_6_1", "b_9_1"),
                                        "y": ("a_7_2", "a_10_2", "b_7_2", "b_10_2")}.items():
            # the y plane's first wheel does not act on it; wheel 2's column is k sqrt(3)/2 [1, -1]
            scale = p.k if plane == "x" else p.k * SQ3 / 2
            e1 = np.array([out[ap], out[at]]) / mgl
            e2 = e1 - np.array([out[bp], out[bt]]) / scale
            mm = np.linalg.inv(np.column_stack([e1, e2]))
            sfx = "" if plane == "x" else "_y"
            out[f"M_pp_{plane}"] = mm[0, 0]
            out[f"M_pt{sfx}"] = 0.5 * (mm[0, 1] + mm[1, 0])
            out[f"M_tt{sfx}"] = mm[1, 1]
        out["M_zz"] = -p.k / out["b_8_1"]
    for plane in ("x", "y"):
        sfx = "" if plane == "x" else "_y"
        out[f"D_{plane}"] = out[f"M_tt{sfx}"] * out[f"M_pp_{plane}"] - out[f"M_pt{sfx}"] ** 2
    return {k: float(v) for k, v in out.items()}


@dataclass(frozen=True)
class CoefficientRow:
    """One row of :func:`coefficient_table`.

    Attributes
    ----------
    name : str
        Zhou's symbol (``a_9_1`` is a_{9,1}).
    unit : str
    printed : float
        As printed (Table 1's m_R); NaN where the paper prints no value.
    corrected : float
        errata B8 closed form with Table 1's m_R (Zhou's wheel masses on top of m_B).
    corrected_lumped : float
        errata B8 closed form with m_R = 0 (wheels lumped into m_B, as the package does).
    ours : float
        From the package's linear model.
    must_match : bool
        Whether ``corrected_lumped`` must equal ``ours`` (same model up to first order).
    verdicts : str
        What the comparison shows.
    """

    name: str
    unit: str
    printed: float
    corrected: float
    corrected_lumped: float
    ours: float
    must_match: bool
    verdicts: str


_UNITS = {"M": "kg m^2", "D": "kg^2 m^4", "a": "1/s^2", "b": "1/(kg m^2)", "B": "1/(kg m^2)"}
_ROWS = (
    "M_tt", "M_pp_x", "M_pt", "D_x", "a_6_1", "a_9_1", "b_6_1", "b_6_2", "b_6_3",
    "b_9_1", "b_9_2", "b_9_3",
    "M_pp_y", "D_y", "a_7_2", "a_10_2", "b_7_2", "b_7_3", "b_10_2", "b_10_3", "B_y_4",
    "M_zz", "b_8_1", "b_8_2", "b_8_3",
)


def coefficient_table(
    robot: RobotParams | str,
    our_linear_model: LinearModel,
    *,
    mass_matrix: np.ndarray | None = None,
    rtol: float = 1e-9,
) -> list[CoefficientRow]:
    """Zhou's coefficients as printed, corrected (errata B8-B10) and ours, with verdicts.

    Parameters
    ----------
    robot : RobotParams or str
        Normally ``"zhou-hong-ballbot"``.
    our_linear_model : LinearModel
        The package's linearisation at upright (``Ballbot3D(robot).linearize()``, or any plant's
        :func:`ballbot.analysis.linearize.linearize`).
    mass_matrix : ndarray, shape (5, 5), optional
        The plant's mass matrix at upright (see :func:`ours_from_linear_model`).
    rtol : float
        Relative tolerance of the "must match" check.

    Returns
    -------
    list of CoefficientRow
        In the order x plane, y plane, yaw.
    """
    from ballbot.robotfile import load_robot

    robot = load_robot(robot)
    p = zhou_parameters(robot)
    printed = printed_coefficients(p)
    printed_model = corrected_coefficients(p, com_offset=False)
    corrected = corrected_coefficients(p)
    lumped = corrected_coefficients(replace(p, m_R=0.0))
    ours = ours_from_linear_model(robot, our_linear_model, mass_matrix)
    rows = []
    for name in _ROWS:
        key = "b_10_3" if name == "B_y_4" else name
        if name == "B_y_4":
            pr = 1.0                               # printed "[0, 0, b_7,3, 1]" (errata B10)
        elif name.startswith(("M_", "D_")):
            pr = printed_model[key]                # not printed: implied by the printed a, b
        else:
            pr = printed[key]
        c, cl, o = corrected[key], lumped[key], ours[key]
        match = abs(cl - o) <= rtol * max(abs(cl), abs(o))
        verdict = _verdict(name, pr, c, cl, o, match, printed, printed_model, p.m_R)
        rows.append(CoefficientRow(name=name, unit=_UNITS[name[0]], printed=pr, corrected=c,
                                   corrected_lumped=cl, ours=o, must_match=True,
                                   verdicts=verdict))
    return rows


def _verdict(name: str, pr: float, c: float, cl: float, o: float, match: bool,
             printed: dict[str, float], printed_model: dict[str, float], m_r: float) -> str:
    parts = [("m_R = 0: = ours (must match)" if match else
              f"m_R = 0: MISMATCH with ours ({abs(cl - o) / abs(o):.1e} relative)")]
    if c != cl:
        parts.append(f"m_R = {m_r:g} kg: {100 * (c - cl) / abs(cl):+.2f} % (modelling choice)")
    if name == "B_y_4":
        parts.append("printed 1 is b_10,3 (B10)")
    elif name.startswith(("M_", "D_")):
        if abs(pr - c) > 1e-12 * abs(c):
            parts.append(f"published model x{c / pr:.3g} (B8)")
        else:
            parts.append("published model equal")
    else:
        if abs(printed[name] - printed_model[name]) > 1e-9 * abs(printed_model[name]):
            parts.append("printed formula inconsistent with the published model")
        if abs(pr - c) <= 1e-12 * abs(c):
            parts.append("printed = corrected (B9)")
        else:
            parts.append(f"printed x{c / pr:.3g} (B8)")
    return "; ".join(parts)


def table_markdown(rows: list[CoefficientRow]) -> str:
    """The table as GitHub markdown (4 significant digits)."""
    lines = ["| coefficient | unit | printed | corrected (m_R Table 1) | corrected (m_R = 0) | "
             "ours | verdicts |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.name} | {r.unit} | {r.printed:.4g} | {r.corrected:.4g} | "
                     f"{r.corrected_lumped:.4g} | {r.ours:.4g} | {r.verdicts} |")
    return "\n".join(lines)
