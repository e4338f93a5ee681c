"""Bonci's 14-state linear model (eq. 31-34) against our linearisation and errata A7-A14."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ballbot.models import bonci_reference as br
from ballbot.robotfile import load_robot

# Robots that fit Bonci's assumptions (three omniwheels at 0/120/240 deg, I_x = I_y).
FITTING = ["bonci-ballbot", "zhou-hong-ballbot"]
MODELS = ["newton-euler", "3d"]


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("name", FITTING)
def test_corrected_coefficients_equal_numeric_linearisation(name, model):
    # errata A7-A12 corrected closed forms vs our exact Jacobians at the upright rest state
    # with the wheel inertia set to zero (Bonci has none): 1e-6 relative.
    robot = load_robot(name)
    prm = br.BonciParameters.from_robot(robot)
    a10, b10 = br.linearization_without_wheel_inertia(robot, model)
    ours = br.coefficients_from_linearization(a10, b10, prm.R_b)
    for key, value in br.coefficients(prm, "corrected").items():
        assert ours[key] == pytest.approx(value, rel=1e-6), key
    # The whole 14-state model, entry by entry (1e-6 relative to the largest entry).
    a14, b14 = br.to_bonci_coordinates(a10, b10, prm.R_b)
    a_c, b_c = br.state_space(prm, "corrected")
    np.testing.assert_allclose(a14, a_c, rtol=1e-6, atol=1e-6 * np.abs(a_c).max())
    np.testing.assert_allclose(b14, b_c, rtol=1e-6, atol=1e-6 * np.abs(b_c).max())
    # Our model's own redundancies: both tilt planes share a, the ball rows are R_b apart.
    assert a10[8, 3] == pytest.approx(a10[7, 2], rel=1e-12)
    assert a10[5, 3] == pytest.approx(-a10[6, 2], rel=1e-12)


def test_bonci_table_i_values():
    # Hand values with Table I (m_b 0.65, m_p 5.045, R_b 0.12, R_w 0.053, l 0.41, I_b 0.005,
    # I_p 0.47, alpha 40 deg) and the robot file's I_pz = 0.0494: D = 0.05307196622 kg^2 m^4,
    # corrected a = 33.2666 1/s^2, printed a = 6.49992 1/s^2 (errata A7: "much smaller").
    prm = br.BonciParameters.from_robot(load_robot("bonci-ballbot"))
    assert prm.D == pytest.approx(0.05307196622, rel=1e-10)
    c, p = br.coefficients(prm, "corrected"), br.coefficients(prm, "printed")
    assert c["a"] == pytest.approx(33.2666, rel=1e-5)
    assert p["a"] == pytest.approx(6.49992, rel=1e-5)


@pytest.mark.parametrize("name", FITTING)
def test_printed_a_denominator_differs_as_errata_a7_says(name):
    # errata A7: printed a has I_p [I_p + R_b^2 (m_b + m_p)] where D has I_p [I_b + ...]; the
    # two a's differ exactly by the ratio of the denominators (1e-12), while a~ (which prints
    # the right D) is unchanged.
    prm = br.BonciParameters.from_robot(load_robot(name))
    c, p = br.coefficients(prm, "corrected"), br.coefficients(prm, "printed")
    d_printed = (prm.I_p * (prm.I_p + prm.R_b**2 * (prm.m_b + prm.m_p))
                 + prm.l**2 * prm.m_p * (prm.I_b + prm.R_b**2 * prm.m_b))
    assert p["a"] / c["a"] == pytest.approx(prm.D / d_printed, rel=1e-12)
    assert abs(p["a"] / c["a"] - 1.0) > 0.1
    assert p["a_tilde"] == c["a_tilde"]
    assert p["b"] == c["b"]


def test_errata_a8_is_an_i_for_l_misreading():
    # errata A8: b~ = -R_b cos(alpha) [I_p + m_p l (l + R_b)] / (R_w D). Read as "I_p" the
    # printed glyph gives a different (and dimensionally wrong) value; read as "l" it is the
    # corrected form, which our linearisation reproduces (see above). 1e-12.
    prm = br.BonciParameters.from_robot(load_robot("bonci-ballbot"))
    k, ca = prm.R_b / prm.R_w, math.cos(prm.alpha)
    read_as_l = -k * ca * (prm.I_p + prm.m_p * prm.l * (prm.l + prm.R_b)) / prm.D
    assert br.coefficients(prm, "corrected")["b_tilde"] == pytest.approx(read_as_l, rel=1e-12)
    assert br.coefficients(prm, "printed")["b_tilde"] != pytest.approx(read_as_l, rel=1e-3)


@pytest.mark.parametrize("model", MODELS)
def test_coefficient_table_verdicts(model):
    # Every corrected entry matches our linearisation (1e-6); the printed ones that errata
    # A7-A12 correct do not, the others (a~, a^, b, b-, b_{4,2}) do.
    rows = br.coefficient_table(load_robot("bonci-ballbot"), model=model)
    assert all(r.verdict.endswith("corrected ok") for r in rows)
    printed_ok = {r.name for r in rows if r.verdict.startswith("printed ok")}
    assert printed_ok == {"a~ = a_{8,1} = a_{10,3}", "a^ = a_{12,3} = -a_{14,1}", "b = b_{2,1}",
                          "b- = b_{6,1}", "b_{4,2}"}
    assert len(rows) == 14
    table = br.format_table(rows)
    assert table.count("\n") == len(rows) + 1


@pytest.mark.parametrize("name", FITTING)
def test_controllability_rank_10_and_observability_rank_14(name):
    # Bonci: the 14-state model is not controllable (true: rank 10) and not observable with
    # C = I_14 (false, errata A14: rank 14). Ranks by SVD at 1e-9 * sigma_max of the
    # time-scaled Kalman matrices; the gap around the tolerance is wide (> 1e3 each side).
    prm = br.BonciParameters.from_robot(load_robot(name))
    for variant in ("corrected", "printed"):
        a, b = br.state_space(prm, variant)
        rank, s = br.numerical_rank(br.controllability_matrix(a, b))
        assert rank == 10
        assert s[9] > 1e3 * br.RANK_TOL * s[0] and s[10] < 1e-3 * br.RANK_TOL * s[0]
        assert br.numerical_rank(br.observability_matrix(a, np.eye(14)))[0] == 14
    report = br.rank_report(load_robot(name), model="newton-euler")
    assert report["ours"] == {"controllability_rank": 10, "observability_rank": 14}
    assert report["ours_10"] == 10   # our 10-state model is controllable
    assert report["bonci_10"] == 10  # Bonci's first ten states: his "10x10 system"


@pytest.mark.parametrize("name", FITTING)
def test_uncontrollable_directions_are_the_rolling_redundancies(name):
    # errata A14: x_b - R_b theta_b, u_b - R_b q_b, y_b + R_b phi_b, v_b + R_b p_b annihilate
    # the controllability matrix of the corrected model and of ours in Bonci's coordinates
    # (1e-12 of its norm): they are the rolling kinematics. The printed model is also of rank
    # 10 (any coefficients give 10: five reachable rate directions, each with its angle), but
    # its null space is not these combinations - it breaks u_b = R_b q_b.
    robot = load_robot(name)
    prm = br.BonciParameters.from_robot(robot)
    null = br.uncontrollable_directions(prm.R_b)
    a10, b10 = br.linearization_without_wheel_inertia(robot, "newton-euler")
    for a, b in (br.state_space(prm, "corrected"), br.to_bonci_coordinates(a10, b10, prm.R_b)):
        ctrb = br.controllability_matrix(a, b)
        assert np.abs(null @ ctrb).max() < 1e-12 * np.abs(ctrb).max()
    ctrb = br.controllability_matrix(*br.state_space(prm, "printed"))
    assert np.abs(null @ ctrb).max() > 1e-3 * np.abs(ctrb).max()


def test_embedding_maps_rolling_states_consistently():
    # X = T x satisfies the rolling redundancies exactly, and Bonci's kinematic rows of
    # to_bonci_coordinates reproduce T x_dot on rolling states (1e-12).
    r = 0.12
    t = br.embedding(r)
    rng = np.random.default_rng(0)
    x = rng.normal(size=10)
    assert np.abs(br.uncontrollable_directions(r) @ (t @ x)).max() < 1e-12
    a10 = np.zeros((10, 10))
    a10[:5, 5:] = np.eye(5)
    a14, _ = br.to_bonci_coordinates(a10, np.zeros((10, 3)), r)
    np.testing.assert_allclose(a14 @ (t @ x), t @ (a10 @ x), atol=1e-12)


def test_from_robot_rejects_robots_outside_bonci_assumptions():
    with pytest.raises(ValueError, match="I_x = I_y"):
        br.BonciParameters.from_robot(load_robot("pham-ball-segway"))
    with pytest.raises(ValueError, match="omniwheels"):
        br.BonciParameters.from_robot(load_robot("lotfiani-cmu-ballbot"))
    with pytest.raises(ValueError, match="variant"):
        br.coefficients(br.BonciParameters.from_robot(load_robot("bonci-ballbot")), "typo")
