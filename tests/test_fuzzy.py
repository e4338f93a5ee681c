"""The fuzzy online trajectory planner (Lotfiani et al., section IV; ballbot.controllers.fuzzy).

The paper's Fig. 5 and Table 1 are garbled in the text, so these tests check the documented
design (docs/controller-lotfiani.md): the hand-computed inference, odd symmetry, monotonicity,
the Lipschitz bound and the output bound.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ballbot.controllers.fuzzy import (
    INPUT_LABELS,
    INPUT_PEAKS,
    OUTPUT_CENTRES,
    OUTPUT_LABELS,
    RULE_TABLE,
    FuzzyPlanner,
    input_memberships,
)

UNIT = FuzzyPlanner(error_scale=1.0, rate_scale=1.0, output_limit=1.0)
finite = st.floats(min_value=-50.0, max_value=50.0, allow_nan=False)


# The sets as docs/controller-lotfiani.md defines them (triangles and shoulders): the reference
# the law's memberships (ballbot.controllers.laws.fuzzy.memberships) are checked against.
def triangular(x, a, b, c):
    """0 at ``a``, 1 at ``b``, 0 at ``c``."""
    x = np.asarray(x, dtype=float)
    return np.clip(np.minimum((x - a) / (b - a), (c - x) / (c - b)), 0.0, 1.0)


def trapezoidal(x, a, b, c, d):
    """Rises on [a, b], 1 on [b, c], falls on [c, d]; an infinite pair is a flat shoulder."""
    x = np.asarray(x, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        rise = np.ones_like(x) if math.isinf(a) else (x - a) / (b - a)
        fall = np.ones_like(x) if math.isinf(d) else (d - x) / (d - c)
    return np.where(np.isnan(x), np.nan, np.clip(np.minimum(rise, fall), 0.0, 1.0))


def documented_memberships(z):
    p = INPUT_PEAKS
    return np.stack([
        trapezoidal(z, -math.inf, -math.inf, p[0], p[1]),
        triangular(z, p[0], p[1], p[2]),
        triangular(z, p[1], p[2], p[3]),
        triangular(z, p[2], p[3], p[4]),
        trapezoidal(z, p[3], p[4], math.inf, math.inf),
    ], axis=-1)


def test_triangular_and_trapezoidal_values():
    # The reference sets of this file: 0 at the feet, 1 at the peak, linear between; shoulders
    # flat at 1.
    x = np.array([-1.0, 0.0, 0.25, 0.5, 1.0, 2.0])
    np.testing.assert_allclose(triangular(x, 0.0, 0.5, 1.0), [0, 0, 0.5, 1, 0, 0], atol=0)
    np.testing.assert_allclose(trapezoidal(x, -math.inf, -math.inf, 0.0, 0.5),
                               [1, 1, 0.5, 0, 0, 0], atol=0)
    np.testing.assert_allclose(trapezoidal(x, 0.5, 1.0, math.inf, math.inf),
                               [0, 0, 0, 0, 1, 1], atol=0)
    np.testing.assert_allclose(trapezoidal(x, 0.0, 0.5, 1.0, 2.0), [0, 0, 0.5, 1, 1, 0], atol=0)


def test_input_sets_form_a_partition_of_unity():
    # Ruspini partition: the five memberships sum to 1 everywhere (to rounding), so the
    # weighted average never divides by a small number.
    z = np.linspace(-5.0, 5.0, 20001)
    mu = input_memberships(z)
    np.testing.assert_allclose(mu.sum(axis=-1), 1.0, atol=1e-15)
    assert np.all(mu >= 0.0) and np.all(mu <= 1.0)


def test_law_memberships_equal_the_definitions():
    # The law's memberships (max(1 - |u - k|, 0) with u = 2 (clip(z) + 1)) against the
    # documented triangles and shoulders, to rounding (1e-15), on a grid that crosses every
    # corner and both shoulders; the peaks are at -1, -0.5, 0, 0.5, 1.
    np.testing.assert_array_equal(INPUT_PEAKS, [-1.0, -0.5, 0.0, 0.5, 1.0])
    z = np.concatenate([np.linspace(-3.0, 3.0, 60001), [-1e12, 1e12, -np.inf, np.inf]])
    np.testing.assert_allclose(input_memberships(z), documented_memberships(z), atol=1e-15)
    assert np.all(np.isnan(input_memberships(np.nan)))


def test_hand_computed_inference():
    # e/E = 0.3, e_dot/D = -0.6 (E = D = 1, output limit 1):
    #   error: Z = 1 - 0.3/0.5 = 0.4, PS = 0.3/0.5 = 0.6
    #   rate:  NB = (-0.5 - (-0.6))/0.5 = 0.2, NS = (-0.6 - (-1))/0.5 = 0.8
    #   rules (index sum -> output set): (Z, NB) -> NM: 0.4*0.2 = 0.08
    #                                    (Z, NS) -> NS: 0.4*0.8 = 0.32
    #                                    (PS, NB) -> NS: 0.6*0.2 = 0.12
    #                                    (PS, NS) -> Z: 0.6*0.8 = 0.48     (sum 1.00)
    #   peaks: NM = -sin(pi/4) = -0.707107, NS = -sin(pi/8) = -0.382683, Z = 0
    #   output = 0.08 * (-0.707107) + 0.44 * (-0.382683) + 0 = -0.056569 - 0.168381 = -0.224950
    expected = 0.08 * -math.sin(math.pi / 4) + 0.44 * -math.sin(math.pi / 8)
    assert expected == pytest.approx(-0.224950, abs=1e-6)
    assert float(UNIT(0.3, -0.6)) == pytest.approx(expected, rel=1e-14)
    # The scales act only through e/E, e_dot/D, and the limit multiplies the output.
    scaled = FuzzyPlanner(error_scale=2.0, rate_scale=4.0, output_limit=0.2)
    assert float(scaled(0.6, -2.4)) == pytest.approx(0.2 * expected, rel=1e-14)


def test_rule_table_is_the_documented_pd_table():
    # Output index = error index + rate index (docs/controller-lotfiani.md, Table 1 redesigned).
    table = UNIT.rule_table()
    assert table[0][0] == "NVB" and table[4][4] == "PVB"
    assert all(table[i][4 - i] == "Z" for i in range(5))
    assert table[2][2] == "Z" and table[3][2] == "PS" and table[4][2] == "PM"
    assert RULE_TABLE.shape == (5, 5) and len(INPUT_LABELS) == 5 and len(OUTPUT_LABELS) == 9
    # Saturated inputs conclude a single rule: the output is that rule's peak.
    for i, a in enumerate((-1.0, -0.5, 0.0, 0.5, 1.0)):
        for j, b in enumerate((-1.0, -0.5, 0.0, 0.5, 1.0)):
            assert float(UNIT(a, b)) == pytest.approx(OUTPUT_CENTRES[i + j], abs=1e-15)


@settings(max_examples=200, deadline=None)
@given(finite, finite)
def test_odd_symmetry(e, e_dot):
    # F(-e, -e_dot) = -F(e, e_dot): the sets and the peaks are symmetric (to rounding).
    assert float(UNIT(-e, -e_dot)) == pytest.approx(-float(UNIT(e, e_dot)), abs=1e-15)


@settings(max_examples=200, deadline=None)
@given(finite, finite, st.floats(min_value=0.0, max_value=5.0))
def test_monotone_in_each_input(e, e_dot, step):
    # The peaks increase with the rule index, so F is non-decreasing in each input.
    p = FuzzyPlanner(error_scale=2.0, rate_scale=0.5, output_limit=0.3)
    f = float(p(e, e_dot))
    assert float(p(e + step, e_dot)) >= f - 1e-15
    assert float(p(e, e_dot + step)) >= f - 1e-15


def test_lipschitz_bound_on_a_grid():
    # |dF/de| <= 2 sin(pi/8) limit / E and |dF/de_dot| <= 2 sin(pi/8) limit / D (module
    # docstring): checked on neighbouring grid points inside and beyond the universe, with a
    # relative slack of 1e-9 for rounding.
    p = FuzzyPlanner(error_scale=3.0, rate_scale=0.7, output_limit=0.25)
    le, ld = p.lipschitz_constants
    assert le == pytest.approx(2 * math.sin(math.pi / 8) * 0.25 / 3.0, rel=1e-15)
    e = np.linspace(-2.0 * 3.0, 2.0 * 3.0, 241)
    d = np.linspace(-2.0 * 0.7, 2.0 * 0.7, 201)
    F = p(e[:, None], d[None, :])
    de, dd = e[1] - e[0], d[1] - d[0]
    assert np.max(np.abs(np.diff(F, axis=0))) <= le * de * (1 + 1e-9)
    assert np.max(np.abs(np.diff(F, axis=1))) <= ld * dd * (1 + 1e-9)
    # The bound is attained at the origin (the small-signal PD gains).
    h = 1e-6
    assert float(p(h, 0.0) - p(-h, 0.0)) / (2 * h) == pytest.approx(le, rel=1e-9)
    assert float(p(0.0, h) - p(0.0, -h)) / (2 * h) == pytest.approx(ld, rel=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.floats(allow_nan=False), st.floats(allow_nan=False))
def test_output_bounded_for_any_input(e, e_dot):
    # Every peak is within +-output_limit and the weights are a convex combination.
    p = FuzzyPlanner(error_scale=1.5, rate_scale=2.5, output_limit=0.12)
    out = float(p(e, e_dot))
    assert -0.12 <= out <= 0.12


def test_output_reaches_the_limits_when_both_inputs_saturate():
    p = FuzzyPlanner()
    assert float(p(1e9, 1e9)) == p.output_limit
    assert float(p(-np.inf, -np.inf)) == -p.output_limit
    assert float(p(1e9, -1e9)) == 0.0  # PB error, NB rate: the PD braking rule gives Z


def test_nan_propagates_and_shapes_broadcast():
    assert np.isnan(UNIT(np.nan, 0.0))
    out = UNIT(np.zeros((3, 1)), np.zeros((1, 4)))
    assert out.shape == (3, 4) and np.all(out == 0.0)


@pytest.mark.parametrize("kwargs", [{"error_scale": 0.0}, {"rate_scale": -1.0},
                                    {"output_limit": 2.0}, {"output_limit": math.nan}])
def test_invalid_settings_raise(kwargs):
    with pytest.raises(ValueError):
        FuzzyPlanner(**kwargs)


def test_to_dict_lists_sets_and_rules():
    d = FuzzyPlanner().to_dict()
    assert d["output_sets"] == list(OUTPUT_LABELS)
    assert len(d["output_peaks_rad"]) == 9
    assert d["rule_table_rows_error_cols_rate"][0][0] == "NVB"
