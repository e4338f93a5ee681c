"""The 3D model's equations as a CasADi function, from the same generated code as the simulator.

The 3D model (:mod:`ballbot.models.threed`) is derived once with SymPy and printed by
:mod:`ballbot.models.codegen` as scalar Python code: arithmetic and the ``math`` functions
``cos, sin, sqrt, tan, tanh`` (nothing else), the mass matrix solved by an unrolled ``L D L^T``.
Evaluated on CasADi symbols instead of floats, that code *is* the model's symbolic expression
graph: :func:`casadi_dynamics` rebinds the generated ``rhs`` to CasADi's functions of the same
names and calls it on ``SX`` symbols. No equation is retyped and no second printer exists, so the
nonlinear MPC predicts with exactly the expressions the simulator integrates (checked in
``tests/test_nmpc.py`` against :meth:`Ballbot3D.dynamics` at random states).

CasADi is optional (``pip install 'ballbot[mpc]'``); this module imports it only when called.
"""

from __future__ import annotations

import types
from typing import Any

import numpy as np

#: The names the generated code reads from :mod:`math` (codegen.MATH_IMPORT).
MATH_NAMES = ("cos", "sin", "sqrt", "tan", "tanh")


def _rebound(function: types.FunctionType, ca: Any) -> types.FunctionType:
    """A copy of a generated function whose math names are CasADi's."""
    names = dict(function.__globals__)
    names.update({name: getattr(ca, name) for name in MATH_NAMES})
    return types.FunctionType(function.__code__, names, function.__name__)


def casadi_dynamics(plant: Any, ca: Any) -> Any:
    """``x_dot = f(x, tau)`` of a 3D plant as a CasADi function (robot parameters built in).

    Parameters
    ----------
    plant : Ballbot3D
        The plant (``ball_spin="neglected"``: 10 states).
    ca : module
        The imported ``casadi`` module (the caller checks that it is installed).

    Returns
    -------
    casadi.Function
        ``f(x[10], tau[n_u]) -> x_dot[10]`` in the state order of :mod:`ballbot.models.states`
        and the plant's inputs (motor torques) [SI].

    Raises
    ------
    ValueError
        For a plant that is not the 10-state 3D model.
    """
    from ballbot.models.threed import numeric_module

    options = getattr(plant, "options", None)
    if options is None or getattr(options, "n_x", None) != 10:
        raise ValueError("the nonlinear MPC predicts with the 3D model (10 states, ball spin "
                         "neglected)")
    num = numeric_module(options)
    rhs = _rebound(num.rhs, ca)
    n_u = len(plant.inputs)
    x = ca.SX.sym("x", 10)
    tau = ca.SX.sym("tau", n_u)
    wt = np.asarray(plant.wheel_speed_matrix, dtype=float).T          # (3, n_u): T = W^T tau
    torque = [sum(float(wt[i, j]) * tau[j] for j in range(n_u)) for i in range(3)]
    xs = [x[i] for i in range(10)]
    out = rhs(xs, torque, [0.0] * plant.n_q, [float(v) for v in plant.parameters])
    return ca.Function("ballbot_rhs", [x, tau], [ca.vertcat(*out)], ["x", "tau"], ["x_dot"])


def rk4_step(f: Any, ca: Any, dt: float, steps: int = 1) -> Any:
    """The zero-order-hold step ``x_{k+1} = F(x_k, u_k)`` by ``steps`` RK4 steps of ``f``.

    Returns
    -------
    casadi.Function
        ``F(x, u) -> (x_next, dF/dx, dF/du)``.
    """
    x = ca.SX.sym("x", f.size1_in(0))
    u = ca.SX.sym("u", f.size1_in(1))
    h = dt / steps
    z = x
    for _ in range(steps):
        k1 = f(z, u)
        k2 = f(z + 0.5 * h * k1, u)
        k3 = f(z + 0.5 * h * k2, u)
        k4 = f(z + h * k3, u)
        z = z + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("ballbot_step", [x, u], [z, ca.jacobian(z, x), ca.jacobian(z, u)],
                       ["x", "u"], ["x_next", "A", "B"])
