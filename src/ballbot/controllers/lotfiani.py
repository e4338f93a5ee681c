"""Lotfiani et al.'s computed-torque and sliding-mode controllers with the fuzzy planner.

A. Lotfiani, M. Keshmiri, M. Danesh, "Dynamic Analysis and Control Synthesis of a Spherical
Wheeled Robot (Ballbot)", sections II (eq. 11-13), IV (fuzzy online trajectory planning) and V
(eq. 16-19; errata C5-C7). The derivation, the choices the paper leaves open and the comparison
with its claims are in ``docs/controller-lotfiani.md``.

The law is written once, in the law subset: :mod:`ballbot.controllers.laws.lotfiani` (with the
planner of :mod:`ballbot.controllers.laws.fuzzy`). This module holds its design (gains, nominal
model, eigenvalues), its definition and parameter record (:func:`lotfiani_law`), and the
controller that runs its Python target (:class:`LotfianiController`); the C export and the
compiled loop print the same definition.

The loop (Fig. 4): per horizontal axis, the fuzzy planner (:mod:`ballbot.controllers.fuzzy`)
turns the sphere's angle error and its rate into a desired body angle; the body-angle controller
makes the body follow it by non-collocated partial feedback linearisation of the model's
manipulator form ``M(q) q_ddot + h(q, q_dot) = B(q) tau`` (:class:`~ballbot.models.threed.
Ballbot3D`, evaluated on a nominal copy of the robot).

Coordinates (Lotfiani's q', eq. 11, in the package's conventions; as in
:mod:`ballbot.analysis.normal_form`): ``q' = [phi, theta, psi, s_1, s_2]`` with the body angles
phi, theta (Lotfiani's theta_c, phi_c: unactuated), the yaw psi (passive: the mouse-ball drive
exerts no yaw torque) and the relative coordinates ``s_1 = phi + y / r``, ``s_2 = theta - x / r``
(Lotfiani's theta'_s, phi'_s: actuated). ``q = P q'`` is linear, so ``M' = P^T M P``,
``h' = P^T h``, ``B' = P^T B``.

Partial feedback linearisation (:func:`partial_feedback_linearization`): the three unactuated
rows (phi, theta, psi) are freed of the input by ``N = [I_3, -B'_u B'_a^-1]`` (B'_u vanishes at
upright; tilted, it is second order in the tilt in the body rows and first order in the yaw
row, where the tilted drive's torque has a vertical component; Lotfiani's coordinates and his
constraint eq. 1-2 make it zero); with the body-angle acceleration chosen, ``q_c_ddot = v``,
they give the passive accelerations ``z_ddot = [psi, s_1, s_2]_ddot = -M_z^-1 (M_c v + h_u)``;
the two actuated rows then give the torques

    tau = B_bar^-1 (M_bar v + H_bar),
    M_bar = M'_ac - M'_az M_z^-1 M_c,   H_bar = h'_a - M'_az M_z^-1 h_u,   B_bar = B'_a,

Lotfiani's eq. (17) with the yaw counted among the passive coordinates. With ``v`` from

* CTM, eq. (16) (errata C6): ``v = q_d_ddot + k_v (q_d_dot - q_dot) + k_p (q_d - q)``;
* SMC, eq. (18)-(19) (errata C7): ``q~ = q - q_d``, ``s = q~_dot + lambda q~``,
  ``v = q_d_ddot - lambda q~_dot - eta sat(s / phi_b)``,

the body angles of a plant equal to the nominal model obey ``e_ddot + k_v e_dot + k_p e = 0``
(CTM) or ``s_dot = -eta sat(s / phi_b)`` (SMC) in continuous time. The controller is sampled with
zero-order hold at ``dt``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ballbot.controllers.base import ReferenceSample, controller_torque_limit, reference_vector
from ballbot.controllers.discrete import zoh
from ballbot.controllers.fuzzy import (
    DEFAULT_ERROR_SCALE,
    DEFAULT_OUTPUT_LIMIT,
    DEFAULT_RATE_SCALE,
    OUTPUT_CENTRES,
    RULE_TABLE,
    FuzzyPlanner,
)
from ballbot.controllers.kind import ControllerKind
from ballbot.controllers.law_controller import LawController
from ballbot.controllers.laws import common as _common
from ballbot.controllers.laws import fuzzy as _fuzzy_law
from ballbot.controllers.laws import lotfiani as _law
from ballbot.controllers.lti import MEASUREMENT_PORTS, REFERENCE_PORTS, command_ports
from ballbot.drives import wheel_speed_matrix
from ballbot.errors import BallbotInputError
from ballbot.law.definition import LawDefinition, Port
from ballbot.law.externals import External
from ballbot.law.layout import Field, Layout
from ballbot.models import threed
from ballbot.models.factory import make_plant
from ballbot.models.states import IX, N_X, STATE_NAMES
from ballbot.models.threed import PARAMETER_NAMES
from ballbot.params import DirectDrive, RobotParams
from ballbot.yamlfields import Fields

#: Computed-torque gains of eq. (24) and (28): k_p = 64 I, k_v = 16 I.
PUBLISHED_CTM_GAINS: dict[str, float] = {"k_p": 64.0, "k_v": 16.0}
#: Sliding-mode gains of eq. (28): phi = 0.01, lambda = 22.33 I, eta = 5.67 I.
PUBLISHED_SMC_GAINS: dict[str, float] = {"lambda": 22.33, "eta": 5.67, "boundary_layer": 0.01}
#: Gains of the circle, eq. (31): phi = 0.005, lambda = 25.5, eta = 4, k_p = 72.25, k_v = 17.
CIRCLE_GAINS: dict[str, float] = {"k_p": 72.25, "k_v": 17.0, "lambda": 25.5, "eta": 4.0,
                                  "boundary_layer": 0.005}
#: Default sample period of the CTM [s] (the paper gives none).
DEFAULT_DT = 0.01
#: Default sample period of the SMC [s]: the boundary layer of eq. (28) (phi = 0.01, eta = 5.67)
#: is held by the sampled law only for dt < 2 phi / eta = 3.5 ms, without a sign flip per sample
#: for dt <= phi / eta = 1.76 ms (:attr:`LotfianiSMCDesign.sampled_boundary_layer_factor`).
DEFAULT_SMC_DT = 0.001

#: Tilt/ball states (decoupled from yaw at upright) for the eigenvalue report.
_TILT_STATES = tuple(IX[n] for n in ("x", "y", "phi", "theta", "x_dot", "y_dot", "phi_dot",
                                     "theta_dot"))
_YAW_STATES = (IX["psi"], IX["psi_dot"])

PRIMED_COORDINATES: tuple[str, ...] = ("phi", "theta", "psi", "phi + y/r", "theta - x/r")
"""Names of q' = [phi, theta, psi, s_1, s_2] (Lotfiani's theta_c, phi_c, psi_c, theta'_s,
phi'_s)."""


# --------------------------------------------------------------------------------------------
# Nominal model and partition


def nominal_robot(robot: RobotParams, mass_scale: float = 1.0,
                  friction_scale: float = 1.0) -> RobotParams:
    """The controller's internal model: masses and friction scaled (Lotfiani eq. 20).

    Parameters
    ----------
    robot : RobotParams
        The true robot.
    mass_scale : float
        Factor on the ball and body masses (0.7 in eq. 20), > 0. Inertias are left as they are
        (eq. 20 names only m_c, m_s and c).
    friction_scale : float
        Factor on every friction coefficient (0.7 in eq. 20; the CMU ballbot has only the idler
        coefficient c), >= 0.

    Returns
    -------
    RobotParams
        ``robot`` itself when both factors are 1, else a renamed copy.
    """
    if not (math.isfinite(mass_scale) and mass_scale > 0.0):
        raise BallbotInputError(f"nominal_mass_scale must be finite and > 0, got {mass_scale!r}")
    if not (math.isfinite(friction_scale) and friction_scale >= 0.0):
        raise BallbotInputError(
            f"nominal_friction_scale must be finite and >= 0, got {friction_scale!r}")
    if mass_scale == 1.0 and friction_scale == 1.0:
        return robot
    f = robot.friction
    friction = replace(
        f,
        ball_ground_viscous=friction_scale * f.ball_ground_viscous,
        ball_ground_coulomb=friction_scale * f.ball_ground_coulomb,
        ball_body_viscous=friction_scale * f.ball_body_viscous,
        ball_body_coulomb=friction_scale * f.ball_body_coulomb,
    )
    return robot.with_changes(
        name=f"{robot.name} (nominal: masses x{mass_scale:g}, friction x{friction_scale:g})",
        ball=replace(robot.ball, mass=mass_scale * robot.ball.mass),
        body=replace(robot.body, mass=mass_scale * robot.body.mass),
        friction=friction,
    )


def partition_matrix(ball_radius: float) -> np.ndarray:
    """P with ``q = P q'``, ``q = [x, y, phi, theta, psi]``, ``q' = [phi, theta, psi, s_1, s_2]``.

    ``x = r (theta - s_2)``, ``y = r (s_1 - phi)``: the inverse of ``s_1 = phi + y / r``,
    ``s_2 = theta - x / r``.

    Parameters
    ----------
    ball_radius : float
        r [m].

    Returns
    -------
    ndarray, shape (5, 5)
    """
    r = float(ball_radius)
    return np.array([
        [0.0, r, 0.0, 0.0, -r],
        [-r, 0.0, 0.0, r, 0.0],
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0],
    ])


@dataclass(frozen=True, eq=False)
class PartialLinearization:
    """The terms of eq. (17) at one state: ``tau = B_bar^-1 (M_bar v + H_bar)``.

    Computed by the controller's law (:func:`ballbot.controllers.laws.lotfiani.
    partial_linearization`, see :func:`partial_feedback_linearization`).

    Attributes
    ----------
    M_bar : ndarray, shape (2, 2)
        Maps the body-angle acceleration v [rad/s^2] to the actuated rows' generalised force
        [N m s^2/rad].
    H_bar : ndarray, shape (2,)
        Bias of the actuated rows after eliminating the passive accelerations [N m].
    B_bar : ndarray, shape (2, 2)
        Actuated rows of B' [N m per N m of motor torque].
    G : ndarray, shape (3, 2)
        ``M_z^-1 M_c``: passive accelerations ``[psi, s_1, s_2]_ddot = -G v - g``.
    g : ndarray, shape (3,)
        ``M_z^-1 h_u``.
    input_coupling : float
        ``max |B'_u|`` relative to ``max |B'_a|``: how far the unactuated rows are from
        input-free in these coordinates (0 at upright).
    """

    M_bar: np.ndarray
    H_bar: np.ndarray
    B_bar: np.ndarray
    G: np.ndarray
    g: np.ndarray
    input_coupling: float
    _definition: Any = field(default=None, repr=False)
    _work: Any = field(default=None, repr=False)

    def torque(self, v: np.ndarray) -> np.ndarray:
        """Motor torques [N m] that give the body-angle acceleration ``v`` [rad/s^2].

        The law's own last step (:func:`ballbot.controllers.laws.lotfiani.pfl_torque`).
        """
        v = np.asarray(v, dtype=float)
        work = self._definition.work
        w = work.make(work.as_dict(self._work))
        return np.array(self._definition.function("pfl_torque")(w, float(v[0]), float(v[1])),
                        dtype=float)

    def passive_accelerations(self, v: np.ndarray) -> np.ndarray:
        """[psi_ddot, s_1_ddot, s_2_ddot] under ``v`` [rad/s^2], shape (3,)."""
        return -self.G @ v - self.g


def partial_feedback_linearization(
    plant: Any, x: np.ndarray, P: np.ndarray | None = None
) -> PartialLinearization:
    """Eq. (17) of Lotfiani et al. for the 3D model, at state ``x``, by the controller's law.

    The law's functions :func:`~ballbot.controllers.laws.lotfiani.nominal_model` and
    :func:`~ballbot.controllers.laws.lotfiani.partial_linearization` evaluated on ``plant``'s
    generated model (its structure, parameters and drive) in place of the nominal one: the
    terms the controller computes, for analysis and tests.

    Parameters
    ----------
    plant : Ballbot3D
        The 3D model (ball spin neglected: five coordinates; two actuators).
    x : ndarray, shape (10,)
        State.
    P : ndarray, shape (5, 5), optional
        :func:`partition_matrix` of the plant's ball radius (computed if not given).

    Returns
    -------
    PartialLinearization
    """
    if P is None:
        P = partition_matrix(plant.robot.ball.radius)
    d = lotfiani_definition(plant.options, 1.0)
    params = _law_params(d, model=plant.parameters, wt=plant.wheel_speed_matrix.T, P=P,
                         ball_radius=plant.robot.ball.radius)
    w = d.work.make()
    d.function("nominal_model")(params, w, np.ascontiguousarray(x, dtype=float).reshape(N_X))
    coupling = d.function("partial_linearization")(params, w)
    return PartialLinearization(
        M_bar=w.mbar.copy(), H_bar=w.hbar.copy(), B_bar=w.bp[3:].copy(), G=w.gg[:, :2].copy(),
        g=w.gg[:, 2].copy(), input_coupling=float(coupling), _definition=d, _work=w)


# --------------------------------------------------------------------------------------------
# The law's definition

N_MOTORS = 2
"""Torques of the law (an inverse mouse-ball drive's two actuators)."""

BODY_REFERENCE_PORTS = (
    Port("phi_d", "rad", "prescribed body roll"),
    Port("theta_d", "rad", "prescribed body pitch"),
    Port("phi_d_dot", "rad/s", "its rate"),
    Port("theta_d_dot", "rad/s", "its rate"),
    Port("phi_d_ddot", "rad/s^2", "its acceleration"),
    Port("theta_d_ddot", "rad/s^2", "its acceleration"),
)
"""The reference entries after the package's six with a prescribed body trajectory."""


@functools.lru_cache(maxsize=32)
def lotfiani_definition(nominal_options: Any, dt: float,
                        body_reference: bool = False) -> LawDefinition:
    """The law's definition for a nominal model structure (:mod:`~ballbot.controllers.laws.
    lotfiani`).

    Parameters
    ----------
    nominal_options : ModelOptions
        Structure of the internal model (friction on or off; ball spin neglected): the
        generated functions of its numeric module stand for the law's ``nom_*``.
    dt : float
        Sample period [s].
    body_reference : bool
        True: the reference carries a prescribed body trajectory (:data:`BODY_REFERENCE_PORTS`)
        that the law follows instead of the planner's.
    """
    if nominal_options.n_q != 5:
        raise ValueError(f"Lotfiani's law needs the 3D model without ball spin (5 "
                         f"coordinates), not {nominal_options}")
    n_p = len(PARAMETER_NAMES)
    n_peaks = len(OUTPUT_CENTRES)
    params = Layout("LotfianiParams", "params", [
        Field("law", (), "1", "0: computed torque, eq. (16); 1: sliding mode, eq. (18)-(19)",
              dtype="int"),
        Field("k_p", (), "1/s^2", "CTM proportional gain (nan for SMC)"),
        Field("k_v", (), "1/s", "CTM derivative gain (nan for SMC)"),
        Field("lam", (), "1/s", "SMC sliding-surface slope lambda (nan for CTM)"),
        Field("eta", (), "rad/s^2", "SMC switching gain (nan for CTM)"),
        Field("boundary_layer", (), "rad/s", "SMC boundary-layer thickness phi (nan for CTM)"),
        Field("error_scale", (), "rad", "planner: sphere-angle error where its input saturates"),
        Field("rate_scale", (), "rad/s", "planner: sphere-rate error where its input saturates"),
        Field("output_peaks", (n_peaks,), "rad", "planner: peaks of the output sets NVB..PVB"),
        Field("rules", (RULE_TABLE.size,), "1", "planner: rule table, row-major: entry 5 i + j "
              "is the output set of error set i and rate set j (NB..PB)", dtype="int"),
        Field("ball_radius", (), "m", "nominal ball radius r"),
        Field("P", (5, 5), "m or 1", "partition q = P q', q = [x, y, phi, theta, psi], "
              "q' = [phi, theta, psi, phi + y/r, theta - x/r]"),
        Field("Wt", (3, N_MOTORS), "N m per N m",
              "W^T: drive torque on the ball (body axes) per motor torque"),
        Field("model", (n_p,), "SI", "the nominal robot's parameters (ballbot.models.threed."
              "PARAMETER_NAMES)"),
        Field("torque_limit", (), "N m", "largest |motor torque| (inf: none)"),
    ])
    state = Layout("LotfianiState", "state", [])
    work = Layout("LotfianiWork", "work", [
        Field("t_zero", (3,), "N m", "no drive torque (h = -F(x, 0))"),
        Field("m", (5, 5), "SI", "nominal M(q)"),
        Field("h", (5,), "SI", "nominal h(q, q_dot)"),
        Field("b", (5, N_MOTORS), "SI", "nominal B(q) = A^T W^T"),
        Field("pm", (5, 5), "SI", "P^T M"),
        Field("mp", (5, 5), "SI", "M' = P^T M P"),
        Field("hp", (5,), "SI", "h' = P^T h"),
        Field("bp", (5, N_MOTORS), "SI", "B' = P^T B"),
        Field("xu", (N_MOTORS, 3), "1", "(B'_u B'_a^-1)^T"),
        Field("gg", (3, 3), "SI", "[G, g] = M_z^-1 [M_c, h_u]"),
        Field("mbar", (N_MOTORS, N_MOTORS), "N m s^2/rad", "M_bar of eq. (17)"),
        Field("hbar", (N_MOTORS,), "N m", "H_bar of eq. (17)"),
        Field("sa", (3, 3), "SI", "matrix of a small solve"),
        Field("sb", (3, 3), "SI", "right-hand sides of a small solve"),
        Field("mu_e", (5,), "1", "planner: memberships of the error"),
        Field("mu_r", (5,), "1", "planner: memberships of the rate"),
    ])
    signals = Layout("LotfianiSignals", "signals", [
        Field("q_des", (2,), "rad", "body-angle set point", names=("phi_des", "theta_des")),
        Field("acc_cmd", (2,), "rad/s^2", "commanded body-angle acceleration v",
              names=("acc_phi_cmd", "acc_theta_cmd")),
        Field("s", (2,), "rad/s", "sliding variables (nan for CTM)", names=("s_phi", "s_theta")),
        Field("e_s", (2,), "rad", "planner inputs: sphere-angle errors (nan with a prescribed "
              "body trajectory)", names=("e_theta_s", "e_phi_s")),
        Field("e_s_dot", (2,), "rad/s", "their rates", names=("e_theta_s_dot", "e_phi_s_dot")),
        Field("input_coupling", (1,), "1", "max |B'_u| / max |B'_a|"),
        Field("saturated", (1,), "1", "1 if a torque was clipped"),
        Field("demand", (N_MOTORS,), "N m", "torques before clipping",
              names=("tau_demand_1", "tau_demand_2")),
    ])
    module = threed.numeric_module(nominal_options)
    reference = REFERENCE_PORTS + (BODY_REFERENCE_PORTS if body_reference else ())
    return LawDefinition(
        name="lotfiani", modules=(_law, _fuzzy_law, _common), params=params, state=state,
        work=work, signals=signals, measurement=MEASUREMENT_PORTS, reference=reference,
        command=command_ports(N_MOTORS), dt=float(dt),
        doc="Lotfiani et al.: fuzzy planner, computed-torque or sliding-mode body-angle law, "
            "partial feedback linearisation (eq. 17) on the nominal model, torque clip",
        externals=(External("nom_mass_matrix", module, "mass_matrix"),
                   External("nom_forcing", module, "forcing"),
                   External("nom_drive_jacobian", module, "drive_jacobian")),
    )


def _law_params(d: LawDefinition, *, model: np.ndarray, wt: np.ndarray, P: np.ndarray,
                ball_radius: float, design: Any = None, torque_limit: float = math.inf) -> Any:
    """The parameter record; without a design the gains are nan (a piece of the law only)."""
    nan = math.nan
    smc = getattr(design, "law", "") == "smc"
    planner = design.planner if design is not None else FuzzyPlanner()
    return d.params.make(
        law=int(smc),
        k_p=nan if smc or design is None else design.k_p,
        k_v=nan if smc or design is None else design.k_v,
        lam=design.lambda_ if smc else nan, eta=design.eta if smc else nan,
        boundary_layer=design.boundary_layer if smc else nan,
        error_scale=planner.error_scale, rate_scale=planner.rate_scale,
        output_peaks=planner.output_peaks, rules=RULE_TABLE.ravel(), ball_radius=ball_radius,
        P=P, Wt=wt, model=model, torque_limit=torque_limit,
    )


def lotfiani_law(design: LotfianiDesign, torque_limit: float = math.inf, *,
                 body_reference: bool = False) -> tuple[LawDefinition, Any]:
    """The definition and parameter record of a design (every target is printed from these).

    Parameters
    ----------
    design : LotfianiCTMDesign or LotfianiSMCDesign
    torque_limit : float
        Largest |motor torque| [N m] (``inf``: none).
    body_reference : bool
        See :func:`lotfiani_definition`.

    Returns
    -------
    definition : LawDefinition
    params : named tuple
    """
    nominal = design.nominal
    plant = make_plant(nominal, "3d")
    wt = wheel_speed_matrix(nominal.drive, nominal.ball.radius).T
    if wt.shape != (3, N_MOTORS):
        raise BallbotInputError(f"lotfiani-{design.law} needs two actuators, the nominal robot "
                                f"has {wt.shape[1]}")
    d = lotfiani_definition(plant.options, float(design.dt), bool(body_reference))
    params = _law_params(d, model=plant.parameters, wt=wt,
                         P=partition_matrix(nominal.ball.radius),
                         ball_radius=nominal.ball.radius, design=design,
                         torque_limit=float(torque_limit))
    return d, params


# --------------------------------------------------------------------------------------------
# Designs


def _frozen(a: Any) -> np.ndarray:
    out = np.array(a, dtype=complex if np.iscomplexobj(a) else float)
    out.setflags(write=False)
    return out


def _complex_list(values: np.ndarray) -> list[list[float]]:
    return [[float(np.real(z)), float(np.imag(z))] for z in values]


@dataclass(frozen=True, eq=False)
class _LotfianiDesign:
    """Fields shared by the two designs.

    Attributes
    ----------
    robot_name : str
        The robot the design is for (the plant).
    nominal : RobotParams
        The controller's internal model (:func:`nominal_robot`).
    nominal_mass_scale, nominal_friction_scale : float
        Factors of eq. (20) that made ``nominal``.
    planner : FuzzyPlanner
        The online trajectory planner (the same for both axes).
    dt : float
        Sample period [s].
    eig_continuous : ndarray, shape (8,)
        Eigenvalues of the tilt and ball states [x, y, phi, theta and rates] of the plant
        linearised at upright with the controller's law linearised there (continuous, as
        designed) [1/s]. The yaw decouples at upright (:attr:`eig_yaw`).
    eig_sampled : ndarray, shape (8,)
        The same loop sampled: plant under zero-order hold at ``dt``, controller at ``dt``.
    eig_yaw : ndarray, shape (2,)
        Eigenvalues of [psi, psi_dot], uncontrolled (0 and the friction pole) [1/s].
    """

    robot_name: str
    nominal: RobotParams
    nominal_mass_scale: float
    nominal_friction_scale: float
    planner: FuzzyPlanner
    dt: float
    eig_continuous: np.ndarray
    eig_sampled: np.ndarray
    eig_yaw: np.ndarray

    law: str = field(default="?", init=False)

    @property
    def n_motors(self) -> int:
        """Number of motor torques (2)."""
        return 2

    def outer_loop(self) -> dict[str, float]:
        """Small-signal outer (planner) loop on the nominal model at upright.

        With the body held at its command, the ball's sphere angle accelerates as
        ``sphere_ddot = a theta_body`` (from the unactuated body row); the planner's PD gains
        k_e, k_de then give ``omega_o^2 = a k_e``, ``2 zeta_o omega_o = a k_de``.
        """
        a = _tilt_to_sphere_acceleration(self.nominal)
        ke, kde = self.planner.small_signal_gains
        w = math.sqrt(a * ke) if a * ke > 0.0 else math.nan
        return {
            "sphere_acceleration_per_body_angle_per_s2": a,
            "omega_rad_per_s": w,
            "zeta": a * kde / (2.0 * w) if a * ke > 0.0 else math.nan,
        }

    def _common_dict(self) -> dict[str, Any]:
        n = self.nominal
        return {
            "law": self.law,
            "source": "Lotfiani, Keshmiri, Danesh, section V, eq. (16)-(19); fuzzy planner "
                      "section IV",
            "sample_time_s": self.dt,
            "coordinates_q_prime": list(PRIMED_COORDINATES),
            "controlled": ["phi", "theta"],
            "uncontrolled": ["psi"],
            "nominal_model": {
                "mass_scale": self.nominal_mass_scale,
                "friction_scale": self.nominal_friction_scale,
                "ball_mass_kg": n.ball.mass,
                "body_mass_kg": n.body.mass,
                "ball_body_viscous_Nms_per_rad": n.friction.ball_body_viscous,
            },
            "planner": self.planner.to_dict(),
            "outer_loop_small_signal": self.outer_loop(),
            "closed_loop_state_order": [STATE_NAMES[i] for i in _TILT_STATES],
            "eig_continuous": _complex_list(self.eig_continuous),
            "eig_sampled": _complex_list(self.eig_sampled),
            "max_abs_eig_sampled": float(np.max(np.abs(self.eig_sampled))),
            "eig_yaw_uncontrolled": _complex_list(self.eig_yaw),
        }


@dataclass(frozen=True, eq=False)
class LotfianiCTMDesign(_LotfianiDesign):
    """Computed-torque body-angle control, eq. (16)-(17) (errata C6).

    Attributes
    ----------
    k_p : float
        Proportional gain [1/s^2] (k_p I_2).
    k_v : float
        Derivative gain [1/s] (k_v I_2).
    """

    k_p: float = PUBLISHED_CTM_GAINS["k_p"]
    k_v: float = PUBLISHED_CTM_GAINS["k_v"]
    law: str = field(default="ctm", init=False)

    @property
    def body_loop_poles(self) -> np.ndarray:
        """Roots of ``s^2 + k_v s + k_p`` [1/s], shape (2,)."""
        return np.roots([1.0, self.k_v, self.k_p]).astype(complex)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON."""
        out = self._common_dict()
        out.update({
            "k_p_per_s2": self.k_p,
            "k_v_per_s": self.k_v,
            "body_loop_poles": _complex_list(self.body_loop_poles),
            "published_gains": dict(PUBLISHED_CTM_GAINS),
        })
        return out


@dataclass(frozen=True, eq=False)
class LotfianiSMCDesign(_LotfianiDesign):
    """Sliding-mode body-angle control with a boundary layer, eq. (18)-(19) (errata C7).

    Attributes
    ----------
    lambda_ : float
        Slope of the sliding surface s = q~_dot + lambda q~ [1/s].
    eta : float
        Switching gain [rad/s^2]: ``s_dot = -eta sat(s / boundary_layer)`` on the nominal model.
    boundary_layer : float
        Boundary-layer thickness phi [rad/s].
    """

    lambda_: float = PUBLISHED_SMC_GAINS["lambda"]
    eta: float = PUBLISHED_SMC_GAINS["eta"]
    boundary_layer: float = PUBLISHED_SMC_GAINS["boundary_layer"]
    law: str = field(default="smc", init=False)

    @property
    def boundary_layer_gain(self) -> float:
        """``eta / phi`` [1/s]: the pole of s inside the boundary layer."""
        return self.eta / self.boundary_layer

    @property
    def sampled_boundary_layer_factor(self) -> float:
        """``1 - eta dt / phi``: s_{k+1} / s_k inside the layer when sampled at dt.

        Its magnitude must be < 1 for the layer to be reachable in discrete time (dt < 2 phi /
        eta), and it is >= 0 (no sign flip per sample) for dt <= phi / eta.
        """
        return 1.0 - self.eta * self.dt / self.boundary_layer

    def reaching_time_bound(self, s0: float) -> float:
        """Continuous-time bound on the time to reach ``|s| <= phi`` from ``|s(0)| = s0`` [s].

        ``d|s|/dt = -eta`` outside the layer on the nominal model: ``(|s0| - phi) / eta``
        (<= |s0| / eta).
        """
        return max(0.0, (abs(s0) - self.boundary_layer) / self.eta)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON."""
        out = self._common_dict()
        out.update({
            "lambda_per_s": self.lambda_,
            "eta_rad_per_s2": self.eta,
            "boundary_layer_rad_per_s": self.boundary_layer,
            "boundary_layer_pole_per_s": -self.boundary_layer_gain,
            "sampled_boundary_layer_factor": self.sampled_boundary_layer_factor,
            "sample_time_for_monotone_layer_s": self.boundary_layer / self.eta,
            "published_gains": dict(PUBLISHED_SMC_GAINS),
        })
        return out


LotfianiDesign = LotfianiCTMDesign | LotfianiSMCDesign


def _check_robot(robot: RobotParams, what: str) -> None:
    drive = robot.drive
    if isinstance(drive, DirectDrive) or drive.n_actuators != 2:
        raise BallbotInputError(
            f"{what} needs a drive with two actuators (an inverse mouse-ball drive); robot "
            f"'{robot.name}' has a {drive.kind} drive with {drive.n_actuators}")


def _tilt_to_sphere_acceleration(robot: RobotParams) -> float:
    """Sphere-angle acceleration per radian of body pitch held constant, at upright [1/s^2]."""
    plant = make_plant(robot, "3d")
    eps = 1e-6
    x = np.zeros(N_X)
    x[IX["theta"]] = eps
    pfl = partial_feedback_linearization(plant, x)
    s2_dd = pfl.passive_accelerations(np.zeros(2))[2]
    # x = r (theta - s_2): sphere angle phi_s = x / r = theta - s_2, with theta_ddot = 0.
    return float(-s2_dd / eps)


def _design(cls: type, robot: RobotParams, *, dt: float, planner: FuzzyPlanner | None,
            nominal_mass_scale: float, nominal_friction_scale: float,
            **gains: float) -> LotfianiDesign:
    what = f"lotfiani-{cls.law}"
    _check_robot(robot, what)
    if not (math.isfinite(dt) and dt > 0.0):
        raise BallbotInputError(f"dt must be finite and > 0 [s], got {dt!r}")
    for key, value in gains.items():
        if not (math.isfinite(value) and value > 0.0):
            raise BallbotInputError(f"{key} must be finite and > 0, got {value!r}")
    nominal = nominal_robot(robot, nominal_mass_scale, nominal_friction_scale)
    nan2 = _frozen(np.full(2, np.nan))
    design = cls(
        robot_name=robot.name, nominal=nominal, nominal_mass_scale=float(nominal_mass_scale),
        nominal_friction_scale=float(nominal_friction_scale),
        planner=planner if planner is not None else FuzzyPlanner(), dt=float(dt),
        eig_continuous=_frozen(np.full(8, np.nan)), eig_sampled=_frozen(np.full(8, np.nan)),
        eig_yaw=nan2, **gains,
    )
    ec, es, ey = _closed_loop_eigenvalues(design, robot)
    return replace(design, eig_continuous=ec, eig_sampled=es, eig_yaw=ey)


def design_lotfiani_ctm(
    robot: RobotParams, *, k_p: float = PUBLISHED_CTM_GAINS["k_p"],
    k_v: float = PUBLISHED_CTM_GAINS["k_v"], planner: FuzzyPlanner | None = None,
    nominal_mass_scale: float = 1.0, nominal_friction_scale: float = 1.0,
    dt: float = DEFAULT_DT,
) -> LotfianiCTMDesign:
    """The computed-torque controller with the fuzzy planner.

    Parameters
    ----------
    robot : RobotParams
        The robot (two-actuator drive).
    k_p, k_v : float
        Gains of eq. (16) [1/s^2, 1/s]; default eq. (24).
    planner : FuzzyPlanner, optional
        Default :class:`~ballbot.controllers.fuzzy.FuzzyPlanner` ().
    nominal_mass_scale, nominal_friction_scale : float
        Internal model of eq. (20) (1.0: the robot itself).
    dt : float
        Sample period [s] (default :data:`DEFAULT_DT`).

    Returns
    -------
    LotfianiCTMDesign
    """
    return _design(LotfianiCTMDesign, robot, dt=dt, planner=planner,
                   nominal_mass_scale=nominal_mass_scale,
                   nominal_friction_scale=nominal_friction_scale, k_p=float(k_p),
                   k_v=float(k_v))


def design_lotfiani_smc(
    robot: RobotParams, *, lambda_: float = PUBLISHED_SMC_GAINS["lambda"],
    eta: float = PUBLISHED_SMC_GAINS["eta"],
    boundary_layer: float = PUBLISHED_SMC_GAINS["boundary_layer"],
    planner: FuzzyPlanner | None = None, nominal_mass_scale: float = 1.0,
    nominal_friction_scale: float = 1.0, dt: float = DEFAULT_SMC_DT,
) -> LotfianiSMCDesign:
    """The sliding-mode controller with the fuzzy planner.

    Parameters
    ----------
    robot : RobotParams
        The robot (two-actuator drive).
    lambda_, eta, boundary_layer : float
        Gains of eq. (18) [1/s, rad/s^2, rad/s]; default eq. (28).
    planner : FuzzyPlanner, optional
        Default :class:`~ballbot.controllers.fuzzy.FuzzyPlanner` ().
    nominal_mass_scale, nominal_friction_scale : float
        Internal model of eq. (20).
    dt : float
        Sample period [s] (default :data:`DEFAULT_SMC_DT`).

    Returns
    -------
    LotfianiSMCDesign
    """
    return _design(LotfianiSMCDesign, robot, dt=dt, planner=planner,
                   nominal_mass_scale=nominal_mass_scale,
                   nominal_friction_scale=nominal_friction_scale, lambda_=float(lambda_),
                   eta=float(eta), boundary_layer=float(boundary_layer))


def _closed_loop_eigenvalues(
    design: LotfianiDesign, robot: RobotParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigenvalues of the loop linearised at upright (see :class:`_LotfianiDesign`)."""
    lin = make_plant(robot, "3d").linearize()
    ctrl = LotfianiController(design)
    ref = ReferenceSample()
    eps = 1e-7
    K = np.zeros((2, N_X))
    for j in range(N_X):
        dx = np.zeros(N_X)
        dx[j] = eps
        K[:, j] = (ctrl.step(0.0, dx, ref) - ctrl.step(0.0, -dx, ref)) / (2.0 * eps)
    A_cl = lin.A + lin.B @ K
    Ad, Bd = zoh(lin.A, lin.B, design.dt)
    Ad_cl = Ad + Bd @ K
    t, y = list(_TILT_STATES), list(_YAW_STATES)
    return (_frozen(np.linalg.eigvals(A_cl[np.ix_(t, t)]).astype(complex)),
            _frozen(np.linalg.eigvals(Ad_cl[np.ix_(t, t)]).astype(complex)),
            _frozen(np.linalg.eigvals(A_cl[np.ix_(y, y)]).astype(complex)))


# --------------------------------------------------------------------------------------------
# The controller

BodyReference = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]
"""A prescribed body-angle trajectory: ``t -> (q_d, q_d_dot, q_d_ddot)``, each shape (2,),
[phi, theta] [rad, rad/s, rad/s^2]."""


class LotfianiController(LawController):
    """Fuzzy planner + CTM or SMC body-angle control (implements ``Controller``).

    The law is :mod:`ballbot.controllers.laws.lotfiani`, run by its Python target
    (:class:`~ballbot.controllers.law_controller.LawController`); its definition and parameter
    record (:attr:`definition`, :attr:`params`, from :func:`lotfiani_law`) are what the C export
    and the compiled loop print.

    Parameters
    ----------
    design : LotfianiCTMDesign or LotfianiSMCDesign
        From :func:`design_lotfiani_ctm` / :func:`design_lotfiani_smc`.
    robot : RobotParams, optional
        Gives the default torque limit (``robot.motor.torque_limit``).
    torque_limit : float, optional
        Largest |motor torque| [N m]; ``inf`` (default without a motor) for none.
    body_reference : callable, optional
        A prescribed body-angle trajectory (:data:`BodyReference`) used instead of the
        planner, for analysis and tests. Each sample its values are appended to the law's
        reference (:data:`BODY_REFERENCE_PORTS`); the law is the same.

    Attributes
    ----------
    dt : float
        Sample period [s].
    n_outputs : int
        2.
    name : str
        ``"lotfiani-ctm"`` or ``"lotfiani-smc"``.
    model : Ballbot3D
        The internal (nominal) model.

    Notes
    -----
    Each :meth:`step` reads the sphere angles ``theta_s = -y / r``, ``phi_s = x / r`` (the
    package's rolling convention; Lotfiani's eq. 26 counts theta_s the other way), forms the
    errors ``e_s = desired - actual`` and their rates from the reference's position and velocity,
    asks the planner for ``[phi_d, theta_d]`` (about world x from the theta_s error, about y from
    the phi_s error) and applies the body-angle law with ``q_d_dot = q_d_ddot = 0``: the paper
    does not say how it differentiates the planner's output, and a fuzzy output treated as a
    set point needs no derivative of measured signals. The law has no internal state.

    Signals (:meth:`signals`): ``phi_des``, ``theta_des``: body-angle commands; ``acc_*_cmd``:
    v; ``s_phi``, ``s_theta``: sliding variables (nan for CTM); ``e_theta_s``, ``e_phi_s`` and
    their ``_dot``: the planner's inputs (nan with a prescribed body reference);
    ``input_coupling``: :attr:`PartialLinearization.input_coupling`; ``saturated``: 1 if a
    torque was clipped; ``tau_demand_i``: torques before clipping.
    """

    def __init__(
        self,
        design: LotfianiDesign,
        robot: RobotParams | None = None,
        *,
        torque_limit: float | None = None,
        body_reference: BodyReference | None = None,
    ) -> None:
        torque_limit = controller_torque_limit(robot, torque_limit)
        self.law = design.law
        self.torque_limit = float(torque_limit)
        self.body_reference = body_reference
        self.model = make_plant(design.nominal, "3d")
        definition, params = lotfiani_law(design, self.torque_limit,
                                          body_reference=body_reference is not None)
        super().__init__(definition, params, name=f"lotfiani-{design.law}", design=design)

    def __getstate__(self) -> dict[str, Any]:
        # The definition holds modules and the records are named tuples of classes made at run
        # time: neither pickles. Both are rebuilt from the design (the law keeps no state).
        state = self.__dict__.copy()
        for key in ("definition", "params", "runner", "_units"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        definition, params = lotfiani_law(self.design, self.torque_limit,
                                          body_reference=self.body_reference is not None)
        LawController.__init__(self, definition, params, name=self.name, design=self.design)

    def step(self, t: float, measurement: np.ndarray, reference: ReferenceSample) -> np.ndarray:
        """Motor torques [N m], shape (2,), to hold for ``dt``.

        Parameters
        ----------
        t : float
            Sample time [s] (used only by a prescribed ``body_reference``).
        measurement : ndarray, shape (10,)
            Measured state in the order of :data:`ballbot.models.states.STATE_NAMES`.
        reference : ReferenceSample
            Desired ball position and velocity (yaw is not controlled).
        """
        if self.body_reference is None:
            return super().step(t, measurement, reference)
        y = np.asarray(measurement, dtype=float)
        if y.shape != (N_X,):
            raise ValueError(f"measurement must have shape ({N_X},), got {y.shape}")
        body = [np.asarray(a, dtype=float).reshape(2) for a in self.body_reference(t)]
        return self.runner.step(y, np.concatenate([reference_vector(reference), *body]))

    def planned_body_angles(self, x: np.ndarray, reference: ReferenceSample
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Planner output ``[phi_d, theta_d]`` [rad] and the sphere errors it was given.

        One sample of the law (on its own records, with the planner whatever
        ``body_reference`` says), read from its signals.

        Returns
        -------
        q_d : ndarray, shape (2,)
            Desired [phi, theta] [rad].
        e_s : ndarray, shape (2,)
            Sphere-angle errors [theta_s, phi_s], desired - actual [rad].
        e_s_dot : ndarray, shape (2,)
            Their rates [rad/s].
        """
        d, p = lotfiani_law(self.design, self.torque_limit)
        law = d.instance(p)
        law.step(np.asarray(x, dtype=float), reference_vector(reference))
        return law.signals.q_des.copy(), law.signals.e_s.copy(), law.signals.e_s_dot.copy()


# --------------------------------------------------------------------------------------------
# Registry


def _parse_common(robot: RobotParams, f: Fields, what: str) -> dict[str, Any]:
    _check_robot(robot, what)
    kwargs: dict[str, Any] = {}
    p = f.section("planner", {})
    kwargs["planner"] = FuzzyPlanner(
        error_scale=p.number("error_scale", DEFAULT_ERROR_SCALE, positive=True, unit="rad"),
        rate_scale=p.number("rate_scale", DEFAULT_RATE_SCALE, positive=True, unit="rad/s"),
        output_limit=p.number("output_limit", DEFAULT_OUTPUT_LIMIT, positive=True,
                              maximum=1.5, unit="rad"),
    )
    p.finish()
    kwargs["nominal_mass_scale"] = f.number("nominal_mass_scale", 1.0, positive=True)
    kwargs["nominal_friction_scale"] = f.number("nominal_friction_scale", 1.0, minimum=0.0)
    return kwargs


def _parse_ctm(robot: RobotParams, f: Fields) -> dict[str, Any]:
    kwargs = _parse_common(robot, f, "lotfiani-ctm")
    kwargs["k_p"] = f.number("k_p", PUBLISHED_CTM_GAINS["k_p"], positive=True, unit="1/s^2")
    kwargs["k_v"] = f.number("k_v", PUBLISHED_CTM_GAINS["k_v"], positive=True, unit="1/s")
    return kwargs


def _parse_smc(robot: RobotParams, f: Fields) -> dict[str, Any]:
    kwargs = _parse_common(robot, f, "lotfiani-smc")
    kwargs["lambda_"] = f.number("lambda", PUBLISHED_SMC_GAINS["lambda"], positive=True,
                                 unit="1/s")
    kwargs["eta"] = f.number("eta", PUBLISHED_SMC_GAINS["eta"], positive=True,
                             unit="rad/s^2")
    kwargs["boundary_layer"] = f.number("boundary_layer", PUBLISHED_SMC_GAINS["boundary_layer"],
                                        positive=True, unit="rad/s")
    return kwargs


def _check_model(model: str, what: str) -> None:
    if model != "3d":
        raise BallbotInputError(
            f"{what} is designed on the 3d model's manipulator form; model '{model}' is not "
            "supported (use design_model: 3d)")


def _design_ctm(robot: RobotParams, model: str, kw: dict[str, Any], dt: float) -> Any:
    _check_model(model, "lotfiani-ctm")
    return design_lotfiani_ctm(robot, dt=dt, **kw)


def _design_smc(robot: RobotParams, model: str, kw: dict[str, Any], dt: float) -> Any:
    _check_model(model, "lotfiani-smc")
    return design_lotfiani_smc(robot, dt=dt, **kw)


def _build(design: Any, robot: RobotParams, torque_limit: float | None) -> Any:
    return LotfianiController(design, robot, torque_limit=torque_limit)


KINDS = (ControllerKind(
    "lotfiani-ctm",
    "Lotfiani et al.: fuzzy planner + computed-torque body-angle control (partial feedback "
    "linearisation, eq. 16-17)", _parse_ctm, _design_ctm, _build, default_dt=DEFAULT_DT,
    design_model="3d"), ControllerKind(
    "lotfiani-smc",
    "Lotfiani et al.: fuzzy planner + sliding-mode body-angle control with boundary layer "
    "(eq. 18-19)", _parse_smc, _design_smc, _build, default_dt=DEFAULT_SMC_DT,
    design_model="3d"))
"""The kinds this module adds to :data:`ballbot.controllers.registry.CONTROLLERS`."""
