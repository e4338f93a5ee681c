"""Zhou & Hong's closed-form linear subsystems: printed, corrected (errata B8-B10), ours."""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np
import pytest

from ballbot.models import zhou_reference as zr
from ballbot.models.threed import Ballbot3D
from ballbot.robotfile import load_robot

ROBOT = "zhou-hong-ballbot"


@functools.cache
def params() -> zr.ZhouParameters:
    return zr.zhou_parameters(load_robot(ROBOT))


@functools.cache
def ours_3d():
    plant = Ballbot3D(ROBOT)
    return plant.linearize(), plant.mass_matrix(np.zeros(10))


def test_table1_symbols():
    # Table 1 (with errata B11: I_xx, I_yy, I_zz, I_R, l) through the robot file.
    p = params()
    assert (p.r, p.r_R, p.m_R, p.m_b, p.m_B) == (0.13, 0.06, 0.5, 33.1, 45.0)
    assert (p.I_xx, p.I_yy, p.I_zz, p.I_R, p.l) == (10.8, 10.8, 2.7, 0.0018, 0.6)


def test_printed_formulas_are_the_published_model():
    # errata B9: the printed a, b (with vartheta) are self-consistent, i.e. equal to the B8 closed
    # forms with the two m_B terms deleted; b_8 is the same in both models. 1e-12 relative.
    p = params()
    printed = zr.printed_coefficients(p)
    published = zr.corrected_coefficients(p, com_offset=False)
    for key, value in published.items():
        if key in printed:
            assert printed[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
    corrected = zr.corrected_coefficients(p)
    for j in (1, 2, 3):
        assert printed[f"b_8_{j}"] == pytest.approx(corrected[f"b_8_{j}"], rel=1e-12)
    # vartheta(I) = 80 (r_R / r)^2 D of the published model.
    assert printed["vartheta_xx"] == pytest.approx(
        80 * (p.r_R / p.r) ** 2 * published["D_x"], rel=1e-12)


def test_printed_differ_by_errata_b8():
    # errata B8: with Table 1 a_9,1 changes by two orders of magnitude (x101 here), a_6,1 by a
    # factor 0.567, M_pt by x178 (the m_B r l term). Ratios to 3 significant digits.
    p = params()
    pr, co = zr.printed_coefficients(p), zr.corrected_coefficients(p)
    pub = zr.corrected_coefficients(p, com_offset=False)
    assert co["a_9_1"] / pr["a_9_1"] == pytest.approx(101.0, rel=5e-3)
    assert abs(co["a_9_1"] / pr["a_9_1"]) > 50
    assert co["a_6_1"] / pr["a_6_1"] == pytest.approx(0.567, rel=2e-3)
    assert co["M_pt"] / pub["M_pt"] == pytest.approx(178.0, rel=5e-3)
    assert co["M_pp_x"] - pub["M_pp_x"] == pytest.approx(p.m_B * p.l**2, rel=1e-12)
    assert co["M_pt"] - pub["M_pt"] == pytest.approx(p.m_B * p.r * p.l, rel=1e-12)


def test_corrected_lumped_equals_ballbot3d():
    # With m_R = 0 (wheel masses inside m_B, as the package models them) the corrected closed
    # forms are the package's linearisation: every row equal to 1e-9 relative.
    lin, mass = ours_3d()
    rows = zr.coefficient_table(ROBOT, lin, mass_matrix=mass)
    assert len(rows) == 25
    for row in rows:
        assert row.must_match
        assert row.corrected_lumped == pytest.approx(row.ours, rel=1e-9), row.name
        assert row.verdicts.startswith("m_R = 0: = ours")


def test_mass_terms_recovered_from_the_linear_model():
    # M recovered from A and B alone equals the plant's mass matrix route (1e-9 relative).
    lin, mass = ours_3d()
    a = zr.ours_from_linear_model(load_robot(ROBOT), lin)
    b = zr.ours_from_linear_model(load_robot(ROBOT), lin, mass)
    for key in ("M_tt", "M_pp_x", "M_pt", "M_pp_y", "M_tt_y", "M_pt_y", "M_zz", "D_x"):
        assert a[key] == pytest.approx(b[key], rel=1e-9), key


def test_corrected_lumped_equals_nonholonomic_model():
    # The same against Lotfiani's formulation, linearised by central differences (1e-6).
    from ballbot.models.nonholonomic import NonholonomicBallbot

    lin = NonholonomicBallbot(ROBOT).linearize()
    ours = zr.ours_from_linear_model(load_robot(ROBOT), lin)
    lumped = zr.corrected_coefficients(replace(params(), m_R=0.0))
    for key, value in ours.items():
        zhou_key = key.removesuffix("_y") if key.startswith(("M_tt", "M_pt")) else key
        assert value == pytest.approx(lumped[zhou_key], rel=1e-6), key


def test_table1_wheel_mass_is_a_modelling_difference():
    # Zhou's m_R = 0.5 kg per wheel at r + r_R, counted on top of m_B (which Table 1 says
    # includes the wheels), changes the coefficients by 0.1 % to 2 %: not an error, a choice.
    lin, mass = ours_3d()
    for row in zr.coefficient_table(ROBOT, lin, mass_matrix=mass):
        rel = abs(row.corrected - row.ours) / abs(row.ours)
        assert 1e-3 < rel < 2e-2, row.name
        assert "modelling choice" in row.verdicts


def test_subsystems_equal_our_blocks():
    # Zhou's A_x, B_x on [phi_x, theta_x, rates] with y = -r theta_x, and A_y, B_y on
    # [phi_y, theta_y, rates] with x = r theta_y, are our decoupled blocks (1e-9 relative).
    lin, _ = ours_3d()
    r = params().r
    sub = zr.subsystems(zr.corrected_coefficients(replace(params(), m_R=0.0)))
    for plane, names, sign in (("x", ["phi", "y", "phi_dot", "y_dot"], -1.0),
                               ("y", ["theta", "x", "theta_dot", "x_dot"], 1.0)):
        blk = lin.subsystem(names, ["tau_1", "tau_2", "tau_3"])
        t = np.diag([1.0, sign / r, 1.0, sign / r])        # Zhou's state = t @ ours
        a_z, b_z = sub[plane]
        np.testing.assert_allclose(t @ blk.A @ np.linalg.inv(t), a_z, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(t @ blk.B, b_z, rtol=1e-9, atol=1e-12)
    blk = lin.subsystem(["psi", "psi_dot"], ["tau_1", "tau_2", "tau_3"])
    np.testing.assert_allclose(blk.B, sub["z"][1], rtol=1e-9, atol=1e-12)


def test_other_robots_are_refused():
    # The closed forms hold for three wheels at 45 deg zenith only (Pham's are at 65.5 deg).
    with pytest.raises(ValueError, match="45 deg"):
        zr.zhou_parameters(load_robot("pham-ball-segway"))
    with pytest.raises(ValueError, match="three omniwheels"):
        zr.zhou_parameters(load_robot("lotfiani-cmu-ballbot"))


def test_markdown_table():
    lin, mass = ours_3d()
    text = zr.table_markdown(zr.coefficient_table(ROBOT, lin, mass_matrix=mass))
    assert text.count("\n") == 26 and "a_9_1" in text
