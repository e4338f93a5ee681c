"""Decoupled subsystems and input decoupling (ballbot.analysis.structure)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from ballbot.analysis.controllability import controllability_report
from ballbot.analysis.linearize import LinearModel
from ballbot.analysis.structure import decompose, decouple_inputs
from ballbot.models.states import Signal
from ballbot.models.threed import Ballbot3D

# Bonci's linearised model (eq. 31-34 with errata A7-A12, Table I), as in test_controllability.
BONCI_STATES = ("phi", "p", "theta", "q", "psi", "r", "phi_b", "p_b", "theta_b", "q_b",
                "x_b", "u_b", "y_b", "v_b")
BONCI_GROUPS = (("phi", "p", "phi_b", "p_b"), ("theta", "q", "theta_b", "q_b"), ("psi", "r"),
                ("x_b", "u_b", "y_b", "v_b"))
S3 = np.sqrt(3.0) / 2.0
# Bonci's input combinations (eq. 34): u1 - u2/2 - u3/2, (sqrt3/2)(u2 - u3), u1 + u2 + u3
BONCI_MIX = np.array([[1.0, -0.5, -0.5], [0.0, S3, -S3], [1.0, 1.0, 1.0]])


def bonci_linear_model() -> tuple[np.ndarray, np.ndarray]:
    m_b, R_b, I_b, m_p, I_p, l_p, R_w = 0.65, 0.12, 0.005, 5.045, 0.47, 0.41, 0.053
    alpha, I_pz, g = np.radians(40.0), 0.0494, 9.81
    D = I_p * (I_b + R_b**2 * (m_b + m_p)) + l_p**2 * m_p * (I_b + R_b**2 * m_b)
    a = g * l_p * m_p * (I_b + R_b**2 * (m_b + m_p)) / D
    a_t = -g * l_p * m_p * (R_b * m_p * l_p) / D
    b = R_b * np.cos(alpha) * (I_b + R_b**2 * (m_b + m_p) + R_b * l_p * m_p) / (R_w * D)
    b_bar = -R_b * np.sin(alpha) / (R_w * I_pz)
    b_t = -R_b * np.cos(alpha) * (I_p + m_p * l_p * (l_p + R_b)) / (R_w * D)
    ix = {name: i for i, name in enumerate(BONCI_STATES)}
    A = np.zeros((14, 14))
    B = np.zeros((14, 3))
    for pos, vel in [("phi", "p"), ("theta", "q"), ("psi", "r"), ("phi_b", "p_b"),
                     ("theta_b", "q_b"), ("x_b", "u_b"), ("y_b", "v_b")]:
        A[ix[pos], ix[vel]] = 1.0
    A[ix["p"], ix["phi"]] = A[ix["q"], ix["theta"]] = a
    A[ix["p_b"], ix["phi"]] = A[ix["q_b"], ix["theta"]] = a_t
    A[ix["u_b"], ix["theta"]] = R_b * a_t
    A[ix["v_b"], ix["phi"]] = -R_b * a_t
    v1, v2, v3 = BONCI_MIX
    B[ix["p"]], B[ix["q"]], B[ix["r"]] = b * v1, b * v2, b_bar * v3
    B[ix["p_b"]], B[ix["q_b"]] = b_t * v1, b_t * v2
    B[ix["u_b"]], B[ix["v_b"]] = R_b * b_t * v2, -R_b * b_t * v1
    return A, B


def parallel(u: np.ndarray, v: np.ndarray, tol: float = 1e-10) -> bool:
    """Whether two vectors are parallel (either sign)."""
    u, v = u / np.linalg.norm(u), v / np.linalg.norm(v)
    return abs(abs(float(u @ v)) - 1.0) < tol


def block_system(rng, sizes, inputs_per_block):
    """Block-diagonal A (dense irreducible blocks), B with its own inputs per block."""
    A = scipy.linalg.block_diag(*[rng.normal(size=(k, k)) + 0.1 for k in sizes])
    B = scipy.linalg.block_diag(*[rng.normal(size=(k, m)) + 0.1
                                  for k, m in zip(sizes, inputs_per_block, strict=True)])
    return A, B


# --------------------------------------------------------------------------------------------
# decompose


@settings(max_examples=40, deadline=None)
@given(sizes=st.lists(st.integers(1, 4), min_size=1, max_size=5),
       seed=st.integers(0, 2**32 - 1))
def test_permuted_block_diagonal_system_is_recovered_exactly(sizes, seed):
    rng = np.random.default_rng(seed)
    A, B = block_system(rng, sizes, [1] * len(sizes))
    names = [f"s{i}" for i in range(A.shape[0])]
    perm = rng.permutation(A.shape[0])
    Ap, Bp = A[np.ix_(perm, perm)], B[perm]
    pnames = [names[i] for i in perm]
    d = decompose(Ap, Bp, names=pnames)
    assert len(d) == len(sizes)
    starts = np.cumsum([0, *sizes])
    expected = {frozenset(names[starts[k]:starts[k + 1]]) for k in range(len(sizes))}
    assert {frozenset(s.states) for s in d.subsystems} == expected
    for s in d.subsystems:
        orig = [names.index(x) for x in s.states]
        np.testing.assert_array_equal(s.A, A[np.ix_(orig, orig)])  # exact
        assert len(s.inputs) == 1
        np.testing.assert_array_equal(s.B, B[np.ix_(orig, [int(s.inputs[0][2:-1])])])
        assert s.driven_by == () and s.drives == ()
    assert d.independent == tuple(range(len(sizes)))
    assert d.shared_inputs == {}
    # block form: A block diagonal in the permuted order
    a_blk, _, _ = d.block_form()
    offsets = np.cumsum([0, *[s.n for s in d.subsystems]])
    mask = np.zeros_like(a_blk, dtype=bool)
    for k in range(len(d)):
        mask[offsets[k]:offsets[k + 1], offsets[k]:offsets[k + 1]] = True
    assert np.all(a_blk[~mask] == 0.0)


def test_four_blocks_two_sharing_an_input():
    rng = np.random.default_rng(0)
    A, _ = block_system(rng, [2, 3, 2, 1], [1, 1, 1, 1])
    B = np.zeros((8, 3))
    B[0:2, 0] = rng.normal(size=2)  # u[0] -> block 0
    B[2:5, 1] = rng.normal(size=3)  # u[1] -> blocks 1 and 2
    B[5:7, 1] = rng.normal(size=2)
    B[7, 2] = 1.0  # u[2] -> block 3
    d = decompose(A, B)
    assert [s.states for s in d.subsystems] == [
        ("x[0]", "x[1]"), ("x[2]", "x[3]", "x[4]"), ("x[5]", "x[6]"), ("x[7]",)]
    assert d.shared_inputs == {"u[1]": (1, 2)}
    assert d.input_coupled == ((1, 2, ("u[1]",)),)
    assert d.independent_groups == ((0,), (1, 2), (3,))
    assert d.independent == (0, 3)
    assert not d.are_independent(1, 2) and d.are_independent(0, 1)
    assert "u[1] drives #1, #2" in str(d)
    json.dumps(d.to_dict())


def test_tolerance_is_relative():
    A = np.array([[1.0, 1e-12], [0.0, 2.0]])
    B = np.eye(2)
    assert len(decompose(A, B)) == 2  # 1e-12 of max |A|: rounding, not coupling
    assert len(decompose(A, B, tol=0.0)) == 1
    A[0, 1] = 1e-6
    assert len(decompose(A, B)) == 1
    assert len(decompose(1e9 * A, B)) == 1  # scale-free
    with pytest.raises(ValueError, match="tol"):
        decompose(A, B, tol=-1.0)


def test_outputs_are_assigned_to_subsystems():
    A = scipy.linalg.block_diag([[0.0, 1.0], [-1.0, 0.0]], [[-1.0]])
    B = np.array([[0.0], [1.0], [1.0]])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 2.0], [1.0, 0.0, 1.0]])
    d = decompose(A, B, C, names=["q", "v", "w"], output_names=["y_q", "y_w", "y_sum"])
    assert d.subsystems[0].outputs == ("y_q",) and d.subsystems[1].outputs == ("y_w",)
    assert d.shared_outputs == {"y_sum": (0, 1)}
    np.testing.assert_array_equal(d.subsystems[1].C, [[2.0]])
    assert d.shared_inputs == {"u[0]": (0, 1)}


def test_groups_report_one_way_couplings_and_validate():
    # x1 drives x2 (x2_dot = x1), nothing drives x1 back
    A = np.array([[-1.0, 0.0], [1.0, -2.0]])
    B = np.array([[1.0], [0.0]])
    d = decompose(A, B, names=["x1", "x2"], groups=[["x1"], ["x2"]])
    assert d.subsystems[0].drives == (1,) and d.subsystems[1].driven_by == (0,)
    assert d.upstream == (0,)
    assert d.independent_groups == ((0, 1),)
    assert len(decompose(A, B, names=["x1", "x2"])) == 1
    with pytest.raises(ValueError, match="in no group"):
        decompose(A, B, names=["x1", "x2"], groups=[["x1"]])
    with pytest.raises(ValueError, match="groups 0 and 1"):
        decompose(A, B, names=["x1", "x2"], groups=[["x1", "x2"], ["x2"]])
    with pytest.raises(KeyError, match="unknown state"):
        decompose(A, B, names=["x1", "x2"], groups=[["x1"], ["x3"]])


def test_linear_model_is_accepted():
    model = LinearModel(
        A=np.diag([-1.0, -2.0]), B=np.eye(2),
        state=(Signal("a", "m", "first"), Signal("b", "m", "second")),
        inputs=(Signal("u_a", "N", "on a"), Signal("u_b", "N", "on b")),
        x0=np.zeros(2), u0=np.zeros(2),
    )
    d = decompose(model)
    assert [(s.states, s.inputs) for s in d.subsystems] == [(("a",), ("u_a",)),
                                                          (("b",), ("u_b",))]


# --------------------------------------------------------------------------------------------
# decouple_inputs


def test_known_mixing_matrix_is_undone():
    # Zhou & Hong's combinations: v = M u with rows u3 + u2 - 2 u1, u3 - u2, u1 + u2 + u3
    M = np.array([[-2.0, 1.0, 1.0], [0.0, -1.0, 1.0], [1.0, 1.0, 1.0]])
    rng = np.random.default_rng(1)
    A, Bv = block_system(rng, [4, 4, 2], [1, 1, 1])
    B = Bv @ M  # physical inputs u
    assert decompose(A, B).shared_inputs  # coupled through the inputs
    dec = decouple_inputs(A, B, input_names=["u1", "u2", "u3"])
    assert dec.decoupled and dec.merged == () and dec.null_inputs == ()
    d = dec.decomposition
    assert d.independent == (0, 1, 2)
    assert [len(s.inputs) for s in d.subsystems] == [1, 1, 1]
    for k in range(3):
        assert parallel(dec.T_inv[k], M[k])
    np.testing.assert_allclose(B @ dec.T, dec.B, atol=1e-12)
    np.testing.assert_allclose(dec.T @ dec.T_inv, np.eye(3), atol=1e-12)
    assert dec.combinations[0] == "v[0] = u1 - 0.5 u2 - 0.5 u3"
    assert dec.combinations[1] == "v[1] = u2 - u3"  # sign: first largest coefficient > 0
    assert dec.combinations[2] == "v[2] = u1 + u2 + u3"


def test_multi_input_block_and_a_null_input():
    # 4 physical inputs, mixed: a 2-input subsystem, a 1-input one, and one combination that
    # moves nothing
    rng = np.random.default_rng(2)
    A, Bv = block_system(rng, [3, 2], [2, 1])
    Bv = np.hstack([Bv, np.zeros((5, 1))])
    M = rng.normal(size=(4, 4))
    dec = decouple_inputs(A, Bv @ M)
    assert dec.decoupled
    assert dec.null_inputs == ("v[3]",)
    d = dec.decomposition
    assert [s.inputs for s in d.subsystems] == [("v[0]", "v[1]"), ("v[2]",)]
    assert d.unused_inputs == ("v[3]",)
    # the rows of T^-1 for each subsystem span the same space as the true mixing rows
    assert np.linalg.matrix_rank(np.vstack([dec.T_inv[:2], M[:2]]), tol=1e-9) == 2
    assert parallel(dec.T_inv[2], M[2])
    np.testing.assert_allclose((Bv @ M) @ dec.T[:, 3], 0.0, atol=1e-12)  # moves nothing


def test_no_decoupling_merges_subsystems():
    # one input drives two decoupled subsystems: no change of inputs separates them
    A = np.diag([-1.0, -2.0, -3.0])
    B = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    dec = decouple_inputs(A, B)
    assert not dec.decoupled
    assert dec.merged == ((0, 1),)
    assert dec.decomposition.shared_inputs == {"v[0]": (0, 1)}
    assert "partial" in str(dec)


def test_bonci_four_subsystems_of_which_three_independent():
    """Bonci, Sec. VIII, eq. (34): "split in 4 subsystems of which 3 are independent: the
    yz-plane, the pendulum yaw, the xz-plane; the ball translation depends on the pendulum
    dynamics", and the inputs act on each subsystem through a linear combination."""
    A, B = bonci_linear_model()
    u = ["u1", "u2", "u3"]
    # By A alone: three components; the ball translation joins the plane it rolls in.
    d = decompose(A, B, names=BONCI_STATES, input_names=u)
    assert [set(s.states) for s in d.subsystems] == [
        {"phi", "p", "phi_b", "p_b", "y_b", "v_b"},
        {"theta", "q", "theta_b", "q_b", "x_b", "u_b"},
        {"psi", "r"}]
    assert d.independent == ()  # the motors drive every subsystem
    # The input change finds Bonci's combinations (up to scale): three independent subsystems.
    dec = decouple_inputs(A, B, names=BONCI_STATES, input_names=u)
    assert dec.decoupled and dec.decomposition.independent == (0, 1, 2)
    for k in range(3):
        assert parallel(dec.T_inv[k], BONCI_MIX[k])
    # Bonci's four groups, with the new inputs: yz, xz and yaw are mutually independent; the
    # ball translation is driven by the yz and xz planes (one way) and shares their inputs.
    d4 = decompose(A, dec.B, names=BONCI_STATES, input_names=dec.virtual_names,
                   groups=BONCI_GROUPS)
    yz, xz, yaw, trans = d4.subsystems
    assert all(d4.are_independent(i, j) for i, j in [(0, 1), (0, 2), (1, 2)])
    assert trans.driven_by == (0, 1) and trans.drives == ()
    assert d4.upstream == (0, 1, 2)
    assert set(trans.inputs) == set(yz.inputs) | set(xz.inputs)
    assert not yaw.driven_by and not set(yaw.inputs) & set(trans.inputs)
    # ... and without the ball translation the model is controllable (rank 10).
    keep = [BONCI_STATES.index(s) for g in BONCI_GROUPS[:3] for s in g]
    assert controllability_report(A[np.ix_(keep, keep)], B[keep]).full_rank


# --------------------------------------------------------------------------------------------
# The 3D ballbot at upright: Zhou & Hong's x, y, z subsystems


@pytest.fixture(scope="module")
def threed():
    cache = {}

    def get(name):
        if name not in cache:
            plant = Ballbot3D(name)
            cache[name] = (plant, plant.linearize())
        return cache[name]

    return get


YZ = ("y", "phi", "y_dot", "phi_dot")
XZ = ("x", "theta", "x_dot", "theta_dot")
YAW = ("psi", "psi_dot")


def test_pham_3d_upright_decouples_with_virtual_torques(threed):
    from ballbot.drives import pham_motor_torque_matrix

    plant, model = threed("pham-ball-segway")
    T = pham_motor_torque_matrix(plant.robot)  # tau = T [tau_x, tau_y, tau_z]
    d = decompose(model.A, model.B @ T, names=model.state,
                  input_names=["tau_x", "tau_y", "tau_z"])
    by_states = {frozenset(s.states): s for s in d.subsystems}
    assert set(by_states) == {frozenset(YZ), frozenset(XZ), frozenset(YAW)}
    assert by_states[frozenset(YZ)].inputs == ("tau_x",)
    assert by_states[frozenset(XZ)].inputs == ("tau_y",)
    assert by_states[frozenset(YAW)].inputs == ("tau_z",)
    assert d.independent == (0, 1, 2)
    # with the motor torques themselves the planes share every motor
    assert decompose(model).independent == ()


@pytest.mark.parametrize("robot", ["pham-ball-segway", "zhou-hong-ballbot", "bonci-ballbot",
                                   "lotfiani-cmu-ballbot"])
def test_3d_upright_input_decoupling_is_found(threed, robot):
    from ballbot.drives import pham_motor_torque_matrix

    plant, model = threed(robot)
    dec = decouple_inputs(model)
    d = dec.decomposition
    assert [frozenset(s.states) for s in d.subsystems] == [
        frozenset(XZ), frozenset(YZ), frozenset(YAW)]
    assert dec.decoupled
    for s in d.subsystems:
        assert controllability_report(s.A, s.B).full_rank or s.states == YAW
    if model.B.shape[1] == 3:  # three omniwheels: Pham's virtual torques, up to scale
        T_inv = np.linalg.inv(pham_motor_torque_matrix(plant.robot))
        for row in dec.T_inv:
            assert any(parallel(row, r, 1e-9) for r in T_inv)
