"""Lotfiani et al.'s CTM and SMC controllers in the compiled loop: their law, printed.

:class:`~ballbot.controllers.lotfiani.LotfianiController` is nonlinear (a fuzzy planner, a
sliding-mode or computed-torque law and the partial feedback linearisation of eq. 17 on the
controller's internal model), so it has no LTI form (:mod:`ballbot.fastsim.linear_controller`).
Its law is written once in the law subset (:mod:`ballbot.controllers.laws.lotfiani`, the
nominal model's generated ``mass_matrix``, ``forcing`` and ``drive_jacobian`` standing for its
declared ``nom_*`` functions); the compiled loop prints it into a kernel module of its own
(:func:`ballbot.fastsim.compiled.kernel_law`), as it prints the LTI law for the linear
controllers. The Python ``step`` and the compiled loop run the same law: they agree to
rounding (asserted in ``tests/test_fastsim_lotfiani.py``).

:func:`to_lotfiani_form` turns a controller or design into a :class:`LotfianiForm`: the law's
definition and parameter record, with what a batch checks (sample period, outputs, limit).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ballbot.errors import BallbotInputError


@dataclass(frozen=True, eq=False)
class LotfianiForm:
    """What the compiled loop needs of one Lotfiani controller.

    Attributes
    ----------
    name : str
        ``"lotfiani-ctm"`` or ``"lotfiani-smc"``.
    dt : float
        Sample period [s].
    n_u : int
        Torques (2).
    nominal_options : ModelOptions
        Structure of the internal model (friction on or off; no ball spin): the kernel module
        is the one of the law printed with this model's functions.
    definition : LawDefinition
        The law (:func:`ballbot.controllers.lotfiani.lotfiani_definition`).
    params : named tuple
        Its parameter record (gains, planner, the nominal robot's parameters, limit).
    torque_limit : float
        The controller's own limit [N m] (``inf``: none).
    """

    name: str
    dt: float
    n_u: int
    nominal_options: Any
    definition: Any
    params: Any
    torque_limit: float


def to_lotfiani_form(controller_or_design: Any, robot: Any = None, *,
                     torque_limit: float | None = None) -> LotfianiForm:
    """The compiled loop's form of a Lotfiani controller.

    Parameters
    ----------
    controller_or_design : LotfianiController, LotfianiCTMDesign or LotfianiSMCDesign
        A design is built into a controller (with ``robot``'s default torque limit, or
        ``torque_limit``).
    robot : RobotParams, optional
        Gives a design's default torque limit (its motor's).
    torque_limit : float, optional
        The controller's own limit [N m] for a design.

    Returns
    -------
    LotfianiForm

    Raises
    ------
    TypeError
        If the object is not a Lotfiani controller or design.
    BallbotInputError
        For a controller with a prescribed body reference (analysis only: not compiled).
    """
    from ballbot.controllers.lotfiani import (
        LotfianiController,
        LotfianiCTMDesign,
        LotfianiSMCDesign,
    )

    ctrl = controller_or_design
    if isinstance(ctrl, (LotfianiCTMDesign, LotfianiSMCDesign)):
        ctrl = LotfianiController(ctrl, robot, torque_limit=torque_limit)
    if not isinstance(ctrl, LotfianiController):
        raise TypeError(f"not a Lotfiani controller: {type(ctrl).__name__}")
    if ctrl.body_reference is not None:
        raise BallbotInputError(
            f"controller '{ctrl.name}' follows a prescribed body_reference, which the compiled "
            "loop does not run: use ballbot.simulation.simulate")
    return LotfianiForm(name=ctrl.name, dt=float(ctrl.dt), n_u=int(ctrl.n_outputs),
                        nominal_options=ctrl.model.options, definition=ctrl.definition,
                        params=ctrl.params, torque_limit=float(ctrl.torque_limit))


def is_lotfiani(obj: Any) -> bool:
    """Whether ``obj`` is a Lotfiani controller, design or :class:`LotfianiForm`."""
    from ballbot.controllers.lotfiani import (
        LotfianiController,
        LotfianiCTMDesign,
        LotfianiSMCDesign,
    )

    return isinstance(obj, (LotfianiForm, LotfianiController, LotfianiCTMDesign,
                            LotfianiSMCDesign))
