"""The one plant factory: a model kind by name for a robot.

Everything that builds a plant from a model name (scenarios, controller designs, the CLI,
the front door ``ballbot.make_plant``) calls :func:`make_plant`, so a model added here is
available everywhere and an unknown name gets the same one-line error everywhere.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ballbot.errors import BallbotInputError
from ballbot.params import RobotParams

MODELS = ("planar", "3d")
"""Model kinds, in the order error messages and listings give them."""

# Keyword options each model's constructor takes (the planar model takes none).
_OPTIONS: dict[str, tuple[str, ...]] = {"planar": (), "3d": ("ball_spin", "pivot_friction")}


def make_plant(robot: RobotParams | str | Path, model: str = "planar", **options: Any) -> Any:
    """The plant of a model kind for a robot.

    Parameters
    ----------
    robot : RobotParams, str or Path
        A loaded robot, a built-in robot name or a path to a robot file.
    model : {"planar", "3d"}
        ``"planar"``: Pham et al.'s decoupled vertical planes plus yaw
        (:class:`ballbot.models.planar.PlanarPlant`); ``"3d"``: the full nonlinear model
        (:class:`ballbot.models.threed.Ballbot3D`; its first use derives and caches the
        generated code, a few seconds).
    **options
        Options of the 3D model: ``ball_spin`` (``"neglected"`` or ``"free"``) and
        ``pivot_friction`` [N m s/rad]; see :class:`ballbot.models.threed.Ballbot3D`.

    Returns
    -------
    Plant
        A continuous-time plant (:class:`ballbot.models.base.Plant`) with the state order of
        :data:`ballbot.models.states.STATE_NAMES`.

    Raises
    ------
    BallbotInputError
        For an unknown model or an option the model does not take (one line).
    """
    if model not in _OPTIONS:
        raise BallbotInputError(f"unknown model {model!r:.60} (allowed: {', '.join(MODELS)})")
    unknown = sorted(set(options) - set(_OPTIONS[model]))
    if unknown:
        allowed = ", ".join(_OPTIONS[model]) or "none"
        raise BallbotInputError(
            f"model '{model}': unknown option {unknown[0]!r:.60} (allowed: {allowed})")
    from ballbot.robotfile import load_robot

    robot = load_robot(robot)
    if model == "planar":
        from ballbot.models.planar import PlanarPlant

        return PlanarPlant(robot)
    from ballbot.models.threed import Ballbot3D

    return Ballbot3D(robot, **options)
