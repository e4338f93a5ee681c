"""Every controller kind by name: how its parameters are read, designed and built.

Scenarios (``controller.kind``) and the CLI (``ballbot design --controller NAME``) go through
this table, so a controller added here is available everywhere. Each kind has

* ``parse(robot, fields) -> kwargs``: validate the parameters of a scenario file or CLI call
  (one-line errors through :class:`ballbot.yamlfields.Fields`), without designing anything;
* ``design(robot, model, kwargs, dt) -> design``: an object with ``to_dict()`` (gains, their
  state order, closed-loop eigenvalues where linear);
* ``build(design, robot, torque_limit) -> Controller``.

:func:`design` and :func:`make_controller` are the entries (``ballbot.design`` and
``ballbot.make_controller``); the controller they build keeps its design as ``.design``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ballbot.controllers import lotfiani, mpc, nmpc, zhou
from ballbot.controllers.kind import ControllerKind
from ballbot.errors import BallbotInputError, did_you_mean, short_path
from ballbot.models.factory import MODELS, make_plant  # noqa: F401  (MODELS: re-exported)
from ballbot.models.states import N_X
from ballbot.params import RobotParams
from ballbot.yamlfields import Fields

CONTROLLERS: dict[str, ControllerKind] = {}


def register(kind: ControllerKind) -> ControllerKind:
    """Add a controller kind to the table (its name must be new)."""
    if kind.name in CONTROLLERS:
        raise ValueError(f"controller kind '{kind.name}' is already registered")
    CONTROLLERS[kind.name] = kind
    return kind


def get_kind(name: str) -> ControllerKind:
    """A controller kind by name, or a one-line error listing the kinds."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise BallbotInputError(
            f"unknown controller '{short_path(name)}'{did_you_mean(name, CONTROLLERS)} "
            f"(allowed: {', '.join(CONTROLLERS)})") from None


def parse_params(name: str, robot: RobotParams, params: Any, source: str = "<parameters>",
                 prefix: str = "controller.params") -> dict[str, Any]:
    """Validate a controller's parameters; returns the design keyword arguments."""
    f = Fields(source, params if params is not None else {}, prefix)
    kwargs = get_kind(name).parse(robot, f)
    f.finish()
    return kwargs


def design(robot: RobotParams | str | Path, controller: str = "pham-double-loop", *,
           model: str | None = None, params: Any = None, dt: float | None = None,
           source: str = "<parameters>") -> Any:
    """Design a controller kind for a robot: the one design entry (``ballbot.design``).

    Parameters
    ----------
    robot : RobotParams, str or Path
        A loaded robot, a built-in robot name or a path to a robot file.
    controller : str
        Controller kind (see :data:`CONTROLLERS`; ``ballbot controllers`` lists them).
    model : {"planar", "3d"}, optional
        Model the design linearizes (default: the kind's own, ``design_model``).
    params : mapping, optional
        Controller parameters as in a scenario file's ``controller.params``.
    dt : float, optional
        Sample period [s] (default: the kind's ``default_dt``).
    source : str
        Name used in error messages (the file the parameters came from).

    Returns
    -------
    design
        The kind's design object: its gains as attributes and ``to_dict()`` (gains, their
        state order, closed-loop eigenvalues where linear).
    """
    from ballbot.robotfile import load_robot

    robot = load_robot(robot)
    kind = get_kind(controller)
    kwargs = parse_params(controller, robot, params, source)
    try:
        return kind.design(robot, model or kind.design_model, kwargs,
                           kind.default_dt if dt is None else dt)
    except (ValueError, ArithmeticError) as exc:
        raise design_error(robot, controller, exc) from None


def design_error(robot: RobotParams, name: str, exc: Exception) -> BallbotInputError:
    """The one-line error of a design that failed for a robot's parameters, naming the robot
    (a valid but extreme robot, e.g. a tiny body mass, can have no stabilising design)."""
    text = str(exc)
    if isinstance(exc, BallbotInputError):
        return exc if robot.name in text else BallbotInputError(f"{robot.name}: {text}")
    what = text if type(exc) is ValueError else f"{type(exc).__name__}: {text}"
    return BallbotInputError(f"{robot.name}: the {name} design fails with these parameters "
                             f"({what})")


def robot_torque_limit(robot: RobotParams) -> float | None:
    """The robot motor's torque limit [N m], or None without a motor or a finite limit."""
    motor = robot.motor
    if motor is not None and math.isfinite(motor.torque_limit):
        return motor.torque_limit
    return None


def make_controller(robot: RobotParams | str | Path, controller: str = "pham-double-loop", *,
                    model: str | None = None, params: Any = None, dt: float | None = None,
                    torque_limit: float | None = None,
                    source: str = "<parameters>") -> Any:
    """Design and build a controller ready for :func:`ballbot.simulation.simulate`.

    The one controller factory (``ballbot.make_controller``); scenarios build theirs through
    it. Parameters as :func:`design`, and

    Parameters
    ----------
    torque_limit : float, optional
        Saturation of each motor torque [N m] (default: the robot motor's, else none).

    Returns
    -------
    Controller
        A controller (:class:`ballbot.controllers.base.Controller`) whose ``design``
        attribute is the design :func:`design` returns for the same arguments.
    """
    from ballbot.robotfile import load_robot

    robot = load_robot(robot)
    the_design = design(robot, controller, model=model, params=params, dt=dt, source=source)
    if torque_limit is None:
        torque_limit = robot_torque_limit(robot)
    return get_kind(controller).build(the_design, robot, torque_limit)


# --- open loop --------------------------------------------------------------------------------

@dataclass(frozen=True)
class OpenLoopDesign:
    """Constant motor torques."""

    torques: np.ndarray
    dt: float

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON."""
        return {"torques_Nm": self.torques, "sample_time_s": self.dt}


def _parse_none(robot: RobotParams, f: Fields) -> dict[str, Any]:
    n = robot.drive.n_actuators
    return {"torques": np.array(f.vector("torques", n, [0.0] * n, unit="N m"))}


def _design_none(robot: RobotParams, model: str, kw: dict[str, Any], dt: float) -> Any:
    return OpenLoopDesign(torques=kw["torques"], dt=dt)


def _build_none(design: OpenLoopDesign, robot: RobotParams, torque_limit: float | None) -> Any:
    from ballbot.controllers.lti import ZeroController

    return ZeroController(len(design.torques), design.dt, design.torques, design=design)


# --- Pham et al. double loop ------------------------------------------------------------------

def _parse_pham(robot: RobotParams, f: Fields) -> dict[str, Any]:
    kwargs: dict[str, Any] = {}
    if f.has("pi_gains"):
        raw = f.raw("pi_gains")
        if isinstance(raw, str):
            kwargs["pi_gains"] = f.string("pi_gains", choices=("published", "derived"))
        else:
            kwargs["pi_gains"] = f.vector("pi_gains", 2)
    for key in ("omega_n", "xi"):
        if f.has(key):
            kwargs[key] = f.number(key, positive=True)
    for key in ("Q_r", "Q_p"):
        if f.has(key):
            kwargs[key] = np.diag(f.vector(key, 5, minimum=0.0))
    for key in ("R_r", "R_p"):
        if f.has(key):
            kwargs[key] = f.number(key, positive=True)
    if f.has("yaw_gains"):
        kwargs["yaw"] = f.vector("yaw_gains", 2)
    return kwargs


def _design_pham(robot: RobotParams, model: str, kw: dict[str, Any], dt: float) -> Any:
    from ballbot.analysis.linearize import linearize
    from ballbot.controllers.pham import design_pham_double_loop

    lin = linearize(make_plant(robot, model))
    return design_pham_double_loop(robot, lin, dt=dt, **kw)


def _build_pham(design: Any, robot: RobotParams, torque_limit: float | None) -> Any:
    from ballbot.controllers.pham import PhamDoubleLoopController

    return PhamDoubleLoopController(design, robot, torque_limit=torque_limit)


# --- full-state LQR ---------------------------------------------------------------------------

def _parse_lqr(robot: RobotParams, f: Fields) -> dict[str, Any]:
    kwargs: dict[str, Any] = {}
    if f.has("Q"):
        kwargs["Q"] = np.diag(f.vector("Q", N_X, minimum=0.0))
    if f.has("R"):
        kwargs["R"] = np.diag(f.vector("R", robot.drive.n_actuators, positive=True))
    return kwargs


def _design_lqr(robot: RobotParams, model: str, kw: dict[str, Any], dt: float) -> Any:
    from ballbot.controllers.state_feedback import design_full_lqr

    return design_full_lqr(robot, make_plant(robot, model), dt=dt, **kw)


def _build_lqr(design: Any, robot: RobotParams, torque_limit: float | None) -> Any:
    from ballbot.controllers.state_feedback import FullStateLQRController

    return FullStateLQRController(design, torque_limit=torque_limit)


register(ControllerKind("none", "open loop: constant motor torques (zero by default)",
                        _parse_none, _design_none, _build_none, default_dt=0.01,
                        design_model="3d"))
register(ControllerKind("pham-double-loop",
                        "Pham et al. 2018: PI + feedforward inner loop, LQR outer loop per "
                        "plane, PD yaw", _parse_pham, _design_pham, _build_pham,
                        default_dt=0.015, design_model="planar"))
register(ControllerKind("lqr", "discrete LQR on the full linearization at upright (baseline)",
                        _parse_lqr, _design_lqr, _build_lqr, default_dt=0.01,
                        design_model="3d"))
for _kind in (*lotfiani.KINDS, *zhou.KINDS, *mpc.KINDS, *nmpc.KINDS):
    register(_kind)
