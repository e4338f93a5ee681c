"""Lotfiani et al.'s CTM and SMC controllers as data for the compiled loop.

:class:`~ballbot.controllers.lotfiani.LotfianiController` is nonlinear (a fuzzy planner, a
sliding-mode or computed-torque law and the partial feedback linearisation of eq. 17 on the
controller's internal model), so it has no LTI form (:mod:`ballbot.fastsim.linear_controller`).
The compiled loop runs it instead with a kernel variant of its own
(:func:`ballbot.fastsim.compiled.lotfiani_kernel_law`: ``kernel/lotfiani_legacy.py`` as the
kernel's law) whose ``lotfiani_update`` is the same step in scalar code: it evaluates the nominal
model's generated ``mass_matrix``, ``forcing`` and ``drive_jacobian`` (printed into the kernel
from the nominal robot's model module) with the nominal robot's parameters, and solves the two
small systems of :func:`~ballbot.controllers.lotfiani.partial_feedback_linearization` by
Gaussian elimination with partial pivoting.

Agreement with ``LotfianiController.step``: to rounding, not bitwise (LAPACK and BLAS order
their sums differently): torques 1e-10 relative, asserted in ``tests/test_fastsim_lotfiani.py``.

:func:`to_lotfiani_form` turns a controller or design into a :class:`LotfianiForm`: one row of
reals (:data:`FIELDS`) and the nominal parameter vector with the nominal drive's ``W^T``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError

FIELDS: tuple[str, ...] = (
    "law", "k_p", "k_v", "lambda", "eta", "boundary_layer", "error_scale", "rate_scale",
    "ball_radius", "torque_limit", "peaks",
)
"""Layout of :attr:`LotfianiForm.real` (the kernel's ``LF_*`` indices are printed from it):
law (0 CTM, 1 SMC), CTM gains [1/s^2, 1/s] (nan for SMC), SMC gains lambda [1/s], eta
[rad/s^2], boundary layer [rad/s] (nan for CTM), the planner's error and rate scales [rad,
rad/s], the nominal ball radius [m], the controller's torque limit [N m] and, last, the nine
output peaks of the planner [rad] (``FuzzyPlanner.output_peaks``)."""

N_PEAKS = 9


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
        Structure of the internal model (friction on or off; no ball spin): the kernel variant
        is compiled for it.
    real : ndarray, shape (len(FIELDS) - 1 + 9,)
        Gains, planner and limit, in the order of :data:`FIELDS`.
    nominal : ndarray, shape (N_P + 31,)
        The nominal robot's parameter vector (:func:`ballbot.models.threed.parameter_vector`)
        followed by its ``W^T`` (3 x 2, row-major) and the partition matrix ``P`` of its ball
        radius (:func:`ballbot.controllers.lotfiani.partition_matrix`, 5 x 5, row-major).
    """

    name: str
    dt: float
    n_u: int
    nominal_options: Any
    real: np.ndarray
    nominal: np.ndarray


def kernel_constants() -> str:
    """The ``LF_*`` index constants of the kernel module, one per entry of :data:`FIELDS`."""
    names = ", ".join("LF_" + f.upper() for f in FIELDS)
    return f"{names} = range({len(FIELDS)})\n"


def to_lotfiani_form(controller_or_design: Any, robot: Any = None, *,
                     torque_limit: float | None = None) -> LotfianiForm:
    """The compiled loop's data of a Lotfiani controller.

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
        partition_matrix,
    )
    from ballbot.drives import wheel_speed_matrix
    from ballbot.models.threed import parameter_vector

    ctrl = controller_or_design
    if isinstance(ctrl, (LotfianiCTMDesign, LotfianiSMCDesign)):
        ctrl = LotfianiController(ctrl, robot, torque_limit=torque_limit)
    if not isinstance(ctrl, LotfianiController):
        raise TypeError(f"not a Lotfiani controller: {type(ctrl).__name__}")
    if ctrl.body_reference is not None:
        raise BallbotInputError(
            f"controller '{ctrl.name}' follows a prescribed body_reference, which the compiled "
            "loop does not run: use ballbot.simulation.simulate")
    d = ctrl.design
    nominal = d.nominal
    smc = d.law == "smc"
    nan = math.nan
    real = np.array([
        1.0 if smc else 0.0,
        nan if smc else d.k_p, nan if smc else d.k_v,
        d.lambda_ if smc else nan, d.eta if smc else nan, d.boundary_layer if smc else nan,
        d.planner.error_scale, d.planner.rate_scale, nominal.ball.radius, ctrl.torque_limit,
        *d.planner.output_peaks,
    ], dtype=float)
    wt = wheel_speed_matrix(nominal.drive, nominal.ball.radius).T
    if wt.shape != (3, 2):
        raise BallbotInputError(f"{ctrl.name} needs two actuators, the nominal robot has "
                                f"{wt.shape[1]}")
    nom = np.concatenate([parameter_vector(nominal), wt.ravel(),
                          partition_matrix(nominal.ball.radius).ravel()])
    return LotfianiForm(name=ctrl.name, dt=float(ctrl.dt), n_u=2,
                        nominal_options=ctrl.model.options, real=real,
                        nominal=np.ascontiguousarray(nom))


def is_lotfiani(obj: Any) -> bool:
    """Whether ``obj`` is a Lotfiani controller, design or :class:`LotfianiForm`."""
    from ballbot.controllers.lotfiani import (
        LotfianiController,
        LotfianiCTMDesign,
        LotfianiSMCDesign,
    )

    return isinstance(obj, (LotfianiForm, LotfianiController, LotfianiCTMDesign,
                            LotfianiSMCDesign))
