"""Small pieces shared by the laws: angle wrap, clipping, plane rotation."""

from __future__ import annotations

import math

from ballbot.law.types import Vector

TWO_PI = 2.0 * math.pi


def wrap(a: float) -> float:
    """The angle ``a`` [rad] brought into ``[-pi, pi)``."""
    return (a + math.pi) % TWO_PI - math.pi


def clip(x: float, lo: float, hi: float) -> float:
    """``x`` limited to ``[lo, hi]`` (nan stays nan, as ``numpy.clip``)."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


def sign(x: float) -> float:
    """-1, 0 or 1 (0 for nan, as ``numpy.sign`` gives nan: both fail every ``> 0`` test)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


def rotate_to_heading(v: Vector, i: int, j: int, c: float, s: float) -> None:
    """``(v_i, v_j) <- Rz(psi)^T (v_i, v_j)`` with ``c = cos psi``, ``s = sin psi``."""
    a = v[i]
    b = v[j]
    v[i] = c * a + s * b
    v[j] = -s * a + c * b


def rotate_to_world(v: Vector, i: int, j: int, c: float, s: float) -> None:
    """``(v_i, v_j) <- Rz(psi) (v_i, v_j)``: the inverse of :func:`rotate_to_heading`."""
    a = v[i]
    b = v[j]
    v[i] = c * a - s * b
    v[j] = s * a + c * b
