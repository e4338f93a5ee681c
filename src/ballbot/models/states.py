"""Names, units and sign conventions of the ballbot state, written down once.

Every plant of the package (the planar model of Pham et al. and the 3D models) uses the same
generalised coordinates and state vector, so that controllers, simulations and result files work
with any of them:

    q = [x, y, phi, theta, psi]
    state = [q, q_dot] = [x, y, phi, theta, psi, x_dot, y_dot, phi_dot, theta_dot, psi_dot]

Sign conventions are those of :mod:`ballbot.params`: x, y is the ball centre in the world frame;
phi, theta, psi are the body's Tait-Bryan angles with R = Rz(psi) Ry(theta) Rx(phi); phi > 0
tilts the top of the body towards -y, theta > 0 towards +x.
"""

from __future__ import annotations

from ballbot.core.signals import Signal

COORDINATES: tuple[Signal, ...] = (
    Signal("x", "m", "ball centre position along world x"),
    Signal("y", "m", "ball centre position along world y"),
    Signal("phi", "rad", "body roll about x (> 0 tilts the top towards -y)"),
    Signal("theta", "rad", "body pitch about y (> 0 tilts the top towards +x)"),
    Signal("psi", "rad", "body yaw about z (> 0 counter-clockwise seen from above)"),
)

STATE: tuple[Signal, ...] = COORDINATES + tuple(
    Signal(f"{s.name}_dot", f"{s.unit}/s", f"rate of {s.name}") for s in COORDINATES
)

STATE_NAMES: tuple[str, ...] = tuple(s.name for s in STATE)
STATE_UNITS: tuple[str, ...] = tuple(s.unit for s in STATE)
N_Q = len(COORDINATES)
N_X = len(STATE)

# Index of each state by name, for code that must be fast and still readable.
IX = {name: i for i, name in enumerate(STATE_NAMES)}


def state_index(name: str) -> int:
    """Index of a state by name; raises ``KeyError`` with the list of names."""
    try:
        return IX[name]
    except KeyError:
        raise KeyError(f"unknown state '{name}' (states: {', '.join(STATE_NAMES)})") from None


def actuator_signals(n: int, direct: bool = False) -> tuple[Signal, ...]:
    """Input signals of a plant: one torque per actuator."""
    if direct:
        return tuple(
            Signal(f"T_{ax}", "N m", f"drive torque on the ball about body {ax}")
            for ax in "xyz"
        )
    return tuple(
        Signal(f"tau_{i + 1}", "N m", f"torque of motor {i + 1} at its wheel axle")
        for i in range(n)
    )
