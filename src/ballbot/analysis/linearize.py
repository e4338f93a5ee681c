"""Linear models of a plant about an operating point.

``linearize(plant)`` returns a :class:`LinearModel`, x_dot ~ A (x - x0) + B (u - u0) + f(x0, u0),
with named states and inputs. Plants that can differentiate themselves exactly (the planar model
uses its symbolic Jacobians) provide a ``linearize(x0, u0)`` method; any other plant is
differentiated by central finite differences of its ``dynamics``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ballbot.core.linear import LinearModel, finite_difference_jacobians

__all__ = ["LinearModel", "finite_difference_jacobians", "linearize"]


def linearize(
    plant: Any, x0: np.ndarray | None = None, u0: np.ndarray | None = None, eps: float = 1e-6
) -> LinearModel:
    """Linearise a plant about (x0, u0).

    Parameters
    ----------
    plant : Plant
        Any :class:`ballbot.models.base.Plant`. If it has a ``linearize(x0, u0)`` method, that is
        used (exact Jacobians); otherwise central finite differences of ``plant.dynamics``.
    x0 : ndarray, shape (n_x,), optional
        Operating state; default zeros (upright at rest).
    u0 : ndarray, shape (n_u,), optional
        Operating input; default zeros (no torque).
    eps : float
        Relative finite-difference step (only for plants without ``linearize``).

    Returns
    -------
    LinearModel
    """
    if hasattr(plant, "linearize"):
        return plant.linearize(x0, u0)
    nx, nu = len(plant.state), len(plant.inputs)
    x0 = np.zeros(nx) if x0 is None else np.asarray(x0, dtype=float)
    u0 = np.zeros(nu) if u0 is None else np.asarray(u0, dtype=float)
    a, b = finite_difference_jacobians(lambda x, u: plant.dynamics(0.0, x, u), x0, u0, eps)
    return LinearModel(A=a, B=b, state=plant.state, inputs=plant.inputs, x0=x0, u0=u0)
