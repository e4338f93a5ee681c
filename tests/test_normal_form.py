"""Olfati-Saber's normal-form condition (Lotfiani et al., section III, eq. 14-15)."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from ballbot.analysis import normal_form as nf
from ballbot.models.threed import Ballbot3D
from ballbot.robotfile import builtin_robot_names, load_robot


@functools.cache
def result_3d():
    return nf.check_normal_form("3d", "lotfiani-cmu-ballbot")


def test_3d_condition_fails_as_lotfiani_found():
    # Lotfiani sec. III: "the Ballbot system does not satisfy Eq. 14" (MAPLE). Confirmed: the
    # residual is of the size of its own terms (relative > 0.1), not rounding (tolerance 1e-9).
    r = result_3d()
    assert not r.holds
    assert r.pair == (1, 2)
    assert r.unactuated == ("phi", "theta")
    assert r.actuated == ("phi + y/r", "theta - x/r")
    assert r.max_relative_residual > 0.1
    assert r.residual is not None and "theta" in r.residual and "O(|q|^2)" in r.residual
    assert "no global change of coordinates" in r.meaning


def test_3d_first_order_term_matches_finite_difference():
    # The closed-form first-order coefficient of R_12[phi] (symbolic, then evaluated) equals
    # the slope of the numeric residual along theta at upright: central difference, 1e-6.
    r = result_3d()
    coeff = r.details["first_order_coefficients"]["q1_2"]
    ev = nf._numeric_evaluator("3d")
    values = nf.robot_parameters(load_robot("lotfiani-cmu-ballbot"))
    h = 1e-4
    rp = ev(np.array([0.0, h, 0.0, 0.0]), values)[(0, 1)][0][0]
    rm = ev(np.array([0.0, -h, 0.0, 0.0]), values)[(0, 1)][0][0]
    assert (rp - rm) / (2 * h) == pytest.approx(coeff, rel=1e-6)
    assert coeff != 0.0


def test_symbolic_and_numeric_residuals_agree():
    # Same random point, residual from SymPy vs from finite differences of g_0 (step 1e-5):
    # agree to 1e-7 relative (truncation O(h^2)).
    sym = result_3d()
    num = nf.check_normal_form("3d", "lotfiani-cmu-ballbot", evaluation="numeric",
                               closed_form=False)
    assert not num.holds
    assert num.residual_point == sym.residual_point
    assert num.residual_value == pytest.approx(sym.residual_value, rel=1e-7)


@pytest.mark.parametrize("name", builtin_robot_names())
def test_3d_fails_for_every_builtin_robot(name):
    # The closed form's first-order coefficient is positive for any physical parameters when
    # the actuator inertia vanishes; numerically the condition fails for all four robots.
    r = nf.check_normal_form("3d", name, evaluation="numeric", closed_form=False, n_points=5)
    assert not r.holds and r.max_relative_residual > 1e-2


def test_3d_with_actuated_yaw_fails():
    # Full 5-DOF model, q2 = [phi + y/r, theta - x/r, psi] (m = 3): fails too (numeric, 1e-6).
    r = nf.check_normal_form("3d-yaw", "zhou-hong-ballbot", n_points=5)
    assert not r.holds and r.max_relative_residual > 1e-2
    assert r.actuated[-1] == "psi"


@pytest.mark.parametrize("system", ["planar-xz", "planar-yz"])
def test_planar_condition_holds(system):
    # One plane, one input (m = 1): eq. (14) has no pair i != j, so it holds; M depends on the
    # tilt only and M_cs != 0 below 90 deg, so xi = q2 + int M_cc/M_cs is a global coordinate.
    r = nf.check_normal_form(system, "pham-ball-segway")
    assert r.holds
    assert r.pair is None and r.residual is None
    assert r.details["depends_only_on_q1"]
    assert r.details["M_cs_nonzero_for_abs_tilt_below_90_deg"]
    assert "integrating factor" in r.meaning


def test_two_decoupled_planes_hold():
    # The decoupled planar model with both planes (m = 2): a non-trivial case where every
    # term of eq. (14) vanishes; residual at rounding level (< 1e-12 relative).
    r = nf.check_normal_form("two-planes", "lotfiani-cmu-ballbot")
    assert r.holds
    assert r.max_relative_residual < 1e-12


def test_mass_matrix_is_the_package_model():
    # The analysed M(phi, theta, psi) is Ballbot3D's mass matrix (1e-12 relative).
    rng = np.random.default_rng(3)
    for name in ("lotfiani-cmu-ballbot", "zhou-hong-ballbot"):
        m_of = nf.mass_matrix_function(name)
        b3 = Ballbot3D(name)
        for _ in range(5):
            ang = rng.uniform(-1.0, 1.0, 3)
            x = np.r_[0.0, 0.0, ang, rng.normal(size=5)]
            np.testing.assert_allclose(m_of(*ang), b3.mass_matrix(x), rtol=1e-12,
                                       atol=1e-12 * np.abs(b3.mass_matrix(x)).max())


def test_unknown_system_is_rejected():
    with pytest.raises(ValueError, match="unknown system"):
        nf.check_normal_form("4d")
