"""Shared pieces of the discrete controllers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ballbot.controllers.discrete import pushes_into_limit, wrap_angle, zoh


@pytest.mark.parametrize(("a", "expected"), [(0.0, 0.0), (math.pi, -math.pi),
                                             (3 * math.pi / 2, -math.pi / 2),
                                             (-7 * math.pi / 2, math.pi / 2)])
def test_wrap_angle(a, expected):
    # Into [-pi, pi): exact multiples of 2 pi removed (rounding, 1e-12).
    assert wrap_angle(a) == pytest.approx(expected, abs=1e-12)


def test_pushes_into_limit():
    # Motor 0 clipped at +limit: a positive change pushes it further in, a negative one unwinds;
    # a change on an unclipped motor never holds the integrator.
    cmd = np.array([12.0, -3.0])
    clipped = np.array([True, False])
    assert pushes_into_limit(np.array([0.1, 0.0]), cmd, clipped)
    assert not pushes_into_limit(np.array([-0.1, 0.0]), cmd, clipped)
    assert not pushes_into_limit(np.array([0.0, -5.0]), cmd, clipped)


def test_zoh_double_integrator_closed_form():
    # x_dot = [[0, 1], [0, 0]] x + [0, 1] u held over dt: ad = [[1, dt], [0, 1]],
    # bd = [dt^2 / 2, dt] exactly (textbook closed form); expm is accurate to rounding (1e-14).
    dt = 0.015
    ad, bd = zoh(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), dt)
    np.testing.assert_allclose(ad, [[1.0, dt], [0.0, 1.0]], rtol=0, atol=1e-14)
    np.testing.assert_allclose(bd, [[dt**2 / 2], [dt]], rtol=0, atol=1e-14)


def test_zoh_scalar_pole_closed_form():
    # x_dot = a x + b u: ad = e^(a dt), bd = b (e^(a dt) - 1) / a (closed form), 1e-13 relative.
    a, b, dt = -3.0, 2.0, 0.1
    ad, bd = zoh(np.array([[a]]), np.array([[b]]), dt)
    assert ad[0, 0] == pytest.approx(math.exp(a * dt), rel=1e-13)
    assert bd[0, 0] == pytest.approx(b * math.expm1(a * dt) / a, rel=1e-13)
