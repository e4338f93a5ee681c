"""Pieces shared by the sampled controllers: zero-order-hold discretisation, angle wrapping and
the anti-windup test of the multi-loop controllers (Pham's double loop, Zhou's multi-loop)."""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg


def zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of ``x_dot = a x + b u`` over a sample ``dt``.

    Parameters
    ----------
    a : ndarray, shape (n, n)
        State matrix.
    b : ndarray, shape (n, m)
        Input matrix.
    dt : float
        Sample time [s].

    Returns
    -------
    ad, bd : ndarray, shapes (n, n) and (n, m)
        ``x[k+1] = ad x[k] + bd u[k]`` with ``u`` held over the sample: the blocks of the matrix
        exponential of ``[[a, b], [0, 0]] dt``.
    """
    n, m = a.shape[0], b.shape[1]
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = a, b
    e = scipy.linalg.expm(block * dt)
    return e[:n, :n], e[:n, n:]


def wrap_angle(a: float) -> float:
    """Angle in [-pi, pi) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def pushes_into_limit(tau_change: np.ndarray, tau_cmd: np.ndarray, clipped: np.ndarray) -> bool:
    """Whether an integrator increment would drive a clipped motor further into its limit.

    Conditional-integration anti-windup: an integrator is held for a sample when the motor
    torques it would change (``tau_change``, the torque increment its step causes) push a motor
    that is already clipped further in the direction of its clipped command.

    Parameters
    ----------
    tau_change : ndarray, shape (n,)
        Change of the motor torques that the integrator's increment would cause [N m].
    tau_cmd : ndarray, shape (n,)
        Motor torques commanded before clipping [N m].
    clipped : ndarray of bool, shape (n,)
        Which motors were clipped.
    """
    return bool(np.any(clipped & (np.sign(tau_cmd) * tau_change > 0.0)))
