"""The LTI law's definition at a given size, and its parameter record from a linear form.

The law itself is :mod:`ballbot.controllers.laws.lti`; the matrices of each linear controller
come from its linear form (:class:`ballbot.fastsim.linear_controller.LinearController`). This
module joins the two: :func:`lti_definition` sizes the records, :func:`lti_params` fills the
parameter record from a linear form.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from ballbot.controllers.laws import common as _common
from ballbot.controllers.laws import lti as _law
from ballbot.law.definition import LawDefinition, Port
from ballbot.law.layout import Field, Layout
from ballbot.models.states import STATE, STATE_NAMES

REFERENCE_PORTS = (
    Port("x_ref", "m", "desired ball centre x"),
    Port("y_ref", "m", "desired ball centre y"),
    Port("vx_ref", "m/s", "desired ball velocity x"),
    Port("vy_ref", "m/s", "desired ball velocity y"),
    Port("psi_ref", "rad", "desired yaw"),
    Port("psi_rate_ref", "rad/s", "desired yaw rate"),
)
"""The reference vector r every controller law reads (the columns of REFERENCE_NAMES)."""

MEASUREMENT_PORTS = tuple(Port(s.name, s.unit, s.description) for s in STATE)
"""The measurement vector y: the 10 states of :mod:`ballbot.models.states`."""


def command_ports(n_u: int) -> tuple[Port, ...]:
    """The command vector: one torque per motor [N m]."""
    return tuple(Port(f"tau_{i + 1}", "N m", f"torque of motor {i + 1}") for i in range(n_u))


@functools.lru_cache(maxsize=64)
def lti_definition(n_c: int, n_u: int, n_pairs: int, dt: float,
                   state_names: tuple[str, ...] = ()) -> LawDefinition:
    """The LTI law's definition for ``n_c`` controller states and ``n_u`` outputs.

    Parameters
    ----------
    n_c, n_u : int
        Controller states and outputs.
    n_pairs : int
        Heading-frame pairs among the controller states.
    dt : float
        Sample period [s].
    state_names : tuple of str
        Names of the controller states (signals), or empty.
    """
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
        Field("saturated", (1,), "1", "1 if an output was clipped"),
        Field("demand", (n_u,), "N m", "command before clipping",
              names=tuple(f"tau_demand_{i + 1}" for i in range(n_u))),
        Field("xc", (n_c,), "controller-state unit", "controller state after the sample",
              names=tuple(state_names) if state_names else ()),
    ])
    return LawDefinition(
        name="lti", modules=(_law, _common), params=params, state=state, work=work,
        signals=signals, measurement=MEASUREMENT_PORTS, reference=REFERENCE_PORTS,
        command=command_ports(n_u), dt=float(dt),
        doc="discrete LTI controller with heading frame, yaw wrap, saturation and "
            "conditional-integration anti-windup",
    )


def lti_law(lc: Any) -> tuple[LawDefinition, Any]:
    """The definition and parameter record of a linear form.

    Parameters
    ----------
    lc : LinearController
        A linear form (:func:`ballbot.fastsim.linear_controller.to_linear_controller`).

    Returns
    -------
    definition : LawDefinition
    params : named tuple
        The filled parameter record.
    """
    names = tuple(lc.state_names) if lc.state_names else ()
    d = lti_definition(lc.n_c, lc.n_u, len(lc.frame_pairs), float(lc.dt), names)
    aw = lc.anti_windup
    params = d.params.make(
        A_delta=lc.A_delta, B=lc.B, C=lc.C, D=lc.D, u0=lc.u0, u_max=lc.u_max,
        AW=np.zeros((lc.n_u, lc.n_c)) if aw is None else aw, xc0=lc.xc0, X0=lc.X0,
        pairs=np.array(lc.frame_pairs, dtype=np.int64).reshape(-1, 2),
        anti_windup=int(aw is not None), wrap_yaw=int(lc.wrap_yaw),
        yaw_frame=int(lc.yaw_frame),
    )
    return d, params


__all__ = ["MEASUREMENT_PORTS", "REFERENCE_PORTS", "STATE_NAMES", "command_ports",
           "lti_definition", "lti_law"]
