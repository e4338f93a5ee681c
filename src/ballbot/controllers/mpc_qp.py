"""The horizon QP that the MPC controllers solve each sample: built once, updated in place.

Both predictive controllers (:mod:`ballbot.controllers.mpc`, linear;
:mod:`ballbot.controllers.nmpc`, nonlinear) solve, at every sample, one quadratic program over a
horizon of ``N`` samples in the decision vector

    z = [x_0, ..., x_N, u_0, ..., u_{N-1}, s_1, ..., s_N]

(``n_x`` states, ``n_u`` inputs, ``n_s`` slacks per stage):

    minimise   sum_{k<N} 1/2 |x_k - r_k|_Q^2 + 1/2 |u_k - v_k|_R^2  +  1/2 |x_N - r_N|_P^2
               + sum_k (rho_1 1's_k + 1/2 rho_2 |s_k|^2)
    subject to x_0 = x_init,    x_{k+1} = A_k x_k + B_k u_k + c_k       (dynamics)
               u_lo <= u_k <= u_hi                                       (hard: torques)
               lo - s_k <= C x_k <= hi + s_k,  s_k >= 0,  k = 1..N         (soft: tilt, speed, box)

This is the layout of OSQP's documented MPC example (states and inputs stacked, the dynamics as
equality rows), with the soft constraints of an exact-penalty formulation: a linear slack weight
``rho_1`` larger than the constraints' multipliers keeps a feasible constraint exactly, the
quadratic one ``rho_2`` keeps the problem strictly convex in the slacks. The soft rows are scaled
by their bound (a slack of 0.1 is 10 % of the limit), so one pair of weights fits tilt, speed
and position alike.

The matrices are built once with :mod:`scipy.sparse` with a fixed pattern; each sample changes
only the vectors (``q``, ``l``, ``u``) and, where the model or the soft rows change (the nonlinear
controller's linearisation along the horizon, a position box turned into the heading frame), the
values of ``A`` in that pattern (``update(Ax=...)``), so the solver's factorisation structure is
kept. The solve is warm-started from the previous solution shifted one sample ahead (primal and
dual).

Two solvers (``pip install 'ballbot[mpc]'``): DAQP on the condensed QP (:class:`CondensedQP`,
the default) and OSQP on this sparse one (:class:`SparseQP`); why, with measurements, in
``docs/controller-mpc.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError

INSTALL_HINT = "pip install 'ballbot[mpc]'"
"""How to install the solver libraries of the MPC controllers (osqp, casadi)."""

#: OSQP's status values (osqp_api_constants.h) by name, for the ``mpc_status`` signal.
STATUS_NAMES: dict[int, str] = {
    1: "solved", 2: "solved inaccurate", 3: "primal infeasible", 4: "primal infeasible "
    "inaccurate", 5: "dual infeasible", 6: "dual infeasible inaccurate", 7: "maximum iterations "
    "reached", 8: "run time limit reached", 9: "problem non convex", 10: "interrupted",
    11: "unsolved",
}

#: DAQP's exit flags (daqp's ``api.h``), offset by 100 in the ``mpc_status`` signal.
DAQP_STATUS_NAMES: dict[int, str] = {
    1: "optimal", 2: "soft optimal", -1: "infeasible", -2: "cycling", -3: "unbounded",
    -4: "iteration limit", -5: "non convex", -6: "overdetermined initial active set",
}

#: Offset of DAQP's exit flags in ``mpc_status`` (101: optimal, 96: iteration limit, ...), so
#: that one signal tells both solvers' codes apart.
DAQP_OFFSET = 100

#: Status values whose solution the controllers use; any other value makes them fall back.
USABLE_STATUS = frozenset({1, 2, DAQP_OFFSET + 1, DAQP_OFFSET + 2})

#: Status value recorded where the solver raised or returned a non-finite solution.
STATUS_ERROR = -1


def require(module: str, kind: str) -> Any:
    """Import an optional solver library, or a one-line error naming the extra to install.

    Parameters
    ----------
    module : {"osqp", "casadi"}
    kind : str
        The controller kind that needs it (named in the message).
    """
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise BallbotInputError(f"controller '{kind}' needs the {module} package, which is not "
                                f"installed: {INSTALL_HINT}") from None


SOLVERS = ("daqp", "osqp")
"""The QP solvers: DAQP on the condensed QP (default), OSQP on the sparse one."""

DEFAULT_TOLERANCE = {"daqp": 1e-6, "osqp": 1e-5}
"""Default tolerance of each solver (DAQP: primal feasibility; OSQP: eps_abs = eps_rel)."""


@dataclass(frozen=True)
class SolverSettings:
    """Settings of the QP solver.

    Attributes
    ----------
    name : {"daqp", "osqp"}
        ``daqp``: the dual active-set solver DAQP on the condensed QP (dense, states eliminated;
        the default: fastest and exact here, ``docs/controller-mpc.md``); ``osqp``: the ADMM
        solver OSQP on the sparse QP (scales to long horizons).
    tolerance : float or None
        DAQP's primal feasibility tolerance, or OSQP's ``eps_abs`` and ``eps_rel`` (None: the
        solver's default of :data:`DEFAULT_TOLERANCE`).
    max_iter : int
        Iteration limit; a solve that reaches it counts as failed (the fallback acts).
    polish : bool
        OSQP only: refine the ADMM solution on its active set.
    warm_start : bool
        Start from the previous solution (DAQP: its active set; OSQP: the solution shifted one
        sample, primal and dual).
    time_limit : float
        OSQP only: wall-clock limit of one solve [s] (0: none). A limit makes runs depend on the
        machine's speed, so it is off by default.
    """

    name: str = "daqp"
    tolerance: float | None = None
    max_iter: int = 1000
    polish: bool = True
    warm_start: bool = True
    time_limit: float = 0.0

    @property
    def tol(self) -> float:
        """The tolerance in force."""
        return DEFAULT_TOLERANCE[self.name] if self.tolerance is None else float(self.tolerance)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON."""
        out: dict[str, Any] = {"solver": self.name, "tolerance": self.tol,
                               "max_iter": self.max_iter, "warm_start": self.warm_start}
        if self.name == "osqp":
            out.update(polish=self.polish, time_limit_s=self.time_limit)
        return out


@dataclass(frozen=True)
class QPSolution:
    """One solve of the horizon QP.

    Attributes
    ----------
    status : int
        OSQP's status value (:data:`STATUS_NAMES`), :data:`STATUS_ERROR` if the solver raised.
    usable : bool
        Whether the controllers may use it (:data:`USABLE_STATUS` and finite).
    iterations : int
    solve_time : float
        The solver's own time for the update, the solve and the polish [s].
    cost : float
        Objective value (without the constant terms).
    x : ndarray, shape (N + 1, n_x)
    u : ndarray, shape (N, n_u)
    s : ndarray, shape (N, n_s)
    active : int
        Inequality rows at a bound (inputs at a torque limit, soft rows at or beyond theirs).
    """

    status: int
    usable: bool
    iterations: int
    solve_time: float
    cost: float
    x: np.ndarray
    u: np.ndarray
    s: np.ndarray
    active: int


class _Triplets:
    """Entries of a sparse matrix in coordinate form, with their positions in its CSC data."""

    def __init__(self) -> None:
        self.rows: list[np.ndarray] = []
        self.cols: list[np.ndarray] = []
        self.vals: list[np.ndarray] = []
        self.n = 0

    def add(self, rows: Any, cols: Any, vals: Any) -> np.ndarray:
        """Add entries; returns their indices in the triplet list."""
        r = np.asarray(rows, dtype=np.int64).ravel()
        c = np.asarray(cols, dtype=np.int64).ravel()
        v = np.broadcast_to(np.asarray(vals, dtype=float), r.shape).ravel()
        self.rows.append(r)
        self.cols.append(c)
        self.vals.append(v.copy())
        idx = np.arange(self.n, self.n + r.size)
        self.n += r.size
        return idx

    def build(self, shape: tuple[int, int]) -> tuple[Any, np.ndarray, np.ndarray]:
        """(CSC matrix, triplet values, perm) with ``matrix.data == values[perm]``; the pattern
        keeps every entry given, zero or not."""
        import scipy.sparse as sp

        rows = np.concatenate(self.rows) if self.rows else np.zeros(0, np.int64)
        cols = np.concatenate(self.cols) if self.cols else np.zeros(0, np.int64)
        vals = np.concatenate(self.vals) if self.vals else np.zeros(0)
        tags = sp.csc_matrix((np.arange(1, rows.size + 1, dtype=float), (rows, cols)),
                             shape=shape)
        tags.sort_indices()  # the solver sorts its copy: the order of perm must be that one
        if tags.nnz != rows.size:
            raise ValueError("duplicate entries in the QP's pattern")
        perm = tags.data.astype(np.int64) - 1
        matrix = sp.csc_matrix((vals[perm], tags.indices.copy(), tags.indptr.copy()),
                               shape=shape)
        return matrix, vals, perm


class SparseQP:
    """The horizon QP of the module docstring, sparse, set up once in OSQP.

    Parameters
    ----------
    n_x, n_u, horizon : int
        States, inputs and the horizon ``N`` (>= 1).
    Q, R, P : ndarray
        Stage state weight (n_x, n_x), input weight (n_u, n_u), terminal weight (n_x, n_x).
    a_pattern, b_pattern : ndarray of bool, shapes (n_x, n_x) and (n_x, n_u)
        Entries of ``A_k``, ``B_k`` that may be nonzero (the same for every stage).
    soft_pattern : ndarray of bool, shape (n_s, n_x)
        Entries of the soft rows ``C`` that may be nonzero.
    u_lower, u_upper : ndarray, shape (n_u,)
        Hard input bounds (``-inf``/``inf``: none; without finite bounds no rows are made).
    slack_linear, slack_quadratic : float
        ``rho_1`` and ``rho_2``, >= 0, not both 0 where there are soft rows.
    settings : SolverSettings
    kind : str
        The controller kind (named in the error if OSQP is missing).
    """

    def __init__(self, *, n_x: int, n_u: int, horizon: int, Q: np.ndarray, R: np.ndarray,
                 P: np.ndarray, a_pattern: np.ndarray, b_pattern: np.ndarray,
                 soft_pattern: np.ndarray, u_lower: np.ndarray, u_upper: np.ndarray,
                 slack_linear: float, slack_quadratic: float, settings: SolverSettings,
                 kind: str = "mpc") -> None:
        import scipy.sparse as sp

        osqp = require("osqp", kind)
        N = int(horizon)
        n_s = int(soft_pattern.shape[0])
        self.n_x, self.n_u, self.N, self.n_s = n_x, n_u, N, n_s
        self.settings = settings
        u_lower = np.asarray(u_lower, dtype=float)
        u_upper = np.asarray(u_upper, dtype=float)
        has_u = bool(np.any(np.isfinite(u_lower)) or np.any(np.isfinite(u_upper)))
        self._ix = np.arange((N + 1) * n_x).reshape(N + 1, n_x)
        self._iu = (N + 1) * n_x + np.arange(N * n_u).reshape(N, n_u)
        self._is = (N + 1) * n_x + N * n_u + np.arange(N * n_s).reshape(N, n_s)
        n_z = (N + 1) * n_x + N * (n_u + n_s)
        self.n_z = n_z

        # rows: dynamics (x_0 and N transitions), inputs, soft (lower and upper), slacks >= 0
        r_dyn = np.arange((N + 1) * n_x).reshape(N + 1, n_x)
        m = (N + 1) * n_x
        r_u = m + np.arange(N * n_u).reshape(N, n_u) if has_u else np.zeros((N, 0), np.int64)
        m += r_u.size
        r_lo = m + np.arange(N * n_s).reshape(N, n_s)
        m += r_lo.size
        r_hi = m + np.arange(N * n_s).reshape(N, n_s)
        m += r_hi.size
        r_s = m + np.arange(N * n_s).reshape(N, n_s)
        m += r_s.size
        self.n_con = m

        t = _Triplets()
        t.add(r_dyn.ravel(), self._ix.ravel(), 1.0)  # x_0 = x_init; x_{k+1} - A x_k - B u_k = c
        ai, aj = np.nonzero(a_pattern)
        bi, bj = np.nonzero(b_pattern)
        self._a_pos = (ai, aj)
        self._b_pos = (bi, bj)
        self._a_idx = np.array([t.add(r_dyn[k + 1, ai], self._ix[k, aj], 0.0)
                                for k in range(N)]).reshape(N, ai.size)
        self._b_idx = np.array([t.add(r_dyn[k + 1, bi], self._iu[k, bj], 0.0)
                                for k in range(N)]).reshape(N, bi.size)
        if has_u:
            t.add(r_u.ravel(), self._iu.ravel(), 1.0)
        ci, cj = np.nonzero(soft_pattern)
        self._c_pos = (ci, cj)
        self._c_idx = []
        for k in range(N):
            for rows in (r_lo, r_hi):
                self._c_idx.append(t.add(rows[k, ci], self._ix[k + 1, cj], 0.0))
        self._c_idx_arr = (np.array(self._c_idx).reshape(N, 2, ci.size) if N * ci.size
                           else np.zeros((N, 2, 0), np.int64))
        t.add(r_lo.ravel(), self._is.ravel(), 1.0)    # C x + s >= lo
        t.add(r_hi.ravel(), self._is.ravel(), -1.0)   # C x - s <= hi
        t.add(r_s.ravel(), self._is.ravel(), 1.0)     # s >= 0
        self._A, self._vals, self._perm = t.build((m, n_z))

        blocks = [np.asarray(Q, float)] * N + [np.asarray(P, float)] + [np.asarray(R, float)] * N
        blocks += [np.eye(n_s) * float(slack_quadratic)] * N
        self._Q, self._R, self._P = (np.asarray(a, float) for a in (Q, R, P))
        hess = sp.block_diag([sp.csc_matrix(b) for b in blocks], format="csc")
        self._hess = sp.triu(hess, format="csc")
        self._q = np.zeros(n_z)
        self._q[self._is.ravel()] = float(slack_linear)
        inf = math.inf
        self._l = np.zeros(m)
        self._u = np.zeros(m)
        if has_u:
            self._l[r_u.ravel()] = np.tile(u_lower, N)
            self._u[r_u.ravel()] = np.tile(u_upper, N)
        self._l[r_hi.ravel()] = -inf
        self._u[r_lo.ravel()] = inf
        self._u[r_s.ravel()] = inf
        self._rows = {"dyn": r_dyn, "u": r_u, "lo": r_lo, "hi": r_hi, "s": r_s}
        self._shift_z, self._shift_y = self._shift_maps()
        self._solver = osqp.OSQP()
        options: dict[str, Any] = dict(
            verbose=False, eps_abs=settings.tol, eps_rel=settings.tol,
            max_iter=settings.max_iter, polishing=settings.polish,
            warm_starting=settings.warm_start, polish_refine_iter=5)
        if settings.time_limit > 0.0:
            options["time_limit"] = settings.time_limit
        self._solver.setup(self._hess, self._q, self._A, self._l, self._u, **options)
        self._dirty = False
        self._z_prev: np.ndarray | None = None
        self._y_prev: np.ndarray | None = None

    # -- structure -------------------------------------------------------------------------------

    def _shift_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """Index maps of the solution one sample later: stage k takes stage k + 1's values, the
        last stage keeps its own (for the primal variables and the rows' multipliers alike)."""

        def shifted(idx: np.ndarray) -> np.ndarray:
            if not idx.size:
                return idx.ravel()
            k = np.minimum(np.arange(idx.shape[0]) + 1, idx.shape[0] - 1)
            return idx[k].ravel()

        z = np.concatenate([shifted(self._ix), shifted(self._iu), shifted(self._is)])
        y = np.concatenate([shifted(self._rows[key]) for key in ("dyn", "u", "lo", "hi", "s")])
        return z, y

    @property
    def sizes(self) -> dict[str, int]:
        """Variables, constraint rows and nonzeros of the QP."""
        return {"variables": int(self.n_z), "constraints": int(self.n_con),
                "nonzeros_A": int(self._A.nnz), "nonzeros_P": int(self._hess.nnz)}

    def set_dynamics(self, A: np.ndarray, B: np.ndarray) -> None:
        """Set ``A_k``, ``B_k``: arrays of shape (n_x, n_x) and (n_x, n_u) for every stage, or
        (N, n_x, n_x) and (N, n_x, n_u) per stage; entries outside the patterns must be 0."""
        A = np.broadcast_to(np.asarray(A, float), (self.N, self.n_x, self.n_x))
        B = np.broadcast_to(np.asarray(B, float), (self.N, self.n_x, self.n_u))
        ai, aj = self._a_pos
        bi, bj = self._b_pos
        self._vals[self._a_idx] = -A[:, ai, aj]
        self._vals[self._b_idx] = -B[:, bi, bj]
        self._dirty = True

    def set_soft_rows(self, C: np.ndarray) -> None:
        """Set the soft rows ``C`` (n_s, n_x), the same at every stage (scaled by the caller)."""
        ci, cj = self._c_pos
        vals = np.asarray(C, float)[ci, cj]
        self._vals[self._c_idx_arr] = vals
        self._dirty = True

    # -- solve -------------------------------------------------------------------------------------

    def solve(self, x_init: np.ndarray, x_ref: np.ndarray, *, affine: np.ndarray | None = None,
              u_ref: np.ndarray | None = None, soft_lower: np.ndarray | None = None,
              soft_upper: np.ndarray | None = None, warm: bool = True) -> QPSolution:
        """Solve for an initial state and a reference over the horizon.

        Parameters
        ----------
        x_init : ndarray, shape (n_x,)
        x_ref : ndarray, shape (N + 1, n_x)
            ``r_k``.
        affine : ndarray, shape (N, n_x), optional
            ``c_k`` of the dynamics (default 0).
        u_ref : ndarray, shape (N, n_u), optional
            ``v_k`` (default 0).
        soft_lower, soft_upper : ndarray, shape (n_s,)
            Bounds of the soft rows (``-inf``/``inf`` for a side without one).
        warm : bool
            Warm-start from the last solution shifted (if the settings allow).
        """
        N, n_x = self.N, self.n_x
        q = self._q
        q[self._ix[:N].ravel()] = -(x_ref[:N] @ self._Q).ravel()
        q[self._ix[N]] = -(self._P @ x_ref[N])
        q[self._iu.ravel()] = 0.0 if u_ref is None else -(u_ref @ self._R).ravel()
        lo, up = self._l, self._u
        dyn = self._rows["dyn"]
        lo[dyn[0]] = up[dyn[0]] = x_init
        c = np.zeros((N, n_x)) if affine is None else affine
        lo[dyn[1:].ravel()] = up[dyn[1:].ravel()] = c.ravel()
        if self.n_s:
            lo[self._rows["lo"].ravel()] = np.tile(soft_lower, N)
            up[self._rows["hi"].ravel()] = np.tile(soft_upper, N)
        kwargs: dict[str, Any] = {"q": q, "l": lo, "u": up}
        if self._dirty:
            kwargs["Ax"] = self._vals[self._perm]
            self._dirty = False
        solver = self._solver
        try:
            solver.update(**kwargs)
            if warm and self.settings.warm_start and self._z_prev is not None:
                solver.warm_start(x=self._z_prev[self._shift_z], y=self._y_prev[self._shift_y])
            res = solver.solve(raise_error=False)
        except (ValueError, ArithmeticError, RuntimeError):
            return self._failed()
        info = res.info
        z = np.asarray(res.x, dtype=float)
        status = int(info.status_val)
        usable = status in USABLE_STATUS and bool(np.all(np.isfinite(z)))
        if usable:
            self._z_prev = z.copy()
            self._y_prev = np.asarray(res.y, dtype=float).copy()
        else:
            self._z_prev = self._y_prev = None
        z = np.where(np.isfinite(z), z, np.nan) if z.shape == (self.n_z,) else np.full(self.n_z,
                                                                                       np.nan)
        return QPSolution(
            status=status, usable=usable, iterations=int(info.iter),
            solve_time=float(info.update_time + info.solve_time + info.polish_time),
            cost=float(info.obj_val), x=z[self._ix], u=z[self._iu], s=z[self._is],
            active=self._active(z) if usable else 0,
        )

    def _failed(self) -> QPSolution:
        self._z_prev = self._y_prev = None
        nan = np.nan
        return QPSolution(status=STATUS_ERROR, usable=False, iterations=0, solve_time=nan,
                          cost=nan, x=np.full((self.N + 1, self.n_x), nan),
                          u=np.full((self.N, self.n_u), nan), s=np.full((self.N, self.n_s), nan),
                          active=0)

    def _active(self, z: np.ndarray) -> int:
        """Inequality rows at (within the tolerance of) a bound, slack rows at zero excepted."""
        az = self._A @ z
        tol = 10.0 * self.settings.tol
        count = 0
        for key, side in (("u", "both"), ("lo", "lower"), ("hi", "upper")):
            r = self._rows[key].ravel()
            if not r.size:
                continue
            v = az[r]
            lo, up = self._l[r], self._u[r]
            near = np.zeros(r.size, bool)
            if side in ("both", "lower"):
                near |= np.isfinite(lo) & (v <= lo + tol * np.maximum(1.0, np.abs(lo)))
            if side in ("both", "upper"):
                near |= np.isfinite(up) & (v >= up - tol * np.maximum(1.0, np.abs(up)))
            count += int(np.count_nonzero(near))
        return count

    def prepare(self) -> None:
        """Nothing to form ahead (the sparse matrices are set up at construction)."""

    def reset(self) -> None:
        """Forget the last solution (no warm start at the next solve)."""
        self._z_prev = self._y_prev = None


def status_name(status: int) -> str:
    """The words of an ``mpc_status`` value (OSQP's, DAQP's offset by :data:`DAQP_OFFSET`)."""
    if status == STATUS_ERROR:
        return "solver error"
    if status > DAQP_OFFSET // 2:
        return "daqp: " + DAQP_STATUS_NAMES.get(status - DAQP_OFFSET, f"exit flag {status}")
    return "osqp: " + STATUS_NAMES.get(status, f"status {status}")


_INF = 1e30  # DAQP's infinity


class CondensedQP:
    """The horizon QP with the states eliminated, solved by DAQP (same interface as SparseQP).

    With ``X = Phi x_init + d + Gamma U`` (``d`` from the affine terms) the decision vector is
    ``v = [U, S]``; the Hessian ``blkdiag(Gamma' Qbar Gamma + Rbar, rho_2 I)`` and the soft rows
    ``C Gamma`` are formed when the model changes (once for the linear MPC), and each sample
    changes only the linear term and the bounds. DAQP keeps its factorisation and starts from the
    previous active set.

    Parameters
    ----------
    As :class:`SparseQP`; ``slack_quadratic`` must be > 0 (DAQP needs a positive definite
    Hessian).
    """

    def __init__(self, *, n_x: int, n_u: int, horizon: int, Q: np.ndarray, R: np.ndarray,
                 P: np.ndarray, a_pattern: np.ndarray, b_pattern: np.ndarray,
                 soft_pattern: np.ndarray, u_lower: np.ndarray, u_upper: np.ndarray,
                 slack_linear: float, slack_quadratic: float, settings: SolverSettings,
                 kind: str = "mpc") -> None:
        self._daqp = require("daqp", kind)
        N = int(horizon)
        n_s = int(soft_pattern.shape[0])
        self.n_x, self.n_u, self.N, self.n_s = n_x, n_u, N, n_s
        self.settings = settings
        if n_s and not slack_quadratic > 0.0:
            raise ValueError("the quadratic slack weight must be > 0 with the daqp solver")
        self._Qs = np.array([np.asarray(Q, float)] * N + [np.asarray(P, float)])  # (N+1, n, n)
        self._R = np.asarray(R, float)
        self._Rbar = np.kron(np.eye(N), self._R)
        self._rho = (float(slack_linear), float(slack_quadratic))
        n_v = N * (n_u + n_s)
        self.n_v = n_v
        lo = np.clip(np.asarray(u_lower, float), -_INF, _INF)
        up = np.clip(np.asarray(u_upper, float), -_INF, _INF)
        self._vlo = np.concatenate([np.tile(lo, N), np.zeros(N * n_s)])
        self._vup = np.concatenate([np.tile(up, N), np.full(N * n_s, _INF)])
        self._C = np.zeros((n_s, n_x))
        self._A = np.zeros((N, n_x, n_x))
        self._B = np.zeros((N, n_x, n_u))
        self._model: Any = None
        self._stale = True   # condensed matrices need rebuilding
        self._restart = True  # the solver needs a new setup (matrices changed)

    @property
    def sizes(self) -> dict[str, int]:
        """Variables and constraint rows of the condensed QP (bounds included)."""
        return {"variables": int(self.n_v), "constraints": int(self.n_v + 2 * self.N * self.n_s),
                "dense_hessian_entries": int(self.n_v ** 2)}

    def set_dynamics(self, A: np.ndarray, B: np.ndarray) -> None:
        """Set ``A_k``, ``B_k`` (one for all stages, or one per stage)."""
        self._A = np.array(np.broadcast_to(np.asarray(A, float), (self.N, self.n_x, self.n_x)))
        self._B = np.array(np.broadcast_to(np.asarray(B, float), (self.N, self.n_x, self.n_u)))
        self._stale = True

    def set_soft_rows(self, C: np.ndarray) -> None:
        """Set the (scaled) soft rows ``C`` (n_s, n_x) of every stage."""
        self._C = np.asarray(C, float).copy()
        self._stale = True

    def prepare(self) -> None:
        """Form the condensed matrices now (else at the next solve)."""
        if self._stale:
            self._condense()

    def _condense(self) -> None:
        N, n, m, n_s = self.N, self.n_x, self.n_u, self.n_s
        Phi = np.empty((N + 1, n, n))
        G = np.zeros((N + 1, n, N * m))
        Phi[0] = np.eye(n)
        for k in range(N):
            Phi[k + 1] = self._A[k] @ Phi[k]
            G[k + 1] = self._A[k] @ G[k]
            G[k + 1][:, k * m:(k + 1) * m] += self._B[k]
        self._Phi, self._G = Phi, G
        QG = np.matmul(self._Qs, G)
        self._QG = QG.reshape((N + 1) * n, N * m)
        # stage by stage (small products): one large product would wake a multithreaded BLAS,
        # which on a busy machine costs more than the product itself
        Huu = np.matmul(G.transpose(0, 2, 1), QG).sum(axis=0) + self._Rbar
        H = np.zeros((self.n_v, self.n_v))
        H[:N * m, :N * m] = 0.5 * (Huu + Huu.T)
        H[N * m:, N * m:] = self._rho[1] * np.eye(N * n_s)
        self._H = H
        CG = np.matmul(self._C, G[1:]).reshape(N * n_s, N * m)
        I_s = np.eye(N * n_s)
        self._Acon = np.ascontiguousarray(np.vstack([np.hstack([CG, I_s]),
                                                     np.hstack([CG, -I_s])]))
        self._stale = False
        self._restart = True

    def solve(self, x_init: np.ndarray, x_ref: np.ndarray, *, affine: np.ndarray | None = None,
              u_ref: np.ndarray | None = None, soft_lower: np.ndarray | None = None,
              soft_upper: np.ndarray | None = None, warm: bool = True) -> QPSolution:
        """Solve; arguments as :meth:`SparseQP.solve`."""
        import time

        start = time.perf_counter()
        N, n, m, n_s = self.N, self.n_x, self.n_u, self.n_s
        if self._stale:
            self._condense()
        d = np.zeros((N + 1, n))
        if affine is not None:
            for k in range(N):
                d[k + 1] = self._A[k] @ d[k] + affine[k]
        base = self._Phi @ x_init + d                                   # (N+1, n)
        e = (base - x_ref).ravel()
        f = np.empty(self.n_v)
        f[:N * m] = self._QG.T @ e
        if u_ref is not None:
            f[:N * m] -= (u_ref @ self._R).ravel()
        f[N * m:] = self._rho[0]
        if n_s:
            cb = (base[1:] @ self._C.T).ravel()
            lo = np.tile(soft_lower, N) - cb
            up = np.tile(soft_upper, N) - cb
            blo = np.concatenate([self._vlo, np.maximum(lo, -_INF), np.full(N * n_s, -_INF)])
            bup = np.concatenate([self._vup, np.full(N * n_s, _INF), np.minimum(up, _INF)])
        else:
            blo, bup = self._vlo, self._vup
        try:
            if self._model is None or self._restart or not (warm and self.settings.warm_start):
                self._model = self._daqp.Model()
                self._model.settings = {"iter_limit": int(self.settings.max_iter),
                                        "primal_tol": self.settings.tol}
                flag = self._model.setup(self._H, f, self._Acon, bup, blo)
                flag = flag[0] if isinstance(flag, tuple) else flag
                if flag < 0:
                    raise ArithmeticError(f"daqp setup failed ({flag})")
                self._restart = False
            else:
                self._model.update(f=f, bupper=bup, blower=blo)
            v, fval, flag, info = self._model.solve()
        except (ValueError, ArithmeticError, RuntimeError, TypeError):
            self._model = None
            return self._failed(time.perf_counter() - start)
        elapsed = time.perf_counter() - start
        v = np.asarray(v, dtype=float)
        status = DAQP_OFFSET + int(flag)
        usable = status in USABLE_STATUS and v.shape == (self.n_v,) and bool(
            np.all(np.isfinite(v)))
        if not usable:
            self._model = None  # a fresh setup next time, not a warm start from a bad state
            return self._failed(elapsed, status, int(info.get("iterations", 0)))
        U = v[:N * m]
        X = base + (self._G @ U)
        lam = np.asarray(info.get("lam", np.zeros(0)), dtype=float)
        active = int(np.count_nonzero(lam[:N * m])) if lam.size else 0
        if lam.size > self.n_v:
            active += int(np.count_nonzero(lam[self.n_v:]))
        return QPSolution(status=status, usable=True, iterations=int(info.get("iterations", 0)),
                          solve_time=elapsed, cost=float(fval), x=X, u=U.reshape(N, m),
                          s=np.maximum(v[N * m:].reshape(N, n_s), 0.0), active=active)

    def _failed(self, elapsed: float, status: int = STATUS_ERROR,
                iterations: int = 0) -> QPSolution:
        nan = np.nan
        return QPSolution(status=status, usable=False, iterations=iterations,
                          solve_time=elapsed, cost=nan,
                          x=np.full((self.N + 1, self.n_x), nan),
                          u=np.full((self.N, self.n_u), nan),
                          s=np.full((self.N, self.n_s), nan), active=0)

    def reset(self) -> None:
        """Forget the active set (a fresh setup at the next solve)."""
        self._model = None


def make_qp(settings: SolverSettings, **kwargs: Any) -> SparseQP | CondensedQP:
    """The horizon QP for the chosen solver (keyword arguments as :class:`SparseQP`)."""
    cls = CondensedQP if settings.name == "daqp" else SparseQP
    return cls(settings=settings, **kwargs)
