"""The raw sensors and the estimator: one IMU sample, the latest estimate, the recorded rows.

As :meth:`ballbot.simulation.loop._Hardware.imu_sample` (the order in the loop's module
docstring): the right-hand side of the segment that ends at the sample (its held torques and
active disturbances) gives ``x_dot``; the raw reading law (``_imu_step``, printed from
:func:`ballbot.imu.reading_definition`) reads the sample's 12 pre-drawn normals and walks its
biases; the estimator law (``_est_step``) steps on the reading with the held torque demand. The
per-run tables are a Raw of :mod:`ballbot.fastsim.layouts`; the laws' rows are the lanes' rows
(``row0 + lane``), as the controller's.
"""

from numba import njit

from ballbot.fastsim.kernel.common import _JIT_NO_RC, _deriv_one
from ballbot.fastsim.kernel.generated import (
    N_X,
    _est_reset,
    _est_signals_out,
    _est_step,
    _imu_reset,
    _imu_step,
)


@njit(**_JIT_NO_RC)
def _raw_reset(raw, row):
    """Row ``row`` of the estimator and the raw reading where a run starts."""
    _imu_reset(raw.imu.params, raw.imu.state, row)
    _est_reset(raw.est.params, raw.est.state, row)


@njit(**_JIT_NO_RC)
def _raw_sample(raw, rec, r, row, k, t, x1, T1, p1, a, qbuf, wa, held, yin, xdot, reading,
                est):
    """IMU sample ``k`` of run r (law row ``row``) at time t, state x1 and wheel angles wa: the
    reading (``reading``) and the estimate (``est``) for the held torque demand ``held``.

    ``T1`` (drive torque on the ball), ``a`` (Active disturbances or None) and ``qbuf`` are the
    last segment's: ``x_dot`` (into ``xdot``) is its right-hand side at (t, x1). ``yin`` is
    scratch of ``2 N_X + n_u``. The sample's row of ``rec.imu`` gets t, the reading, zero held
    torques (the command that follows writes them: :func:`_raw_hold`) and the truth.
    """
    n_u = wa.shape[0]
    for m in range(qbuf.shape[0]):
        qbuf[m] = 0.0
    _deriv_one(x1, T1, p1, a, qbuf, xdot)
    for i in range(N_X):
        yin[i] = x1[i]
        yin[N_X + i] = xdot[i]
    for i in range(n_u):
        yin[2 * N_X + i] = wa[i]
    z = raw.noise[r, k if raw.noise.shape[1] > 1 else 0]
    _imu_step(raw.imu.params, raw.imu.state, raw.imu.work, yin, z, reading, raw.imu.signals,
             row)
    _est_step(raw.est.params, raw.est.state, raw.est.work, reading, held, est, raw.est.signals,
             row)
    q = rec.offset[r]
    if q < 0 or k >= rec.imu.shape[1]:
        return
    out = rec.imu[q, k]
    out[0] = t
    n_r = reading.shape[0]
    for i in range(n_r):
        out[1 + i] = reading[i]
    for i in range(n_u):
        out[1 + n_r + i] = 0.0
    for i in range(N_X):
        out[1 + n_r + n_u + i] = x1[i]


@njit(**_JIT_NO_RC)
def _raw_hold(rec, r, k, held):
    """The torque demand held from IMU sample ``k`` of run r on (``RawPath.hold``)."""
    q = rec.offset[r]
    if q < 0 or k >= rec.imu.shape[1]:
        return
    out = rec.imu[q, k]
    n_r = out.shape[0] - 1 - held.shape[0] - N_X
    for i in range(held.shape[0]):
        out[1 + n_r + i] = held[i]


@njit(**_JIT_NO_RC)
def _raw_record(rec, r, row_i, raw, row, reading, est):
    """Recorded row ``row_i`` of run r: the latest reading, estimate and estimator signals."""
    q = rec.offset[r]
    if q < 0 or row_i >= rec.raw.shape[1]:
        return
    out = rec.raw[q, row_i]
    n_r = reading.shape[0]
    for i in range(n_r):
        out[i] = reading[i]
    for i in range(N_X):
        out[n_r + i] = est[i]
    _est_signals_out(raw.est.signals, row, out[n_r + N_X:])
