"""Kalman rank, PBH modes and Gramians (ballbot.analysis.controllability)."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from ballbot.analysis.controllability import (
    controllability_gramian,
    controllability_report,
    ctrb,
    format_combination,
    gram,
    numerical_rank,
    observability_gramian,
    observability_report,
    obsv,
    readable_basis,
)
from ballbot.analysis.linearize import LinearModel
from ballbot.models.states import Signal

# --------------------------------------------------------------------------------------------
# Bonci's linearised 14-state model (eq. 31-34 with errata A2, A7-A12), Table I parameters.

BONCI_STATES = ("phi", "p", "theta", "q", "psi", "r", "phi_b", "p_b", "theta_b", "q_b",
                "x_b", "u_b", "y_b", "v_b")


def bonci_linear_model(
    m_b: float = 0.65, R_b: float = 0.12, I_b: float = 0.005, m_p: float = 5.045,
    I_p: float = 0.47, l_p: float = 0.41, R_w: float = 0.053, alpha_deg: float = 40.0,
    I_pz: float = 0.0494, g: float = 9.81,
) -> tuple[np.ndarray, np.ndarray]:
    """A (14, 14), B (14, 3) of Bonci's eq. (32)-(34), corrected per errata A7-A12.

    I_pz is not in the paper (errata A13); the robot file's estimate is used.
    """
    alpha = np.radians(alpha_deg)
    D = I_p * (I_b + R_b**2 * (m_b + m_p)) + l_p**2 * m_p * (I_b + R_b**2 * m_b)  # errata A7
    a = g * l_p * m_p * (I_b + R_b**2 * (m_b + m_p)) / D
    a_t = -g * l_p * m_p * (R_b * m_p * l_p) / D
    a_h = R_b * a_t
    b = R_b * np.cos(alpha) * (I_b + R_b**2 * (m_b + m_p) + R_b * l_p * m_p) / (R_w * D)
    b_bar = -R_b * np.sin(alpha) / (R_w * I_pz)
    b_t = -R_b * np.cos(alpha) * (I_p + m_p * l_p * (l_p + R_b)) / (R_w * D)  # errata A8
    b_h = R_b * b_t  # errata A10
    ix = {name: i for i, name in enumerate(BONCI_STATES)}
    A = np.zeros((14, 14))
    B = np.zeros((14, 3))
    for pos, vel in [("phi", "p"), ("theta", "q"), ("psi", "r"), ("phi_b", "p_b"),
                     ("theta_b", "q_b"), ("x_b", "u_b"), ("y_b", "v_b")]:
        A[ix[pos], ix[vel]] = 1.0
    A[ix["p"], ix["phi"]] = A[ix["q"], ix["theta"]] = a
    A[ix["p_b"], ix["phi"]] = A[ix["q_b"], ix["theta"]] = a_t
    A[ix["u_b"], ix["theta"]] = a_h
    A[ix["v_b"], ix["phi"]] = -a_h
    s = np.sqrt(3.0) / 2.0
    v1, v2, v3 = np.array([1.0, -0.5, -0.5]), np.array([0.0, s, -s]), np.ones(3)
    B[ix["p"]], B[ix["q"]], B[ix["r"]] = b * v1, b * v2, b_bar * v3  # errata A9
    B[ix["p_b"]], B[ix["q_b"]] = b_t * v1, b_t * v2  # errata A11
    B[ix["u_b"]], B[ix["v_b"]] = b_h * v2, -b_h * v1  # errata A12
    return A, B


def random_system(rng: np.random.Generator, n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    return rng.normal(size=(n, n)), rng.normal(size=(n, m))


# --------------------------------------------------------------------------------------------
# Kalman matrices against python-control


@pytest.mark.parametrize("seed", range(20))
def test_ctrb_obsv_match_python_control(seed):
    rng = np.random.default_rng(seed)
    n, m, p = rng.integers(1, 8), rng.integers(1, 4), rng.integers(1, 4)
    A, B = random_system(rng, n, m)
    C = rng.normal(size=(p, n))
    for mine, theirs in [(ctrb(A, B), control.ctrb(A, B)), (obsv(A, C), control.obsv(A, C))]:
        assert mine.shape == theirs.shape
        np.testing.assert_allclose(mine, theirs, rtol=1e-10, atol=1e-10 * np.abs(theirs).max())


def test_ctrb_obsv_horizon_argument():
    rng = np.random.default_rng(3)
    A, B = random_system(rng, 5, 2)
    C = rng.normal(size=(2, 5))
    np.testing.assert_allclose(ctrb(A, B, t=3), control.ctrb(A, B, t=3), rtol=1e-12)
    np.testing.assert_allclose(obsv(A, C, t=2), control.obsv(A, C, t=2), rtol=1e-12)
    # 1-D B is one input (a column), 1-D C one output (a row)
    assert ctrb(A, B[:, 0]).shape == (5, 5)
    assert obsv(A, C[0]).shape == (5, 5)


def test_bad_shapes_are_value_errors():
    with pytest.raises(ValueError, match="square"):
        ctrb(np.zeros((2, 3)), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="rows"):
        ctrb(np.eye(2), np.zeros((3, 1)))
    with pytest.raises(ValueError, match="columns"):
        obsv(np.eye(2), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="B is required"):
        controllability_report(np.eye(2))


def test_numerical_rank_rule_is_numpys():
    rng = np.random.default_rng(0)
    for _ in range(20):
        M = rng.normal(size=(6, 3)) @ rng.normal(size=(3, 7))  # rank 3
        rank, sv, tol = numerical_rank(M)
        assert rank == np.linalg.matrix_rank(M) == 3
        assert tol == pytest.approx(7 * np.finfo(float).eps * sv[0])
        np.testing.assert_allclose(sv, np.linalg.svd(M, compute_uv=False))
    # an explicit tolerance is used as given
    assert numerical_rank(np.diag([1.0, 1e-3, 1e-9]), tol=1e-6)[0] == 2
    assert numerical_rank(np.zeros((3, 3)))[0] == 0


def test_random_systems_are_controllable_with_consistent_report():
    rng = np.random.default_rng(7)
    for _ in range(20):
        A, B = random_system(rng, 6, 1)
        r = controllability_report(A, B)
        assert r.full_rank and r.rank == 6 and r.modes == () and r.consistent
        assert r.rank == np.linalg.matrix_rank(control.ctrb(A, B))


# --------------------------------------------------------------------------------------------
# PBH modes


def test_textbook_uncontrollable_mode():
    # A = [[0, 1], [-2, -3]] (eigenvalues -1, -2), b = [1, -1]: b is the eigenvector of -1, so
    # the mode at -2 is uncontrollable; its left eigenvector is w = [1, 1].
    A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    r = controllability_report(A, [1.0, -1.0], names=["x1", "x2"])
    assert r.rank == 1 and r.deficiency == 1 and r.consistent
    (mode,) = r.modes
    assert mode.eigenvalue == pytest.approx(-2.0)
    assert mode.multiplicity == mode.geometric_multiplicity == 1
    assert mode.eigenvector_combinations == ("x1 + x2",)
    assert mode.combinations == ("x1 + x2",)
    w = mode.eigenvectors[:, 0]
    np.testing.assert_allclose(w @ A, -2.0 * w, atol=1e-14)
    assert "x1 + x2" in str(r)


def test_textbook_unobservable_mode():
    # dual: c = [1, 1] cannot see the eigenvector [1, -1] of -1
    A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    r = observability_report(A, [1.0, 1.0], names=["x1", "x2"])
    assert r.kind == "observability" and r.rank == 1
    (mode,) = r.modes
    assert mode.eigenvalue == pytest.approx(-1.0)
    assert mode.combinations == ("x1 - x2",)
    v = mode.eigenvectors[:, 0]
    np.testing.assert_allclose(A @ v, -v, atol=1e-14)


def test_two_mass_spring_chain_is_controllable_from_one_force():
    # m1 - k - m2 on a frictionless line, force on m1; states [x1, x2, v1, v2]
    m1, m2, k = 1.0, 2.0, 5.0
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    A[2, :2] = [-k / m1, k / m1]
    A[3, :2] = [k / m2, -k / m2]
    B = np.array([0.0, 0.0, 1.0 / m1, 0.0])
    names = ["x1", "x2", "v1", "v2"]
    assert controllability_report(A, B, names=names).rank == 4
    # measuring the spring's stretch only cannot see the rigid translation (a Jordan block at 0)
    r = observability_report(A, [1.0, -1.0, 0.0, 0.0], names=names)
    assert r.rank == 2 and r.consistent
    (mode,) = r.modes
    assert mode.eigenvalue == 0 and mode.multiplicity == 2 and mode.geometric_multiplicity == 1
    assert mode.eigenvector_combinations == ("x1 + x2",)
    assert set(mode.combinations) == {"x1 + x2", "v1 + v2"}


def test_two_identical_oscillators_driven_alike_lose_the_antisymmetric_mode():
    # two identical masses on springs, one common force: rank 2 of 4; the complex pair +-2j of
    # the difference x1 - x2 is uncontrollable.
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    A[2, 0] = A[3, 1] = -4.0
    r = controllability_report(A, [0.0, 0.0, 1.0, 1.0], names=["x1", "x2", "v1", "v2"])
    assert r.rank == 2 and r.consistent
    (mode,) = r.modes
    assert mode.is_complex
    assert mode.eigenvalue == pytest.approx(2.0j)
    assert mode.multiplicity == 1 and mode.dimension == 2
    assert set(mode.combinations) == {"x1 - x2", "v1 - v2"}


def test_rolling_ball_redundant_angle_and_position():
    # theta_b_dot = w, x_b_dot = R w (w the input): x_b - R theta_b never moves
    R = 0.12
    r = controllability_report(np.zeros((2, 2)), [1.0, R], names=["theta_b", "x_b"])
    assert r.rank == 1
    (mode,) = r.modes
    assert mode.eigenvalue == 0
    assert mode.combinations == ("x_b - 0.12 theta_b",)


def test_rolling_ball_second_order_names_position_combination():
    # [theta_b, omega_b, x_b, v_b], torque u: omega_b_dot = u / I, v_b_dot = R u / I. PBH's
    # eigenvector is the velocity combination; the position combination is a generalised one.
    R, inertia = 0.12, 0.005
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    B = np.array([0.0, 1.0 / inertia, 0.0, R / inertia])
    r = controllability_report(A, B, names=["theta_b", "omega_b", "x_b", "v_b"])
    assert r.rank == 2 and r.consistent
    (mode,) = r.modes
    assert mode.multiplicity == 2 and mode.geometric_multiplicity == 1
    assert mode.eigenvector_combinations == ("v_b - 0.12 omega_b",)
    assert set(mode.combinations) == {"x_b - 0.12 theta_b", "v_b - 0.12 omega_b"}


def test_bonci_rank_claims_errata_a14():
    """Bonci, Sec. VIII: ctrb of the 14-state model is rank-deficient (rank 10, errata A14: the
    four zero modes x_b - R_b theta_b, u_b - R_b q_b, y_b + R_b phi_b, v_b + R_b p_b); with
    C = I_14 the model is observable (rank 14), contrary to the printed claim; the 10-state
    model without the ball translation is controllable."""
    A, B = bonci_linear_model()
    r = controllability_report(A, B, names=BONCI_STATES)
    assert r.rank == 10 and r.deficiency == 4 and r.consistent
    (mode,) = r.modes
    assert mode.eigenvalue == 0
    assert mode.multiplicity == 4 and mode.geometric_multiplicity == 2
    assert set(mode.combinations) == {
        "x_b - 0.12 theta_b", "u_b - 0.12 q_b", "y_b + 0.12 phi_b", "v_b + 0.12 p_b"}
    assert set(mode.eigenvector_combinations) == {"u_b - 0.12 q_b", "v_b + 0.12 p_b"}
    # each combination is a left null vector of ctrb
    np.testing.assert_allclose(mode.subspace.T @ ctrb(A, B), 0.0,
                               atol=1e-12 * np.abs(ctrb(A, B)).max())

    o = observability_report(A, np.eye(14), names=BONCI_STATES)
    assert o.full_rank and o.rank == 14

    keep = list(range(10))
    assert controllability_report(A[np.ix_(keep, keep)], B[keep]).rank == 10


@pytest.mark.parametrize("seed", range(5))
def test_bonci_report_survives_an_orthogonal_change_of_state(seed):
    A, B = bonci_linear_model()
    Q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(14, 14)))
    r = controllability_report(Q.T @ A @ Q, Q.T @ B)
    assert r.rank == 10 and r.consistent
    (mode,) = r.modes
    assert abs(mode.eigenvalue) < 1e-12
    assert (mode.multiplicity, mode.geometric_multiplicity) == (4, 2)
    # the uncontrollable combinations are the same subspace, in the new coordinates
    A0, B0 = bonci_linear_model()
    w0 = controllability_report(A0, B0).modes[0].subspace
    w = Q @ mode.subspace
    assert np.linalg.matrix_rank(np.hstack([w0, w]), tol=1e-8) == 4


@settings(max_examples=30, deadline=None)
@given(n_c=st.integers(1, 5), n_u=st.integers(1, 3), m=st.integers(1, 2),
       seed=st.integers(0, 2**32 - 1))
def test_kalman_decomposition_is_found(n_c, n_u, m, seed):
    # A controllable block, an uncontrollable one feeding it, scrambled by an orthogonal
    # change: the report's modes are the uncontrollable block's eigenvalues and account for the
    # whole deficiency (modal_rank). The SVD rank of ctrb itself can be marginal here: an
    # exactly zero singular value is computed as a few eps * sigma_max, the size of the
    # default tolerance; the report then says it is not consistent.
    rng = np.random.default_rng(seed)
    n = n_c + n_u
    A = np.zeros((n, n))
    A[:n_c, :n_c] = rng.normal(size=(n_c, n_c))
    A[:n_c, n_c:] = rng.normal(size=(n_c, n_u))
    A[n_c:, n_c:] = rng.normal(size=(n_u, n_u))
    B = np.zeros((n, m))
    B[:n_c] = rng.normal(size=(n_c, m))
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    r = controllability_report(Q.T @ A @ Q, Q.T @ B)
    assert r.modal_rank == n_c
    assert r.consistent == (r.rank == n_c)
    expected = np.linalg.eigvals(A[n_c:, n_c:])
    found = [m_.eigenvalue for m_ in r.modes for _ in range(m_.multiplicity)]
    found += [m_.eigenvalue.conjugate() for m_ in r.modes if m_.is_complex
              for _ in range(m_.multiplicity)]
    assert len(found) == n_u
    for lam in expected:
        assert min(abs(lam - f) for f in found) < 1e-6 * max(1.0, abs(lam))


def test_report_from_a_linear_model_and_a_state_space():
    R = 0.12
    model = LinearModel(
        A=np.zeros((2, 2)), B=np.array([[1.0], [R]]),
        state=(Signal("theta_b", "rad", "ball angle"), Signal("x_b", "m", "ball position")),
        inputs=(Signal("w", "rad/s", "ball rate"),), x0=np.zeros(2), u0=np.zeros(1),
    )
    r = controllability_report(model)
    assert r.state_names == ("theta_b", "x_b")
    assert r.combinations == ("x_b - 0.12 theta_b",)
    # a LinearModel has no C: full-state output, observable; or measure named states
    assert observability_report(model).full_rank
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    sys = control.ss(A, [[0.0], [1.0]], [[0.0, 1.0]], 0, states=["x", "v"])
    o = observability_report(sys)
    assert o.rank == 1 and o.modes[0].combinations == ("x",)
    assert observability_report(A, ["x"], names=["x", "v"]).full_rank
    with pytest.raises(KeyError, match="unknown state"):
        observability_report(A, ["z"], names=["x", "v"])


def test_report_to_dict_is_json():
    A, B = bonci_linear_model()
    d = controllability_report(A, B, names=BONCI_STATES).to_dict()
    back = json.loads(json.dumps(d))
    assert back["rank"] == 10 and len(back["modes"]) == 1


def test_readable_basis_and_format():
    V = np.array([[1.0, 0.0], [0.5, 1.0], [0.0, -2.0]])
    W = readable_basis(V)
    assert np.linalg.matrix_rank(np.hstack([V, W])) == 2
    assert format_combination(np.array([-0.12, 1.0]), ["theta_b", "x_b"]) == "x_b - 0.12 theta_b"
    assert format_combination(np.array([0.0, -1.0, 0.25]), ["a", "b", "c"]) == "-b + 0.25 c"
    assert format_combination(np.zeros(2), ["a", "b"]) == "0"
    assert format_combination(np.array([1.0, 1e-9]), ["a", "b"]) == "a"


# --------------------------------------------------------------------------------------------
# Gramians


def _stable(rng: np.random.Generator, n: int) -> np.ndarray:
    A = rng.normal(size=(n, n))
    return A - (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)


@pytest.mark.parametrize("seed", range(5))
def test_infinite_gramians_solve_lyapunov(seed):
    rng = np.random.default_rng(seed)
    A = _stable(rng, 5)
    B, C = rng.normal(size=(5, 2)), rng.normal(size=(3, 5))
    Wc = controllability_gramian(A, B)
    Wo = observability_gramian(A, C)
    scale_c, scale_o = np.abs(B @ B.T).max(), np.abs(C.T @ C).max()
    np.testing.assert_allclose(A @ Wc + Wc @ A.T + B @ B.T, 0.0, atol=1e-10 * scale_c)
    np.testing.assert_allclose(A.T @ Wo + Wo @ A + C.T @ C, 0.0, atol=1e-10 * scale_o)
    assert np.all(np.linalg.eigvalsh(Wc) > 0) and np.all(np.linalg.eigvalsh(Wo) > 0)
    sys = control.ss(A, B, C, 0)
    np.testing.assert_allclose(gram(sys, "c"), Wc, rtol=1e-12)
    np.testing.assert_allclose(gram(sys, "o"), Wo, rtol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_gramians_match_python_control_gram(seed):
    rng = np.random.default_rng(seed)
    A = _stable(rng, 4)
    sys = control.ss(A, rng.normal(size=(4, 2)), rng.normal(size=(2, 4)), 0)
    try:
        Wc_ref, Wo_ref = control.gram(sys, "c"), control.gram(sys, "o")
    except control.ControlSlycot:
        pytest.skip("python-control's gram needs slycot")
    np.testing.assert_allclose(gram(sys, "c"), Wc_ref, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(gram(sys, "o"), Wo_ref, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("horizon", [0.05, 1.0, 4.0])
def test_finite_horizon_gramian_is_the_integral(horizon):
    # an unstable A (as the ballbot's upright): compare with adaptive quadrature of expm
    rng = np.random.default_rng(11)
    A = rng.normal(size=(4, 4)) + 0.3 * np.eye(4)
    assert np.max(np.linalg.eigvals(A).real) > 0
    B, C = rng.normal(size=(4, 2)), rng.normal(size=(1, 4))

    def integrand_c(t):
        e = scipy.linalg.expm(A * t)
        return e @ B @ B.T @ e.T

    def integrand_o(t):
        e = scipy.linalg.expm(A * t)
        return e.T @ C.T @ C @ e

    for mine, f in [(controllability_gramian(A, B, horizon=horizon), integrand_c),
                    (observability_gramian(A, C, horizon=horizon), integrand_o)]:
        ref, _ = scipy.integrate.quad_vec(f, 0.0, horizon, epsrel=1e-12, epsabs=0.0)
        np.testing.assert_allclose(mine, ref, rtol=1e-9, atol=1e-11 * np.abs(ref).max())
        np.testing.assert_array_equal(mine, mine.T)


def test_finite_horizon_tends_to_infinite_for_stable_a():
    rng = np.random.default_rng(5)
    A = _stable(rng, 4)
    B = rng.normal(size=(4, 1))
    W_inf = controllability_gramian(A, B)
    for T, rtol in [(1.0, None), (200.0, 1e-10)]:
        W_T = controllability_gramian(A, B, horizon=T)
        # W_inf - W_T = e^(AT) W_inf e^(A^T T): positive semidefinite, and exact
        e = scipy.linalg.expm(A * T)
        np.testing.assert_allclose(W_inf - W_T, e @ W_inf @ e.T, atol=1e-10 * np.abs(W_inf).max())
        if rtol:
            np.testing.assert_allclose(W_T, W_inf, rtol=rtol, atol=1e-13)


def test_unstable_gramian_needs_a_horizon_and_detects_uncontrollable():
    A, B = bonci_linear_model()
    with pytest.raises(ValueError, match="finite horizon"):
        controllability_gramian(A, B)
    with pytest.raises(ValueError, match="horizon"):
        controllability_gramian(A, B, horizon=-1.0)
    W = controllability_gramian(A, B, horizon=0.5)
    ev = np.linalg.eigvalsh(W)
    assert np.sum(ev > 1e-9 * ev.max()) == 10  # the four uncontrollable combinations: W w = 0
    w = controllability_report(A, B).modes[0].subspace
    np.testing.assert_allclose(W @ w, 0.0, atol=1e-10 * ev.max())
    with pytest.raises(ValueError, match="type"):
        gram(control.ss(-np.eye(2), np.ones((2, 1)), np.ones((1, 2)), 0), "x")
