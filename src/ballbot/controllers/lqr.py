"""Linear-quadratic regulator design, with python-control's verbs and return shapes.

``lqr(A, B, Q, R, N) -> (K, S, E)`` and ``dlqr(A, B, Q, R, N) -> (K, S, E)`` solve

    continuous:  minimise  int_0^inf  x'Q x + u'R u + 2 x'N u  dt,   x' = A x + B u
    discrete:    minimise  sum_k      x'Q x + u'R u + 2 x'N u,        x[k+1] = A x[k] + B u[k]

with the state feedback ``u = -K x``. ``S`` is the stabilising solution of the algebraic Riccati
equation and ``E`` the eigenvalues of ``A - B K`` (the closed loop). The Riccati equations are
solved by :func:`scipy.linalg.solve_continuous_are` and :func:`scipy.linalg.solve_discrete_are`;
inputs are checked first so that a bad problem fails with a ``ValueError`` that says what is
wrong (shape, symmetry, definiteness, stabilisability) instead of a solver's ``LinAlgError``.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

# Relative tolerances of the input checks.
_SYMMETRY_RTOL = 1e-10
_DEFINITENESS_RTOL = 1e-12
_RANK_RTOL = 1e-10


def lqr(
    A: np.ndarray,
    B: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray | float,
    N: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous-time linear-quadratic regulator.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n, m) or (n,)
        Input matrix; a 1-D array is one input.
    Q : array_like, shape (n, n)
        State weight, symmetric positive semidefinite.
    R : array_like, shape (m, m), or float
        Input weight, symmetric positive definite; a scalar for one input.
    N : array_like, shape (n, m), optional
        Cross weight (the cost has ``2 x' N u``); ``[[Q, N], [N', R]]`` must be positive
        semidefinite.

    Returns
    -------
    K : ndarray, shape (m, n)
        Feedback gain, ``u = -K x``: ``K = R^-1 (B' S + N')``.
    S : ndarray, shape (n, n)
        Stabilising solution of ``A'S + S A - (S B + N) R^-1 (B'S + N') + Q = 0``.
    E : ndarray, shape (n,)
        Closed-loop eigenvalues, those of ``A - B K``.

    Raises
    ------
    ValueError
        For inconsistent shapes, non-symmetric or indefinite weights, a pair (A, B) that is not
        stabilisable, or a problem without a stabilising solution (e.g. an undetectable
        unstable mode).
    """
    A, B, Q, R, N = _check_problem(A, B, Q, R, N, discrete=False)
    try:
        S = scipy.linalg.solve_continuous_are(A, B, Q, R, s=N)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(f"lqr: no stabilising Riccati solution ({exc})") from None
    K = np.linalg.solve(R, B.T @ S + N.T)
    E = np.linalg.eigvals(A - B @ K)
    if not np.all(np.isfinite(S)) or np.max(E.real) >= 0.0:
        raise ValueError(
            "lqr: the Riccati solution does not stabilise the loop (an unstable mode is "
            "unobservable through Q: check detectability)"
        )
    return K, _symmetrise(S), E


def dlqr(
    A: np.ndarray,
    B: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray | float,
    N: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discrete-time linear-quadratic regulator.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State transition matrix of ``x[k+1] = A x[k] + B u[k]``.
    B : array_like, shape (n, m) or (n,)
        Input matrix; a 1-D array is one input.
    Q : array_like, shape (n, n)
        State weight, symmetric positive semidefinite.
    R : array_like, shape (m, m), or float
        Input weight, symmetric positive definite.
    N : array_like, shape (n, m), optional
        Cross weight (the cost has ``2 x' N u``).

    Returns
    -------
    K : ndarray, shape (m, n)
        Feedback gain, ``u[k] = -K x[k]``: ``K = (R + B'S B)^-1 (B'S A + N')``.
    S : ndarray, shape (n, n)
        Stabilising solution of
        ``S = A'S A - (A'S B + N)(R + B'S B)^-1 (B'S A + N') + Q``.
    E : ndarray, shape (n,)
        Closed-loop eigenvalues, those of ``A - B K`` (inside the unit circle).

    Raises
    ------
    ValueError
        As :func:`lqr`, with stabilisability meaning modes on or outside the unit circle.
    """
    A, B, Q, R, N = _check_problem(A, B, Q, R, N, discrete=True)
    try:
        S = scipy.linalg.solve_discrete_are(A, B, Q, R, s=N)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(f"dlqr: no stabilising Riccati solution ({exc})") from None
    K = np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A + N.T)
    E = np.linalg.eigvals(A - B @ K)
    if not np.all(np.isfinite(S)) or np.max(np.abs(E)) >= 1.0:
        raise ValueError(
            "dlqr: the Riccati solution does not stabilise the loop (an unstable mode is "
            "unobservable through Q: check detectability)"
        )
    return K, _symmetrise(S), E


def is_stabilisable(A: np.ndarray, B: np.ndarray, *, discrete: bool = False) -> bool:
    """Whether every unstable mode of (A, B) is controllable (PBH rank test).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    discrete : bool
        Unstable means ``|lambda| >= 1`` if true, ``Re(lambda) >= 0`` otherwise.

    Returns
    -------
    bool
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    return not _unstabilisable_modes(A, B, discrete)


def _unstabilisable_modes(A: np.ndarray, B: np.ndarray, discrete: bool) -> list[complex]:
    n = A.shape[0]
    scale = max(1.0, float(np.linalg.norm(np.hstack([A, B]), 2)))
    bad = []
    for lam in np.linalg.eigvals(A):
        unstable = abs(lam) >= 1.0 - 1e-12 if discrete else lam.real >= -1e-12 * scale
        if not unstable:
            continue
        sv = np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)
        if sv[n - 1] <= _RANK_RTOL * scale:
            bad.append(complex(lam))
    return bad


def _symmetrise(S: np.ndarray) -> np.ndarray:
    return 0.5 * (S + S.T)


def _check_problem(
    A: np.ndarray,
    B: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray | float,
    N: np.ndarray | None,
    *,
    discrete: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Arrays of the right shapes, or a ValueError naming what is wrong."""
    who = "dlqr" if discrete else "lqr"
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ValueError(f"{who}: A must be a non-empty square matrix, got shape {A.shape}")
    n = A.shape[0]
    B = np.asarray(B, dtype=float)
    if B.ndim == 1:
        B = B.reshape(-1, 1)
    if B.ndim != 2 or B.shape[0] != n or B.shape[1] == 0:
        raise ValueError(f"{who}: B must have shape ({n}, m) to match A, got {B.shape}")
    m = B.shape[1]
    Q = np.asarray(Q, dtype=float)
    if Q.shape != (n, n):
        raise ValueError(f"{who}: Q must have shape ({n}, {n}), got {Q.shape}")
    R = np.asarray(R, dtype=float)
    if R.ndim == 0:
        R = R.reshape(1, 1)
    if R.shape != (m, m):
        raise ValueError(f"{who}: R must have shape ({m}, {m}) for {m} input(s), got {R.shape}")
    N = np.zeros((n, m)) if N is None else np.asarray(N, dtype=float)
    if N.ndim == 1 and m == 1:
        N = N.reshape(-1, 1)
    if N.shape != (n, m):
        raise ValueError(f"{who}: N must have shape ({n}, {m}), got {N.shape}")
    for name, arr in (("A", A), ("B", B), ("Q", Q), ("R", R), ("N", N)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{who}: {name} has non-finite entries")
    for name, W in (("Q", Q), ("R", R)):
        if not np.allclose(W, W.T, rtol=0.0, atol=_SYMMETRY_RTOL * max(1.0, np.abs(W).max())):
            raise ValueError(f"{who}: {name} must be symmetric")
    Q, R = _symmetrise(Q), _symmetrise(R)
    r_min = np.linalg.eigvalsh(R).min()
    if r_min <= _DEFINITENESS_RTOL * max(1.0, np.abs(R).max()):
        raise ValueError(
            f"{who}: R must be positive definite (smallest eigenvalue {r_min:.3g})"
        )
    joint = np.block([[Q, N], [N.T, R]])
    j_min = np.linalg.eigvalsh(joint).min()
    if j_min < -_DEFINITENESS_RTOL * max(1.0, np.abs(joint).max()):
        what = "Q" if not N.any() else "[[Q, N], [N', R]]"
        raise ValueError(
            f"{who}: {what} must be positive semidefinite (smallest eigenvalue {j_min:.3g})"
        )
    bad = _unstabilisable_modes(A, B, discrete)
    if bad:
        modes = ", ".join(f"{lam:.4g}" for lam in bad[:4]) + (
            f" and {len(bad) - 4} more" if len(bad) > 4 else "")
        raise ValueError(
            f"{who}: (A, B) is not stabilisable: uncontrollable unstable mode(s) {modes}"
        )
    return A, B, Q, R, N
