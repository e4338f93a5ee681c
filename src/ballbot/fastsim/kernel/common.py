"""Imports, compile options and the small pieces every part uses (tilt, disturbance forces).

Layout of a block: ``L`` rollouts integrated in lock-step on one time grid, ``L = 1`` (a lone
rollout) or ``L = LANES``. Per-lane vectors are stored lane-minor: entry ``i`` of lane ``j`` is
at ``a[i * L + j]``, so that the model's arithmetic vectorises across lanes (``rhs_lanes``); the
transcendental functions (libm ``sin``, ``cos``, ``tanh``) are evaluated per lane, so every lane
computes exactly what ``rhs_one`` computes for its rollout alone: a block and ``L`` single runs
give bitwise identical numbers.
"""

import math

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

from ballbot.fastsim.kernel.generated import N_Q, external_jacobians, rhs_one

# The template's own functions (names with a leading underscore) are called from compiled code
# only and get no CPython wrapper: numba would compile one per function, unboxing every argument
# (a named tuple of arrays: dozens of calls), which took about 12 % of the first compile. Such a
# function cannot be called from Python (numba crashes the interpreter): call the entry points
# (``_JIT_ENTRY``: the loops) and the printed model and law functions, which keep theirs.
_JIT_ENTRY = dict(cache=True, error_model="numpy", nogil=True, no_cfunc_wrapper=True)
_JIT = dict(_JIT_ENTRY, no_cpython_wrapper=True)
# For leaf functions that only read and write the arrays they are given and allocate nothing:
# no reference counting. numba otherwise increments and decrements (atomically) the count of
# the array arguments on each call (~40 atomic operations in the controller's sample, which
# took it from ~245 to ~410 ns per call, measured alone). Same arithmetic; an allocation in
# such a function fails at compile time.
_JIT_NO_RC = dict(_JIT, _nrt=False)
# The loops allocate nothing either (their work arrays come from the caller): the same, for the
# entry points (about 0.5 s less LLVM in the first compile: ~400 reference-count calls).
_JIT_ENTRY_NO_RC = dict(_JIT_ENTRY, _nrt=False)
_EPS = 2.220446049250313e-16


@intrinsic
def _unliteral(typingctx, v):
    """``v`` typed without its literal: ``_unliteral(0)`` is an int64 like any other.

    numba compiles a function that compiled code calls once for each literal argument value
    (a constant ``0`` and a variable holding an int are two compiles); a constant passed
    through here shares the compile made for the variables.
    """
    ty = types.unliteral(v)

    def codegen(context, builder, sig, args):
        return context.cast(builder, args[0], v, ty)

    return ty(v), codegen


@njit(**_JIT)
def _cos_product(phi, theta):
    """cos(tilt) = cos(phi) cos(theta)."""
    return math.cos(phi) * math.cos(theta)


@njit(**_JIT)
def _tilt_bound(cmin, cos_fall):
    """Below this |phi| + |theta| [rad] a state is neither fallen nor a new peak tilt.

    min(fall tilt, peak tilt so far) less 1e-9 rad, so that rounding of the cosines never
    decides otherwise than the exact test would.
    """
    peak = math.acos(min(1.0, max(-1.0, cmin)))
    fall = math.acos(cos_fall) if cos_fall >= -1.0 else np.inf
    bound = min(peak, fall) - 1e-9
    return bound if fall > 1e-6 else -1.0


@njit(**_JIT)
def _generalized_force(x1, p1, n, on, force, height, torque, q_out):
    """q_out = sum over the disturbances d < n with on[d] of J_P^T F + J_w^T tau (one rollout;
    force [N] at height [m] on the body axis, torque [N m], both (D, 3))."""
    any_active = False
    for m in range(N_Q):
        q_out[m] = 0.0
    for d in range(n):
        if on[d]:
            any_active = True
    if not any_active:
        return
    jac = external_jacobians(x1, p1)
    for d in range(n):
        if not on[d]:
            continue
        h = height[d]
        for m in range(N_Q):
            acc_f = 0.0
            acc_t = 0.0
            for i in range(3):
                acc_f += (jac[i * N_Q + m] + h * jac[3 * N_Q + i * N_Q + m]) * force[d, i]
                acc_t += jac[6 * N_Q + i * N_Q + m] * torque[d, i]
            q_out[m] += acc_f + acc_t


@njit(**_JIT)
def _deriv_one(x1, T1, p1, a, qbuf, dx):
    """State derivative of one rollout with its active disturbances ``a`` (an Active, or None:
    the batch has none); with none active ``qbuf`` must hold zeros."""
    if a is not None and a.any:
        _generalized_force(x1, p1, a.n, a.on, a.force, a.height, a.torque, qbuf)
    rhs_one(x1, T1, qbuf, p1, dx)
