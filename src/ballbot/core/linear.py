"""Linear models: the type every layer uses for a linearisation, and finite-difference Jacobians.

A :class:`LinearModel` is ``x_dot ~ A (x - x0) + B (u - u0) + f(x0, u0)`` with named states and
inputs. The models build them (their exact Jacobians), the analysis and the controllers read
them; so the type lives here, below all of them (:func:`ballbot.analysis.linearize.linearize`
is the verb that makes one from any plant).
"""


from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ballbot.core.signals import Signal


def _frozen(a: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    out = np.array(a, dtype=float)
    if out.shape != shape:
        raise ValueError(f"{what} must have shape {shape}, got {out.shape}")
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class LinearModel:
    """x_dot = A dx + B du about an operating point (x0, u0), dx = x - x0, du = u - u0.

    Attributes
    ----------
    A : ndarray, shape (n_x, n_x)
        d x_dot / d x at (x0, u0); entry (i, j) has the unit of state i's rate per unit of state j
        (e.g. (m/s^2)/rad for d y_ddot / d phi).
    B : ndarray, shape (n_x, n_u)
        d x_dot / d u at (x0, u0), per unit of each input (N m for motor torques).
    state : tuple of Signal
        Names, units and meanings of the states, in the order of the rows of A. For the plants of
        :mod:`ballbot.models` this is :data:`ballbot.models.states.STATE`: [x, y, phi, theta, psi]
        and their rates, with the sign convention of :mod:`ballbot.params` (phi > 0 tilts the top
        towards -y, theta > 0 towards +x).
    inputs : tuple of Signal
        Names, units and meanings of the inputs (columns of B).
    x0 : ndarray, shape (n_x,)
        Operating state.
    u0 : ndarray, shape (n_u,)
        Operating input.

    The arrays are read-only copies.
    """

    A: np.ndarray
    B: np.ndarray
    state: tuple[Signal, ...]
    inputs: tuple[Signal, ...]
    x0: np.ndarray
    u0: np.ndarray

    def __post_init__(self) -> None:
        nx, nu = len(self.state), len(self.inputs)
        object.__setattr__(self, "state", tuple(self.state))
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "A", _frozen(self.A, (nx, nx), "A"))
        object.__setattr__(self, "B", _frozen(self.B, (nx, nu), "B"))
        object.__setattr__(self, "x0", _frozen(self.x0, (nx,), "x0"))
        object.__setattr__(self, "u0", _frozen(self.u0, (nu,), "u0"))

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the states."""
        return tuple(s.name for s in self.state)

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the inputs."""
        return tuple(s.name for s in self.inputs)

    def state_index(self, name: str) -> int:
        """Row of a state by name; ``KeyError`` listing the names otherwise."""
        return _index(self.state_names, name, "state")

    def input_index(self, name: str) -> int:
        """Column of an input by name; ``KeyError`` listing the names otherwise."""
        return _index(self.input_names, name, "input")

    def subsystem(self, state_names: Sequence[str], input_names: Sequence[str]) -> LinearModel:
        """The block of A and B for some states and inputs, in the order given.

        Exact for a decoupled block (e.g. the y-z plane ``["y", "phi", "y_dot", "phi_dot"]``);
        otherwise the couplings to the states left out are dropped.
        """
        si = [self.state_index(n) for n in state_names]
        ui = [self.input_index(n) for n in input_names]
        return LinearModel(
            A=self.A[np.ix_(si, si)], B=self.B[np.ix_(si, ui)],
            state=tuple(self.state[i] for i in si), inputs=tuple(self.inputs[i] for i in ui),
            x0=self.x0[si], u0=self.u0[ui],
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON: matrices as nested lists, states and inputs with units."""
        def signals(sig: tuple[Signal, ...]) -> list[dict[str, str]]:
            return [{"name": s.name, "unit": s.unit, "description": s.description} for s in sig]

        return {
            "A": self.A.tolist(), "B": self.B.tolist(),
            "state": signals(self.state), "inputs": signals(self.inputs),
            "x0": self.x0.tolist(), "u0": self.u0.tolist(),
        }

    def to_ss(self) -> Any:
        """A python-control ``StateSpace`` (full state output), with the signal names."""
        import control

        nx = len(self.state)
        return control.ss(self.A, self.B, np.eye(nx), np.zeros((nx, len(self.inputs))),
                          states=list(self.state_names), inputs=list(self.input_names),
                          outputs=list(self.state_names))


def _index(names: tuple[str, ...], name: str, what: str) -> int:
    try:
        return names.index(name)
    except ValueError:
        raise KeyError(f"unknown {what} '{name}' ({what}s: {', '.join(names)})") from None


def finite_difference_jacobians(
    f: Callable[[np.ndarray, np.ndarray], np.ndarray],
    x0: np.ndarray,
    u0: np.ndarray,
    eps: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference Jacobians of f(x, u) at (x0, u0).

    Parameters
    ----------
    f : callable
        f(x, u) -> ndarray, shape (n_f,).
    x0 : ndarray, shape (n_x,)
    u0 : ndarray, shape (n_u,)
    eps : float
        Relative step: component i is perturbed by +-eps * max(1, |z_i|). The truncation error
        is O(step^2), rounding O(machine eps / step).

    Returns
    -------
    A : ndarray, shape (n_f, n_x)
        df/dx.
    B : ndarray, shape (n_f, n_u)
        df/du.
    """
    x0 = np.asarray(x0, dtype=float)
    u0 = np.asarray(u0, dtype=float)

    def jac(g: Callable[[np.ndarray], np.ndarray], z0: np.ndarray) -> np.ndarray:
        cols = []
        for i in range(z0.size):
            h = eps * max(1.0, abs(z0[i]))
            zp, zm = z0.copy(), z0.copy()
            zp[i] += h
            zm[i] -= h
            cols.append((np.asarray(g(zp), dtype=float) - np.asarray(g(zm), dtype=float))
                        / (2 * h))
        n_f = np.asarray(f(x0, u0)).size
        return np.column_stack(cols) if cols else np.zeros((n_f, 0))

    return jac(lambda x: f(x, u0), x0), jac(lambda u: f(x0, u), u0)
