"""Built-in linear controllers as discrete LTI systems with saturation and anti-windup.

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

:func:`to_linear_controller` converts the built-in linear controllers (``pham-double-loop``,
``lqr``, ``zhou-multiloop``, ``none``); further linear controllers add a converter with
:func:`register_linear_form`. Nonlinear controllers (Lotfiani's computed torque and sliding
mode, fuzzy) have no such form: they run in the Python loop of
:func:`ballbot.simulation.simulate`, and :func:`to_linear_controller` says so.

The matrices are plain data (pure NumPy); nothing here needs numba.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ballbot.controllers.base import ReferenceSample, reference_vector
from ballbot.errors import BallbotInputError
from ballbot.models.states import IX, N_X

N_R = 6
"""Length of the reference sample vector r."""

REFERENCE_STATE = {"x": 0, "y": 1, "x_dot": 2, "y_dot": 3, "psi": 4, "psi_dot": 5}
"""State name -> entry of r that is its reference (the reference state of an LQR)."""


class NotLinearError(BallbotInputError):
    """The controller has no discrete LTI form; it runs only in the Python simulation loop."""


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _heading(y: np.ndarray) -> tuple[float, float]:
    psi = float(y[IX["psi"]])
    return math.cos(psi), math.sin(psi)


def _frozen(a: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    arr = np.array(a, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{what} must have shape {shape}, got {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class LinearController:
    """A discrete LTI controller with saturation and anti-windup (see the module docstring).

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
    state_names : tuple of str
        Names of the controller states, e.g. ``("x5_yz", "x5_xz")``.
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

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"dt must be finite and > 0 [s], got {self.dt}")
        n_w = self.n_y + N_R
        n_c = np.asarray(self.B, dtype=float).reshape(-1, n_w).shape[0]
        n_u = np.asarray(self.D, dtype=float).reshape(-1, n_w).shape[0]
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
        if np.any(np.isnan(self.u_max)) or np.any(self.u_max <= 0.0):
            raise ValueError("u_max must be > 0 (inf for no limit)")
        if not self.state_names:
            set_(self, "state_names", tuple(f"xc_{i}" for i in range(n_c)))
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

    def input_vector(self, y: np.ndarray, r: np.ndarray) -> np.ndarray:
        """``w = [y~; r~]``: measurement and reference after the input maps."""
        y = np.asarray(y, dtype=float)
        r = np.asarray(r, dtype=float)
        w = np.concatenate([y[: self.n_y], r])
        if self.yaw_frame:
            c, s = _heading(y)
            for i, j in ((IX["x"], IX["y"]), (IX["x_dot"], IX["y_dot"]),
                         (self.n_y, self.n_y + 1), (self.n_y + 2, self.n_y + 3)):
                a, b = w[i], w[j]
                w[i] = c * a + s * b
                w[j] = -s * a + c * b
        if self.wrap_yaw:
            w[IX["psi"]] = r[4] + _wrap(float(y[IX["psi"]]) - r[4])
        return w

    def pair_table(self) -> np.ndarray:
        """``(n_c, 2)`` int: partner state and role (0: x, 1: y) of each state; -1: unpaired."""
        table = np.full((self.n_c, 2), -1, dtype=np.int64)
        for ix, iy in self.frame_pairs:
            table[ix] = (iy, 0)
            table[iy] = (ix, 1)
        return table

    def runner(self) -> LinearControllerRunner:
        """A stateful controller (the ``Controller`` protocol) running these matrices."""
        return LinearControllerRunner(self)

    def arrays(self) -> dict[str, np.ndarray]:
        """The matrices as float arrays for the compiled loop (``flags``: int64 (3,))."""
        aw = self.anti_windup
        return {
            "c_ad": np.ascontiguousarray(self.A_delta),
            "c_b": np.ascontiguousarray(self.B),
            "c_c": np.ascontiguousarray(self.C),
            "c_d": np.ascontiguousarray(self.D),
            "c_u0": np.ascontiguousarray(self.u0),
            "c_umax": np.ascontiguousarray(self.u_max),
            "c_aw": np.ascontiguousarray(np.zeros((self.n_u, self.n_c)) if aw is None else aw),
            "c_xc0": np.ascontiguousarray(self.xc0),
            "c_x0": np.ascontiguousarray(self.X0),
            "c_flags": np.array([aw is not None, self.wrap_yaw, self.yaw_frame],
                                dtype=np.int64),
            "c_pair": self.pair_table(),
        }

    def describe(self) -> dict[str, Any]:
        """JSON-ready description (shapes, flags, name)."""
        return {"name": self.name, "dt_s": self.dt, "n_states": self.n_c, "n_outputs": self.n_u,
                "state_names": list(self.state_names), "wrap_yaw": self.wrap_yaw,
                "yaw_frame": self.yaw_frame, "anti_windup": self.anti_windup is not None,
                "u_max_Nm": self.u_max.tolist()}


class LinearControllerRunner:
    """Runs a :class:`LinearController` sample by sample (the ``Controller`` protocol).

    This is the NumPy statement of what the compiled loop computes: with it the LTI form can
    also run in :func:`ballbot.simulation.simulate`, and be compared with the original
    controller's ``step()``.

    Parameters
    ----------
    lti : LinearController
    """

    def __init__(self, lti: LinearController) -> None:
        self.lti = lti
        self.dt = lti.dt
        self.n_outputs = lti.n_u
        self.name = f"{lti.name} (linear form)"
        self._xc = np.zeros(lti.n_c)
        self._started = False
        self._signals: dict[str, float] = {}

    @property
    def xc(self) -> np.ndarray:
        """Controller state, shape (n_c,)."""
        return self._xc.copy()

    @property
    def torque_limit(self) -> np.ndarray:
        """The limit the outputs are clipped to, one per output [N m] (as the controllers')."""
        return self.lti.u_max.copy()

    def reset(self) -> None:
        """Forget the state; the next sample starts from ``xc0 + X0 y``."""
        self._xc = np.zeros(self.lti.n_c)
        self._started = False
        self._signals = {}

    def step(self, t: float, measurement: np.ndarray, reference: ReferenceSample) -> np.ndarray:
        """Torques [N m], shape (n_u,), for the measurement and reference at ``t``."""
        return self.step_vector(np.asarray(measurement, dtype=float), reference_vector(reference))

    def step_vector(self, y: np.ndarray, r: np.ndarray) -> np.ndarray:
        """:meth:`step` with the reference as the 6-vector r."""
        c = self.lti
        if not self._started:
            self._xc = c.xc0 + c.X0 @ y[: c.n_y]
            self._started = True
        w = c.input_vector(y, r)
        xh = self._xc.copy()
        if c.yaw_frame:
            cs, sn = _heading(y)
            for ix, iy in c.frame_pairs:
                a, b = self._xc[ix], self._xc[iy]
                xh[ix] = cs * a + sn * b
                xh[iy] = -sn * a + cs * b
        u_cmd = c.u0 + c.C @ xh + c.D @ w
        u = np.clip(u_cmd, -c.u_max, c.u_max)
        clipped = np.abs(u_cmd) > c.u_max
        dxh = c.A_delta @ xh + c.B @ w
        held = np.zeros(c.n_c, dtype=bool)
        if c.anti_windup is not None and clipped.any():
            push = c.anti_windup * dxh[None, :]
            held = np.any(clipped[:, None] & (np.sign(u_cmd)[:, None] * push > 0.0), axis=0)
        dxh = np.where(held, 0.0, dxh)
        dxc = dxh.copy()
        if c.yaw_frame:
            for ix, iy in c.frame_pairs:
                a, b = dxh[ix], dxh[iy]
                dxc[ix] = cs * a + (-sn) * b
                dxc[iy] = sn * a + cs * b
        self._xc = self._xc + dxc
        self._signals = {"saturated": float(clipped.any())}
        for name, value in zip(c.state_names, self._xc, strict=True):
            self._signals[name] = float(value)
        return u

    def signals(self) -> dict[str, float]:
        """``saturated`` (1 if an output was clipped) and the controller states."""
        return dict(self._signals)

    def signal_units(self) -> dict[str, str]:
        """Units of :meth:`signals` (controller states: SI of their meaning)."""
        return {"saturated": "1", **{n: "" for n in self.lti.state_names}}


# --------------------------------------------------------------------------- converters
Converter = Callable[[Any, Any, "float | None"], LinearController]
_CONVERTERS: list[tuple[type, Converter]] = []


def register_linear_form(cls: type, converter: Converter) -> None:
    """Teach :func:`to_linear_controller` a controller or design class.

    Parameters
    ----------
    cls : type
        Controller (or design) class; instances (and subclasses) are converted by ``converter``.
    converter : callable
        ``converter(obj, robot, torque_limit) -> LinearController`` (``robot`` may be None;
        ``torque_limit`` None means: the object's own or none).
    """
    _CONVERTERS.insert(0, (cls, converter))


def to_linear_controller(
    controller_or_design: Any, robot: Any = None, *, torque_limit: float | None = None
) -> LinearController:
    """The discrete LTI form of a built-in linear controller.

    Parameters
    ----------
    controller_or_design : object
        A controller (``PhamDoubleLoopController``, ``FullStateLQRController``,
        ``ZhouMultiLoopController``, ``ZeroController``), its design (``PhamDoubleLoopDesign``,
        ``FullStateLQRDesign``, ``ZhouMultiLoopDesign``, ``OpenLoopDesign``), a
        :class:`LinearController` (returned as is) or a :class:`LinearControllerRunner`.
    robot : RobotParams, optional
        Gives a design's default torque limit (its motor's).
    torque_limit : float, optional
        The controller's output limit [N m] for a design (a controller keeps its own).

    Returns
    -------
    LinearController

    Raises
    ------
    NotLinearError
        For a controller with no linear form (it runs in the Python loop of ``simulate``).
    """
    obj = controller_or_design
    if isinstance(obj, LinearController):
        return obj
    if isinstance(obj, LinearControllerRunner):
        return obj.lti
    _load_builtin_converters()
    for cls, conv in _CONVERTERS:
        if isinstance(obj, cls):
            return conv(obj, robot, torque_limit)
    name = getattr(obj, "name", type(obj).__name__)
    raise NotLinearError(
        f"controller '{name}' ({type(obj).__name__}) has no linear (LTI) form: the compiled fast "
        "path runs pham-double-loop, lqr, zhou-multiloop and none; simulate it with "
        "ballbot.simulation.simulate (the Python loop)"
    )


_BUILTINS_LOADED = False


def _load_builtin_converters() -> None:
    global _BUILTINS_LOADED
    if _BUILTINS_LOADED:
        return
    from ballbot.controllers.base import ZeroController
    from ballbot.controllers.pham import PhamDoubleLoopController, PhamDoubleLoopDesign
    from ballbot.controllers.registry import OpenLoopDesign
    from ballbot.controllers.state_feedback import FullStateLQRController, FullStateLQRDesign

    for cls, conv in (
        (PhamDoubleLoopController, _from_pham_controller), (PhamDoubleLoopDesign, _from_pham),
        (FullStateLQRController, _from_lqr_controller), (FullStateLQRDesign, _from_lqr),
        (ZeroController, _from_zero), (OpenLoopDesign, _from_open_loop),
    ):
        _CONVERTERS.append((cls, conv))
    try:
        from ballbot.controllers.zhou import ZhouMultiLoopController, ZhouMultiLoopDesign
    except ImportError:  # pragma: no cover - an older tree without Zhou's controller
        pass
    else:
        _CONVERTERS.append((ZhouMultiLoopController, _from_zhou_controller))
        _CONVERTERS.append((ZhouMultiLoopDesign, _from_zhou))
    _BUILTINS_LOADED = True


def _limit(value: float | None, robot: Any) -> float:
    if value is not None:
        return float(value)
    motor = getattr(robot, "motor", None)
    return float(motor.torque_limit) if motor is not None else math.inf


def _from_pham_controller(ctrl: Any, robot: Any, torque_limit: float | None) -> LinearController:
    limit = ctrl.torque_limit if torque_limit is None else float(torque_limit)
    return pham_linear_form(ctrl.design, torque_limit=limit, anti_windup=ctrl.anti_windup)


def _from_pham(design: Any, robot: Any, torque_limit: float | None) -> LinearController:
    return pham_linear_form(design, torque_limit=_limit(torque_limit, robot))


def pham_linear_form(design: Any, *, torque_limit: float = math.inf,
                     anti_windup: bool = True) -> LinearController:
    """Pham's double loop (eq. 27, 28, 49) as an LTI system on ``w = [y~; r~]``.

    States ``xc = [x5_yz, x5_xz]``: the inner loops' reference positions [m], the world-frame
    y and x (a frame pair: the loops act in the heading frame). In the heading frame, per plane
    ``v = -K [pos - pos_ref, angle, vel - vel_ref, rate, x5 - pos_ref]`` and
    ``u_virtual = u_f + K_p (v - vel) + K_i (x5 - pos)``; yaw ``tau_z = K_dz (psi_dot -
    psi_rate_ref) + K_pz wrap(psi - psi_ref)``; motor torques ``T @ [u_x, u_y, tau_z]``;
    ``x5 += dt v`` unless held.

    Parameters
    ----------
    design : PhamDoubleLoopDesign
    torque_limit : float
        Largest |motor torque| [N m] (``inf``: none).
    anti_windup : bool
        Conditional integration as :class:`~ballbot.controllers.pham.PhamDoubleLoopController`.
    """
    from ballbot.controllers.pham import _PLANES

    n_w = N_X + N_R
    tm = np.asarray(design.motor_torque_matrix, dtype=float)
    cv = np.zeros((2, 2))
    dv = np.zeros((2, n_w))
    cvirt = np.zeros((3, 2))
    dvirt = np.zeros((3, n_w))
    u_virtual = np.zeros(3)
    aw = np.zeros((tm.shape[0], 2))
    x0 = np.zeros((2, N_X))
    for j, p in enumerate(design.planes):
        layout = _PLANES[p.plane]
        i_pos, i_ang, i_vel, i_rate = p.state_indices
        a = layout.reference_axis
        i_pr, i_vr = N_X + a, N_X + 2 + a
        k = np.asarray(p.K, dtype=float)
        cv[j, j] = -k[4]
        dv[j, i_pos] = -k[0]
        dv[j, i_ang] = -k[1]
        dv[j, i_vel] = -k[2]
        dv[j, i_rate] = -k[3]
        dv[j, i_pr] = k[0] + k[4]
        dv[j, i_vr] = k[2]
        col = layout.virtual_column
        cvirt[col] = p.K_p * cv[j]
        cvirt[col, j] += p.K_i
        dvirt[col] = p.K_p * dv[j]
        dvirt[col, i_vel] -= p.K_p
        dvirt[col, i_pos] -= p.K_i
        u_virtual[col] = p.u_f
        aw[:, j] = tm[:, col] * p.K_i
        x0[j, i_pos] = 1.0
    yaw = design.yaw
    dvirt[2, IX["psi_dot"]] = yaw.K_dz
    dvirt[2, N_X + 5] = -yaw.K_dz
    dvirt[2, IX["psi"]] = yaw.K_pz
    dvirt[2, N_X + 4] = -yaw.K_pz
    dt = float(design.dt)
    a_delta = dt * cv
    return LinearController(
        dt=dt, A=np.eye(2) + a_delta, B=dt * dv, C=tm @ cvirt, D=tm @ dvirt, u0=tm @ u_virtual,
        u_max=np.full(tm.shape[0], float(torque_limit)), A_delta=a_delta,
        anti_windup=aw if anti_windup else None, X0=x0, wrap_yaw=True, yaw_frame=True,
        frame_pairs=((1, 0),), name="pham-double-loop", state_names=("x5_yz", "x5_xz"),
    )


def _from_lqr_controller(ctrl: Any, robot: Any, torque_limit: float | None) -> LinearController:
    limit = ctrl.torque_limit if torque_limit is None else torque_limit
    return lqr_linear_form(ctrl.design, torque_limit=math.inf if limit is None else limit)


def _from_lqr(design: Any, robot: Any, torque_limit: float | None) -> LinearController:
    return lqr_linear_form(design, torque_limit=math.inf if torque_limit is None
                           else torque_limit)


def lqr_linear_form(design: Any, *, torque_limit: float = math.inf) -> LinearController:
    """The full-state LQR, ``u = u0 - K Rz(psi)^T (x - x_ref(r))``: static, ``yaw_frame`` on.

    Parameters
    ----------
    design : FullStateLQRDesign
    torque_limit : float
        Largest |motor torque| [N m] (``inf``: none).
    """
    k = np.asarray(design.K, dtype=float)
    n_u = k.shape[0]
    s = np.zeros((N_X, N_R))
    for name, col in REFERENCE_STATE.items():
        s[IX[name], col] = 1.0
    d = np.hstack([-k, k @ s])
    return LinearController(
        dt=float(design.dt), A=np.zeros((0, 0)), B=np.zeros((0, N_X + N_R)),
        C=np.zeros((n_u, 0)), D=d, u0=np.asarray(design.u0, dtype=float),
        u_max=np.full(n_u, float(torque_limit)), A_delta=np.zeros((0, 0)), yaw_frame=True,
        name="lqr",
    )


def _from_zhou_controller(ctrl: Any, robot: Any, torque_limit: float | None) -> LinearController:
    limit = ctrl.torque_limit if torque_limit is None else float(torque_limit)
    return zhou_linear_form(ctrl.design, torque_limit=limit, anti_windup=ctrl.anti_windup)


def _from_zhou(design: Any, robot: Any, torque_limit: float | None) -> LinearController:
    return zhou_linear_form(design, torque_limit=_limit(torque_limit, robot))


def zhou_linear_form(design: Any, *, torque_limit: float = math.inf,
                     anti_windup: bool = True) -> LinearController:
    """Zhou & Hong's multi-loop controller (LQR per subsystem plus PI) as an LTI system.

    With the state error ``e = x - x_ref(r)`` (yaw wrapped, horizontal errors in the yaw frame:
    ``wrap_yaw`` and ``yaw_frame``), subsystem ``k``'s error ``P_k e``, its position angle error
    ``eps_k = -(P_k e)[p_k]`` and integrator ``w_k``: ``u = T @ [F_k P_k e + s_k K_I,k w_k]``,
    ``w_k += dt eps_k`` unless held (anti-windup column ``T[:, k] s_k K_I,k``). States
    ``xc = [w_x, w_y, w_z]`` [rad s].

    Parameters
    ----------
    design : ZhouMultiLoopDesign
    torque_limit : float
        Largest |motor torque| [N m] (``inf``: none).
    anti_windup : bool
        Conditional integration as ``ZhouMultiLoopController``.
    """
    n_w = N_X + N_R
    s_ref = np.zeros((N_X, N_R))
    for name, col in REFERENCE_STATE.items():
        s_ref[IX[name], col] = 1.0
    err = np.hstack([np.eye(N_X), -s_ref])  # e = err @ w
    tm = np.asarray(design.input_matrix, dtype=float)
    n_l = len(design.loops)
    dv = np.zeros((n_l, n_w))
    cv = np.zeros((n_l, n_l))
    b = np.zeros((n_l, n_w))
    for k, (lp, pmap) in enumerate(zip(design.loops, design.state_maps, strict=True)):
        pe = np.asarray(pmap, dtype=float) @ err
        dv[k] = np.asarray(lp.state_gain, dtype=float) @ pe
        cv[k, k] = lp.pi_sign * lp.K_I
        b[k] = -float(design.dt) * pe[lp.position_index]
    aw = tm * np.diag(cv)[None, :]
    return LinearController(
        dt=float(design.dt), A=np.eye(n_l), B=b, C=tm @ cv, D=tm @ dv,
        u0=np.zeros(tm.shape[0]), u_max=np.full(tm.shape[0], float(torque_limit)),
        A_delta=np.zeros((n_l, n_l)), anti_windup=aw if anti_windup else None,
        wrap_yaw=True, yaw_frame=True, name="zhou-multiloop",
        state_names=tuple(f"w_{lp.loop}" for lp in design.loops),
    )


def _constant(torques: np.ndarray, dt: float) -> LinearController:
    n_u = torques.shape[0]
    return LinearController(
        dt=float(dt), A=np.zeros((0, 0)), B=np.zeros((0, N_X + N_R)), C=np.zeros((n_u, 0)),
        D=np.zeros((n_u, N_X + N_R)), u0=torques, u_max=np.full(n_u, math.inf),
        A_delta=np.zeros((0, 0)), name="none",
    )


def _from_zero(ctrl: Any, robot: Any, torque_limit: float | None) -> LinearController:
    return _constant(np.asarray(ctrl.torques, dtype=float), ctrl.dt)


def _from_open_loop(design: Any, robot: Any, torque_limit: float | None) -> LinearController:
    return _constant(np.asarray(design.torques, dtype=float), design.dt)
