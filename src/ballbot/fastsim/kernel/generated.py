"""What the generator prints into the kernel module (stubs: the interface the other files use).

Not part of the kernel: :mod:`ballbot.fastsim.compiled` prints these names for one model
structure and one controller law, before the template files.

* the status codes, one per entry of :data:`ballbot.simulation.grid.STATUSES`;
* the model block (:mod:`ballbot.fastsim.model_source`): the sizes, the state indices, the
  model's generated equations as ``rhs_one`` (one rollout), ``rk4_step_one`` (a whole RK4 step,
  scheduled), ``rhs_lanes`` (``LANES`` rollouts, vectorised), ``prepare_parameters``,
  ``external_jacobians``, ``drive_jacobian`` and ``drive_lanes`` (its ``LANES`` version);
* the law block (:mod:`ballbot.targets.numba_source`): the controller's law printed from its one
  definition, its records' fields, and the names the loops call, ``_law_reset``, ``_law_step``
  and ``_law_signals_out`` (and ``law_reset``, ``law_step`` for Python);
* the raw path's block: the estimator's law (``_est_reset``, ``_est_step``,
  ``_est_signals_out``) and the raw reading's (``_imu_reset``, ``_imu_step``), printed the same
  way, or stubs of these
  names in a kernel without a raw path (the loops then never compile a call of them).
"""

from numba import njit

OK, FELL, DIVERGED, FAILED = range(4)

N_Q = 5
N_X = 10
N_P = 24
N_PX = 24
N_Y = 10
LANES = 16
W_ROWS = 1
I_X, I_Y, I_PHI, I_THETA, I_PSI, I_XD, I_YD, I_PSID = 0, 1, 2, 3, 4, 5, 6, 9


@njit
def rhs_one(x, T, Q, p, dx):
    """dx = f(x, T, Q, p) for one rollout (all arrays contiguous float64)."""
    raise NotImplementedError


@njit
def rk4_step_one(x, T, Q, p, h, hh, h6, xn):
    """xn = one RK4 step of length h from x for one rollout, T and Q the same at all stages.

    hh = 0.5 * h and h6 = h / 6.0; the arithmetic of the four rhs_one calls and the
    combinations of run_block_rk4, printed as one scheduled straight line (bitwise the same).
    """
    raise NotImplementedError


@njit
def rhs_lanes(x, T, Q, p, dx, W):
    """The same for LANES rollouts, lane-minor; W is scratch of W_ROWS * LANES floats."""
    raise NotImplementedError


@njit
def prepare_parameters(p, px):
    """px = [p, the model's parameter-only subexpressions] (N_PX entries)."""
    raise NotImplementedError


@njit
def external_jacobians(x, p):
    """(J0, J1, Jw), each 3 x N_Q row-major, flattened into one tuple."""
    raise NotImplementedError


@njit
def drive_jacobian(x, p):
    """A = d omega_rel / d q_dot, 3 x N_Q row-major, as a tuple of floats (wheel speeds)."""
    raise NotImplementedError


@njit
def drive_lanes(x, p, dx, W):
    """drive_jacobian of LANES rollouts into dx (3 x N_Q rows of LANES), lane-minor; W is
    scratch of W_ROWS * LANES floats."""
    raise NotImplementedError


@njit
def _law_reset(params, state, row):
    """The law's ``reset`` on row ``row`` of its parameter and state records."""
    raise NotImplementedError


@njit
def _law_step(params, state, work, y, r, u, signals, row):
    """The law's ``step`` on row ``row`` of its records: measurement y, reference r, command u."""
    raise NotImplementedError


@njit
def _law_signals_out(signals, row, out):
    """out = the entries of row ``row`` of the signal record, field by field, in order."""
    raise NotImplementedError



@njit
def _est_reset(params, state, row):
    """The estimator law's ``reset`` (the raw path; stubs without one: never compiled)."""
    raise NotImplementedError


@njit
def _est_step(params, state, work, y, r, u, signals, row):
    """The estimator law's ``step``: raw reading y, last command r, estimate u."""
    raise NotImplementedError


@njit
def _est_signals_out(signals, row, out):
    """out = the entries of row ``row`` of the estimator's signal record, in order."""
    raise NotImplementedError


@njit
def _imu_reset(params, state, row):
    """The raw reading law's ``reset`` (biases at their constants)."""
    raise NotImplementedError


@njit
def _imu_step(params, state, work, y, r, u, signals, row):
    """The raw reading law's ``step``: y = [x, x_dot, wheel angles], r = the 12 draws,
    u = the raw reading."""
    raise NotImplementedError


@njit
def _sens_reset(params, state, row):
    """The sensor law's ``reset`` (the next sample is the run's first)."""
    raise NotImplementedError


@njit
def _sens_step(params, state, work, y, r, u, signals, row):
    """The sensor law's ``step``: y = [x, wheel angles, true wheel speeds], r = the 6 draws,
    u = what the controller receives."""
    raise NotImplementedError
