"""The linear controllers' one definition: the LTI law with its maps, and their linear forms.

Every linear controller of the package is, sample by sample,

    w[k]      = [y~[k]; r[k]]                       (n_w = n_y + 6)
    u_cmd[k]  = u0 + C xc[k] + D w[k]
    u[k]      = clip(u_cmd[k], -u_max, u_max)
    xc[k + 1] = A xc[k] + B w[k]                    (per integrator state: held by anti-windup)

with ``y`` the measured state (the 10 states of :mod:`ballbot.models.states`) and
``r = [x_ref, y_ref, vx_ref, vy_ref, psi_ref, psi_rate_ref]`` the reference sample (the columns
of :data:`ballbot.simulation.REFERENCE_NAMES`). Two fixed, documented nonlinear maps surround the
linear part, because the controllers need them and they are not linear:

* ``wrap_yaw``: ``psi~ = psi_ref + wrap(psi - psi_ref)``, the yaw error brought into
  ``[-pi, pi)`` (Pham's PD yaw loop, eq. 27);
* ``yaw_frame``: the heading frame. The horizontal position and velocity of the measurement and
  of the reference are turned into the frame of the measured yaw, ``Rz(psi)^T [x, y]`` (the
  same for the velocities and the reference's position and velocity); controller states listed
  in ``frame_pairs`` are horizontal vectors kept in the world frame: the linear part reads them
  turned into the heading frame, and their increments are turned back. This is Pham's
  controller in the heading frame (``PhamDoubleLoopController.step``) and the yaw-aligned error
  of :func:`ballbot.controllers.state_feedback.yaw_aligned_error` (the rotation of an error is
  the error of the rotated quantities). With it both controllers are exactly their Python
  versions at any yaw, not linearisations.

So, precisely, with ``H`` the heading-frame map of the states, ``xh = H xc`` and
``dxh = (A - I) xh + B w`` with held entries zeroed, ``xc[k + 1] = xc[k] + H^T dxh``;
without ``yaw_frame`` (or pairs) ``H = I`` and this is ``xc[k + 1] = A xc[k] + B w[k]``.

Saturation and anti-windup. ``u_max`` is the controller's own torque limit (``inf``: none); the
simulator's actuator limit is applied after it, as in :func:`ballbot.simulation.simulate`.
Anti-windup is conditional integration: integrator state ``j`` is held at a sample where some
clipped output ``i`` would be driven further into its limit by the increment,
``sign(u_cmd_i) * AW[i, j] * dxc_j > 0`` with ``dxc = (A - I) xc + B w``. ``AW`` defaults to
``C``; Pham's controller uses the integral-term column of its inner loop (``T[:, col] K_i``).
The increment form ``A - I`` is stored exactly (``A_delta``) so that integrators do not lose
digits. The first sample after a reset starts from ``xc[0] = xc0 + X0 y[0]`` (Pham's bumpless
start: the integrators start at the measured ball position).

Signal outputs. Besides the command, a linear form may name further linear outputs
``z = z0 + Cz xh + Dz w`` (Pham's virtual torques and outer-loop velocity commands, Zhou's input
combinations and PI errors), recorded as the controller's signals with the clipping flag, the
demand before clipping, the controller state and which integrators anti-windup held.

The law itself, written once in the law subset, is :mod:`ballbot.controllers.laws.lti`; every
target runs it: the Python step (:class:`LinearLawController`, a
:class:`~ballbot.controllers.law_controller.LawController`), the compiled loop and the C export
are printed from it. Each linear controller module builds its :class:`LinearController` (its
linear form: ``pham_linear_form``, ``lqr_linear_form``, ``zhou_linear_form``,
:func:`constant_form`); :func:`lti_law` turns a form into the law's definition and parameters.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ballbot.controllers.base import REFERENCE_VECTOR
from ballbot.controllers.law_controller import LawController
from ballbot.controllers.laws import common as _common
from ballbot.controllers.laws import lti as _law
from ballbot.errors import BallbotInputError
from ballbot.law.definition import LawDefinition, Port
from ballbot.law.layout import Field, Layout
from ballbot.models.states import IX, N_X, STATE

N_R = len(REFERENCE_VECTOR)
"""Length of the reference vector r."""

REFERENCE_STATE = {"x": 0, "y": 1, "x_dot": 2, "y_dot": 3, "psi": 4, "psi_dot": 5}
"""State name -> entry of r that is its reference (the reference state of an LQR)."""

_REFERENCE_DOCS = {
    "x_ref": ("m", "desired ball centre x"), "y_ref": ("m", "desired ball centre y"),
    "vx_ref": ("m/s", "desired ball velocity x"), "vy_ref": ("m/s", "desired ball velocity y"),
    "psi_ref": ("rad", "desired yaw"), "psi_rate_ref": ("rad/s", "desired yaw rate"),
}
REFERENCE_PORTS = tuple(Port(n, *_REFERENCE_DOCS[n]) for n in REFERENCE_VECTOR)
"""The reference vector r every controller law reads."""

MEASUREMENT_PORTS = tuple(Port(s.name, s.unit, s.description) for s in STATE)
"""The measurement vector y: the 10 states of :mod:`ballbot.models.states`."""


class NotLinearError(BallbotInputError):
    """The controller has no discrete LTI form."""


def command_ports(n_u: int) -> tuple[Port, ...]:
    """The command vector: one torque per motor [N m]."""
    return tuple(Port(f"tau_{i + 1}", "N m", f"torque of motor {i + 1}") for i in range(n_u))


def reference_selector() -> np.ndarray:
    """``S``, shape (10, 6): ``x_ref(r) = S r``, the reference state of each state (0: none)."""
    s = np.zeros((N_X, N_R))
    for name, col in REFERENCE_STATE.items():
        s[IX[name], col] = 1.0
    return s


def _frozen(a: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    arr = np.array(a, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{what} must have shape {shape}, got {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class LinearController:
    """A linear controller's form: the matrices of the LTI law (see the module docstring).

    Attributes
    ----------
    dt : float
        Sample period [s].
    A : ndarray, shape (n_c, n_c)
        State transition of the controller state.
    B : ndarray, shape (n_c, n_w)
        Input matrix on ``w = [y~; r]``.
    C : ndarray, shape (n_u, n_c)
        Output matrix [N m per unit of xc].
    D : ndarray, shape (n_u, n_w)
        Feedthrough [N m per unit of w].
    u0 : ndarray, shape (n_u,)
        Constant output (feedforward) [N m].
    u_max : ndarray, shape (n_u,)
        The controller's own output limit [N m] (``inf``: none).
    A_delta : ndarray, shape (n_c, n_c)
        ``A - I``, exactly (the increment form used to update xc).
    anti_windup : ndarray, shape (n_u, n_c) or None
        AW of the conditional integration; None disables anti-windup.
    xc0 : ndarray, shape (n_c,)
        Constant part of the state after a reset.
    X0 : ndarray, shape (n_c, n_y)
        ``xc[0] = xc0 + X0 y[0]``.
    wrap_yaw, yaw_frame : bool
        The nonlinear maps (module docstring).
    frame_pairs : tuple of (int, int)
        Controller states ``(i_x, i_y)`` that form a world-frame horizontal vector
        (``yaw_frame`` only).
    name : str
        Controller kind it came from.
    n_y : int
        Length of the measurement (10).
    state_names, state_units : tuple of str
        Names and units of the controller states, e.g. ``("x5_yz", "x5_xz")``, ``("m", "m")``.
    held_names : tuple of str
        Signal names of the anti-windup flags, one per state (default ``<state>_held``).
    signal_C, signal_D, signal_u0 : ndarray
        The signal outputs ``z = signal_u0 + signal_C xh + signal_D w``, shapes (n_z, n_c),
        (n_z, n_w), (n_z,) (default: none).
    signal_names, signal_units : tuple of str
        Their names and units.
    """

    dt: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    u0: np.ndarray
    u_max: np.ndarray
    A_delta: np.ndarray
    anti_windup: np.ndarray | None = None
    xc0: np.ndarray | None = None
    X0: np.ndarray | None = None
    wrap_yaw: bool = False
    yaw_frame: bool = False
    frame_pairs: tuple[tuple[int, int], ...] = ()
    name: str = "linear"
    n_y: int = N_X
    state_names: tuple[str, ...] = field(default=())
    state_units: tuple[str, ...] = field(default=())
    held_names: tuple[str, ...] = field(default=())
    signal_C: np.ndarray | None = None
    signal_D: np.ndarray | None = None
    signal_u0: np.ndarray | None = None
    signal_names: tuple[str, ...] = field(default=())
    signal_units: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"dt must be finite and > 0 [s], got {self.dt}")
        n_w = self.n_y + N_R
        n_c = np.asarray(self.B, dtype=float).reshape(-1, n_w).shape[0]
        n_u = np.asarray(self.D, dtype=float).reshape(-1, n_w).shape[0]
        n_z = len(self.signal_names)
        set_ = object.__setattr__
        set_(self, "A", _frozen(self.A, (n_c, n_c), "A"))
        set_(self, "B", _frozen(self.B, (n_c, n_w), "B"))
        set_(self, "C", _frozen(self.C, (n_u, n_c), "C"))
        set_(self, "D", _frozen(self.D, (n_u, n_w), "D"))
        set_(self, "u0", _frozen(self.u0, (n_u,), "u0"))
        set_(self, "u_max", _frozen(np.broadcast_to(self.u_max, (n_u,)), (n_u,), "u_max"))
        set_(self, "A_delta", _frozen(self.A_delta, (n_c, n_c), "A_delta"))
        if self.anti_windup is not None:
            set_(self, "anti_windup", _frozen(self.anti_windup, (n_u, n_c), "anti_windup"))
        set_(self, "xc0", _frozen(np.zeros(n_c) if self.xc0 is None else self.xc0, (n_c,),
                                  "xc0"))
        set_(self, "X0", _frozen(np.zeros((n_c, self.n_y)) if self.X0 is None else self.X0,
                                 (n_c, self.n_y), "X0"))
        for attr, shape in (("signal_C", (n_z, n_c)), ("signal_D", (n_z, n_w)),
                            ("signal_u0", (n_z,))):
            value = getattr(self, attr)
            set_(self, attr, _frozen(np.zeros(shape) if value is None else value, shape, attr))
        if len(self.signal_units) not in (0, n_z):
            raise ValueError(f"{n_z} signal names but {len(self.signal_units)} units")
        if np.any(np.isnan(self.u_max)) or np.any(self.u_max <= 0.0):
            raise ValueError("u_max must be > 0 (inf for no limit)")
        if not self.state_names:
            set_(self, "state_names", tuple(f"xc_{i}" for i in range(n_c)))
        if not self.state_units:
            set_(self, "state_units", ("",) * n_c)
        if not self.held_names:
            set_(self, "held_names", tuple(f"{n}_held" for n in self.state_names))
        for attr in ("state_names", "state_units", "held_names"):
            if len(getattr(self, attr)) != n_c:
                raise ValueError(f"{attr} must have {n_c} entries")
        pairs = tuple((int(a), int(b)) for a, b in self.frame_pairs)
        used = [k for pair in pairs for k in pair]
        if any(not 0 <= k < n_c for k in used) or len(set(used)) != len(used):
            raise ValueError(f"frame_pairs must pair distinct controller states, got {pairs}")
        set_(self, "frame_pairs", pairs)

    @property
    def n_c(self) -> int:
        """Number of controller states."""
        return int(self.A.shape[0])

    @property
    def n_u(self) -> int:
        """Number of outputs (actuator torques)."""
        return int(self.D.shape[0])

    @property
    def n_w(self) -> int:
        """Length of ``w = [y~; r]``."""
        return self.n_y + N_R

    @property
    def n_z(self) -> int:
        """Number of signal outputs."""
        return len(self.signal_names)

    def pair_table(self) -> np.ndarray:
        """``(n_c, 2)`` int: partner state and role (0: x, 1: y) of each state; -1: unpaired."""
        table = np.full((self.n_c, 2), -1, dtype=np.int64)
        for ix, iy in self.frame_pairs:
            table[ix] = (iy, 0)
            table[iy] = (ix, 1)
        return table

    def controller(self, design: Any = None) -> LinearLawController:
        """A controller running this form (the Python target of the LTI law)."""
        return LinearLawController(self, design=design)

    def describe(self) -> dict[str, Any]:
        """JSON-ready description (shapes, flags, name)."""
        return {"name": self.name, "dt_s": self.dt, "n_states": self.n_c, "n_outputs": self.n_u,
                "state_names": list(self.state_names), "wrap_yaw": self.wrap_yaw,
                "yaw_frame": self.yaw_frame, "anti_windup": self.anti_windup is not None,
                "u_max_Nm": self.u_max.tolist(), "signals": list(self.signal_names)}


# --------------------------------------------------------------------------- the law's records
@functools.lru_cache(maxsize=64)
def lti_definition(n_c: int, n_u: int, n_pairs: int, n_z: int, dt: float,
                   names: tuple[tuple[str, ...], ...] = ((), (), (), (), ())) -> LawDefinition:
    """The LTI law's definition for ``n_c`` controller states, ``n_u`` outputs, ``n_z`` signals.

    Parameters
    ----------
    n_c, n_u, n_pairs, n_z : int
        Controller states, outputs, heading-frame pairs among the states, signal outputs.
    dt : float
        Sample period [s].
    names : tuple of five tuples of str
        State names, state units, held-flag names, signal names, signal units (each may be
        empty for generic names).
    """
    state_names, state_units, held_names, signal_names, signal_units = names
    n_w = len(MEASUREMENT_PORTS) + len(REFERENCE_PORTS)
    params = Layout("LtiParams", "params", [
        Field("A_delta", (n_c, n_c), "1", "A - I of the controller state (exact)"),
        Field("B", (n_c, n_w), "controller-state unit per unit of w", "input matrix on w"),
        Field("C", (n_u, n_c), "N m per controller-state unit", "output matrix"),
        Field("D", (n_u, n_w), "N m per unit of w", "feedthrough on w = [y; r]"),
        Field("u0", (n_u,), "N m", "constant output (feedforward)"),
        Field("u_max", (n_u,), "N m", "output limit (inf: none)"),
        Field("AW", (n_u, n_c), "N m per controller-state unit",
              "anti-windup: integrator j is held where sign(u_cmd_i) AW[i, j] dx_j > 0"),
        Field("xc0", (n_c,), "controller-state unit", "state after a reset (constant part)"),
        Field("X0", (n_c, len(MEASUREMENT_PORTS)), "controller-state unit per unit of y",
              "state after a reset: xc0 + X0 y"),
        Field("Cz", (n_z, n_c), "signal unit per controller-state unit", "signal outputs on xh"),
        Field("Dz", (n_z, n_w), "signal unit per unit of w", "signal outputs on w"),
        Field("z0", (n_z,), "signal unit", "constant part of the signal outputs"),
        Field("pairs", (n_pairs, 2), "1", "controller states (x, y) kept in the world frame",
              dtype="int"),
        Field("anti_windup", (), "1", "1: conditional integration on", dtype="int"),
        Field("wrap_yaw", (), "1", "1: yaw error wrapped into [-pi, pi)", dtype="int"),
        Field("yaw_frame", (), "1", "1: horizontal signals in the heading frame", dtype="int"),
    ])
    state = Layout("LtiState", "state", [
        Field("xc", (n_c,), "controller-state unit", "controller state (world frame)"),
        Field("started", (1,), "1", "0 until the first sample after a reset", dtype="int"),
    ])
    work = Layout("LtiWork", "work", [
        Field("w", (n_w,), "SI", "[y; r] after the input maps"),
        Field("xh", (n_c,), "controller-state unit", "controller state, heading frame"),
        Field("dx", (n_c,), "controller-state unit", "state increment"),
    ])
    signals = Layout("LtiSignals", "signals", [
        Field("z", (n_z,), "signal unit", "signal outputs", names=signal_names,
              units=signal_units),
        Field("xc", (n_c,), "controller-state unit", "controller state after the sample",
              names=state_names, units=state_units),
        Field("saturated", (1,), "1", "1 if an output was clipped"),
        Field("held", (n_c,), "1", "1 where anti-windup held the integrator", names=held_names),
        Field("demand", (n_u,), "N m", "command before clipping",
              names=tuple(f"tau_demand_{i + 1}" for i in range(n_u))),
    ])
    return LawDefinition(
        name="lti", modules=(_law, _common), params=params, state=state, work=work,
        signals=signals, measurement=MEASUREMENT_PORTS, reference=REFERENCE_PORTS,
        command=command_ports(n_u), dt=float(dt),
        doc="discrete LTI controller with heading frame, yaw wrap, saturation and "
            "conditional-integration anti-windup",
    )


def lti_law(lc: LinearController) -> tuple[LawDefinition, Any]:
    """The definition and parameter record of a linear form.

    Returns
    -------
    definition : LawDefinition
    params : named tuple
        The filled parameter record.
    """
    names = (tuple(lc.state_names), tuple(lc.state_units), tuple(lc.held_names),
             tuple(lc.signal_names), tuple(lc.signal_units))
    d = lti_definition(lc.n_c, lc.n_u, len(lc.frame_pairs), lc.n_z, float(lc.dt), names)
    aw = lc.anti_windup
    params = d.params.make(
        A_delta=lc.A_delta, B=lc.B, C=lc.C, D=lc.D, u0=lc.u0, u_max=lc.u_max,
        AW=np.zeros((lc.n_u, lc.n_c)) if aw is None else aw, xc0=lc.xc0, X0=lc.X0,
        Cz=lc.signal_C, Dz=lc.signal_D, z0=lc.signal_u0,
        pairs=np.array(lc.frame_pairs, dtype=np.int64).reshape(-1, 2),
        anti_windup=int(aw is not None), wrap_yaw=int(lc.wrap_yaw),
        yaw_frame=int(lc.yaw_frame),
    )
    return d, params


class LinearLawController(LawController):
    """A linear controller: the LTI law run on a linear form's matrices.

    Parameters
    ----------
    form : LinearController
    design : object, optional
        The design the form came from.

    Attributes
    ----------
    linear_form : LinearController
    torque_limit : float
        The largest entry of the form's output limit [N m] (``inf``: none).
    """

    def __init__(self, form: LinearController, *, design: Any = None) -> None:
        definition, params = lti_law(form)
        super().__init__(definition, params, name=form.name, design=design)
        self.linear_form = form
        self.torque_limit = float(np.max(form.u_max)) if form.n_u else math.inf

    def set_state(self, xc: np.ndarray) -> None:
        """Start the next sample from controller state ``xc`` (instead of the bumpless start).

        Only for the Python target (a C build keeps its state to itself).
        """
        xc = np.asarray(xc, dtype=float)
        state = self.runner.state  # type: ignore[attr-defined]
        if xc.shape != state.xc.shape:
            raise ValueError(f"the controller state has shape {state.xc.shape}, got {xc.shape}")
        state.xc[:] = xc
        state.started[0] = 1

    @property
    def state_vector(self) -> np.ndarray:
        """The controller state of the Python target, shape (n_c,) (a copy)."""
        return np.array(self.runner.state.xc)  # type: ignore[attr-defined]


def constant_form(torques: np.ndarray, dt: float) -> LinearController:
    """Constant torques [N m] as a linear form (the open loop, ``none``)."""
    torques = np.asarray(torques, dtype=float)
    n_u = torques.shape[0]
    return LinearController(
        dt=float(dt), A=np.zeros((0, 0)), B=np.zeros((0, N_X + N_R)), C=np.zeros((n_u, 0)),
        D=np.zeros((n_u, N_X + N_R)), u0=torques, u_max=np.full(n_u, math.inf),
        A_delta=np.zeros((0, 0)), name="none",
    )


class ZeroController(LinearLawController):
    """Open loop: constant actuator torques (zero by default).

    Parameters
    ----------
    n_outputs : int
        Number of actuators.
    dt : float
        Sample period [s].
    torques : array_like, shape (n_outputs,), optional
        The constant torques [N m].
    design : object, optional
        The design it was built from (``controller.design``, as every built controller has).
    """

    def __init__(self, n_outputs: int, dt: float, torques: np.ndarray | None = None, *,
                 design: Any = None) -> None:
        self.torques = np.zeros(n_outputs) if torques is None else np.asarray(torques, float)
        if self.torques.shape != (n_outputs,):
            raise ValueError(f"torques must have shape ({n_outputs},)")
        super().__init__(constant_form(self.torques, dt), design=design)


def to_linear_controller(controller: Any) -> LinearController:
    """The linear form of a linear controller.

    Parameters
    ----------
    controller : LinearLawController or LinearController

    Raises
    ------
    NotLinearError
        For a controller with no linear form.
    """
    if isinstance(controller, LinearController):
        return controller
    form = getattr(controller, "linear_form", None)
    if isinstance(form, LinearController):
        return form
    name = getattr(controller, "name", type(controller).__name__)
    raise NotLinearError(
        f"controller '{name}' ({type(controller).__name__}) has no linear (LTI) form: the "
        "linear controllers are pham-double-loop, lqr, zhou-multiloop and none")
