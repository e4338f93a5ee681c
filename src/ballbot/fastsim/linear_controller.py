"""The linear controllers' matrices as the compiled loop reads them.

A linear controller's one definition is the LTI law of :mod:`ballbot.controllers.lti` on its
linear form (:class:`~ballbot.controllers.lti.LinearController`). This module hands the form to
the compiled loop: :func:`to_linear_controller` finds the form of a controller (or of a design);
the compiled loop runs the LTI law on it (:func:`ballbot.controllers.lti.lti_law`).
"""

from __future__ import annotations

import math
from typing import Any

from ballbot.controllers.lti import (
    N_R,
    REFERENCE_STATE,
    LinearController,
    NotLinearError,
)
from ballbot.controllers.lti import to_linear_controller as _form_of

__all__ = ["N_R", "REFERENCE_STATE", "LinearController", "NotLinearError",
           "to_linear_controller"]


def _design_controller(design: Any, robot: Any, torque_limit: float | None) -> Any:
    """The controller of a built-in linear design (None if it is not one)."""
    from ballbot.controllers.lti import ZeroController
    from ballbot.controllers.pham import PhamDoubleLoopController, PhamDoubleLoopDesign
    from ballbot.controllers.registry import OpenLoopDesign
    from ballbot.controllers.state_feedback import FullStateLQRController, FullStateLQRDesign
    from ballbot.controllers.zhou import ZhouMultiLoopController, ZhouMultiLoopDesign

    motor = getattr(robot, "motor", None)
    limit = torque_limit if torque_limit is not None else (
        motor.torque_limit if motor is not None else math.inf)
    if isinstance(design, PhamDoubleLoopDesign):
        return PhamDoubleLoopController(design, torque_limit=limit)
    if isinstance(design, ZhouMultiLoopDesign):
        return ZhouMultiLoopController(design, torque_limit=limit)
    if isinstance(design, FullStateLQRDesign):
        return FullStateLQRController(design, torque_limit=limit)
    if isinstance(design, OpenLoopDesign):
        return ZeroController(len(design.torques), design.dt, design.torques, design=design)
    return None


def to_linear_controller(controller_or_design: Any, robot: Any = None, *,
                         torque_limit: float | None = None) -> LinearController:
    """The linear form of a linear controller or of its design.

    Parameters
    ----------
    controller_or_design : object
        A linear controller (``PhamDoubleLoopController``, ``FullStateLQRController``,
        ``ZhouMultiLoopController``, ``ZeroController``), its design, or a
        :class:`LinearController` (returned as is).
    robot : RobotParams, optional
        Gives a design's default torque limit (its motor's).
    torque_limit : float, optional
        The controller's output limit [N m] for a design (a controller keeps its own).

    Raises
    ------
    NotLinearError
        For a controller with no linear form.
    """
    ctrl = _design_controller(controller_or_design, robot, torque_limit)
    return _form_of(controller_or_design if ctrl is None else ctrl)
