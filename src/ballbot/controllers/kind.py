"""What a controller kind is: how its parameters are read, designed and built.

Each controller module describes its kinds with :class:`ControllerKind` (``KINDS``); the table of
all kinds, :mod:`ballbot.controllers.registry`, imports the modules and collects them, so no
controller module imports the table.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ballbot.params import RobotParams
from ballbot.yamlfields import Fields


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
