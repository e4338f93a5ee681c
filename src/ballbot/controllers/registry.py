"""Every controller kind by name: how its parameters are read, designed and built.

Scenarios (``controller.kind``) and the CLI (``ballbot design --controller NAME``) go through
this table, so a controller added here is available everywhere. Each kind has

* ``parse(robot, fields) -> kwargs``: validate the parameters of a scenario file or CLI call
  (one-line errors through :class:`ballbot.yamlfields.Fields`), without designing anything;
* ``design(robot, model, kwargs, dt) -> design``: an object with ``to_dict()`` (gains, their
  state order, closed-loop eigenvalues where linear);
* ``build(design, robot, torque_limit) -> Controller``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError, did_you_mean, short_path
from ballbot.models.states import N_X
from ballbot.params import RobotParams
from ballbot.yamlfields import Fields

MODELS = ("planar", "3d")


@dataclass(frozen=True)
class ControllerKind:
    """One controller kind.

    Attributes
    ----------
    name : str
        The name used in scenario files and on the command line.
    description : str
        One line for listings.
    parse, design, build : callable
        See the module docstring.
    default_dt : float
        Sample period [s] when none is given.
    design_model : str
        The model its design uses by default (``"planar"`` or ``"3d"``).
    """

    name: str
    description: str
    parse: Callable[[RobotParams, Fields], dict[str, Any]]
    design: Callable[[RobotParams, str, dict[str, Any], float], Any]
    build: Callable[[Any, RobotParams, float | None], Any]
    default_dt: float = 0.01
    design_model: str = "3d"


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


def design_controller(name: str, robot: RobotParams, *, model: str | None = None,
                      params: Any = None, dt: float | None = None,
                      source: str = "<parameters>") -> Any:
    """Design a controller kind for a robot.

    Parameters
    ----------
    name : str
        Controller kind.
    robot : RobotParams
    model : str, optional
        Model the design uses (default: the kind's own).
    params : mapping, optional
        Controller parameters as in a scenario file.
    dt : float, optional
        Sample period [s] (default: the kind's).
    source : str
        Name used in error messages.
    """
    kind = get_kind(name)
    kwargs = parse_params(name, robot, params, source)
    try:
        return kind.design(robot, model or kind.design_model, kwargs,
                           kind.default_dt if dt is None else dt)
    except (ValueError, ArithmeticError) as exc:
        raise design_error(robot, name, exc) from None


def design_error(robot: RobotParams, name: str, exc: Exception) -> BallbotInputError:
    """The one-line error of a design that failed for a robot's parameters, naming the robot
    (a valid but extreme robot, e.g. a tiny body mass, can have no stabilising design)."""
    text = str(exc)
    if isinstance(exc, BallbotInputError):
        return exc if robot.name in text else BallbotInputError(f"{robot.name}: {text}")
    what = text if type(exc) is ValueError else f"{type(exc).__name__}: {text}"
    return BallbotInputError(f"{robot.name}: the {name} design fails with these parameters "
                             f"({what})")


def build_controller(name: str, robot: RobotParams, *, model: str | None = None,
                     params: Any = None, dt: float | None = None,
                     torque_limit: float | None = None, source: str = "<parameters>") -> Any:
    """Design and build a controller ready for :func:`ballbot.simulation.simulate`."""
    design = design_controller(name, robot, model=model, params=params, dt=dt, source=source)
    return get_kind(name).build(design, robot, torque_limit)


def build_design_plant(robot: RobotParams, model: str) -> Any:
    """The plant a design linearizes (planar or 3D)."""
    if model == "planar":
        from ballbot.models.planar import PlanarPlant

        return PlanarPlant(robot)
    if model == "3d":
        from ballbot.models.threed import Ballbot3D

        return Ballbot3D(robot)
    raise BallbotInputError(f"unknown model '{model}' (allowed: {', '.join(MODELS)})")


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
    from ballbot.controllers.base import ZeroController

    return ZeroController(len(design.torques), design.dt, design.torques)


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

    lin = linearize(build_design_plant(robot, model))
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

    return design_full_lqr(robot, build_design_plant(robot, model), dt=dt, **kw)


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
import ballbot.controllers.lotfiani  # noqa: E402, F401  (registers its kinds)
import ballbot.controllers.zhou  # noqa: E402, F401  (registers its kinds)
