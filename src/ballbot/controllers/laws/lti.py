"""The discrete LTI law with its input maps, saturation and anti-windup (law subset).

Every linear controller of the package (Pham's double loop, the full-state LQR, Zhou and Hong's
multi-loop controller, the open loop) is this law with its own matrices; the matrices, their
meaning and the record layouts are in :mod:`ballbot.controllers.lti`. Per sample:

    w        = [y; r], then the input maps (heading frame, yaw wrap)
    xh       = the controller state, its frame pairs turned into the heading frame
    u_cmd    = u0 + C xh + D w                 (o.demand)
    u        = clip(u_cmd, -u_max, u_max)
    z        = z0 + Cz xh + Dz w               (o.z: named signal outputs)
    dxh      = A_delta xh + B w, entry j held at 0 where a clipped output i would be driven
               further into its limit: sign(u_cmd_i) AW[i, j] dxh_j > 0
    xc      += dxh, its frame pairs turned back into the world frame

and on the first sample after a reset ``xc = xc0 + X0 y`` first (bumpless start).
"""

from __future__ import annotations

import math

from ballbot.controllers.laws.common import (
    clip,
    rotate_to_heading,
    rotate_to_world,
    sign,
    wrap,
)
from ballbot.law.types import Command, Measurement, Params, Reference, Signals, State, Work
from ballbot.models.states import IX, N_X

N_R = 6
I_X = IX["x"]
I_Y = IX["y"]
I_XD = IX["x_dot"]
I_YD = IX["y_dot"]
I_PSI = IX["psi"]


def reset(p: Params, s: State) -> None:
    """Zero the controller state; the next sample starts it from ``xc0 + X0 y``."""
    s.started[0] = 0
    for i in range(s.xc.shape[0]):
        s.xc[i] = 0.0


def step(p: Params, s: State, w: Work, y: Measurement, r: Reference, u: Command,
         o: Signals) -> None:
    """One sample of the law (module docstring)."""
    n_c = s.xc.shape[0]
    n_u = u.shape[0]
    n_w = w.w.shape[0]
    for i in range(N_X):
        w.w[i] = y[i]
    for i in range(N_R):
        w.w[N_X + i] = r[i]
    c = 1.0
    sn = 0.0
    if p.yaw_frame != 0:
        c = math.cos(y[I_PSI])
        sn = math.sin(y[I_PSI])
        rotate_to_heading(w.w, I_X, I_Y, c, sn)
        rotate_to_heading(w.w, I_XD, I_YD, c, sn)
        rotate_to_heading(w.w, N_X, N_X + 1, c, sn)
        rotate_to_heading(w.w, N_X + 2, N_X + 3, c, sn)
    if p.wrap_yaw != 0:
        w.w[I_PSI] = r[4] + wrap(y[I_PSI] - r[4])
    if s.started[0] == 0:
        for i in range(n_c):
            acc = p.xc0[i]
            for j in range(N_X):
                acc += p.X0[i, j] * y[j]
            s.xc[i] = acc
        s.started[0] = 1
    for i in range(n_c):
        w.xh[i] = s.xc[i]
    if p.yaw_frame != 0:
        for k in range(p.pairs.shape[0]):
            rotate_to_heading(w.xh, p.pairs[k, 0], p.pairs[k, 1], c, sn)
    saturated = 0.0
    for i in range(n_u):
        acc = p.u0[i]
        for j in range(n_c):
            acc += p.C[i, j] * w.xh[j]
        for j in range(n_w):
            acc += p.D[i, j] * w.w[j]
        o.demand[i] = acc
        u[i] = clip(acc, -p.u_max[i], p.u_max[i])
        if abs(acc) > p.u_max[i]:
            saturated = 1.0
    for i in range(o.z.shape[0]):
        acc = p.z0[i]
        for j in range(n_c):
            acc += p.Cz[i, j] * w.xh[j]
        for j in range(n_w):
            acc += p.Dz[i, j] * w.w[j]
        o.z[i] = acc
    for j in range(n_c):
        acc = 0.0
        for k in range(n_c):
            acc += p.A_delta[j, k] * w.xh[k]
        for k in range(n_w):
            acc += p.B[j, k] * w.w[k]
        w.dx[j] = acc
        o.held[j] = 0.0
    if p.anti_windup != 0 and saturated != 0.0:
        for j in range(n_c):
            for i in range(n_u):
                if abs(o.demand[i]) > p.u_max[i] and \
                        sign(o.demand[i]) * p.AW[i, j] * w.dx[j] > 0.0:
                    o.held[j] = 1.0
            if o.held[j] != 0.0:
                w.dx[j] = 0.0
    if p.yaw_frame != 0:
        for k in range(p.pairs.shape[0]):
            rotate_to_world(w.dx, p.pairs[k, 0], p.pairs[k, 1], c, sn)
    for j in range(n_c):
        s.xc[j] = s.xc[j] + w.dx[j]
        o.xc[j] = s.xc[j]
    o.saturated[0] = saturated
