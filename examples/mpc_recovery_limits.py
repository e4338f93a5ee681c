"""Largest pitch from which the linear MPC and the NMPC recover, per torque limit.

The recovery limit is found by bisection on the initial pitch of ``mpc-large-tilt`` and
``nmpc-large-tilt`` (same weights, horizon and sample time; only the prediction model differs),
each run 12 s long; a run recovers when it ends ``ok`` (no fall) with the pitch back within
1 deg of upright. docs/controller-mpc.md quotes
the table this prints. Needs the ``mpc`` extra (``pip install ".[mpc]"``); about 4 minutes.

    python examples/mpc_recovery_limits.py [--limits 20 40 80] [--resolution 0.25]
"""

from __future__ import annotations

import argparse
import math
import warnings

import ballbot as bb
from ballbot.overrides import load_scenario_with


def recovers(kind: str, torque_limit: float, pitch_deg: float, duration: float) -> bool:
    """Whether ``{kind}-large-tilt`` released at ``pitch_deg`` ends without a fall."""
    scenario, _ = load_scenario_with(
        f"{kind}-large-tilt", duration=duration,
        sets=[f"initial_state.theta_deg={pitch_deg}", f"simulation.torque_limit={torque_limit}"])
    result = bb.run_scenario(scenario)
    return result.status == "ok" and abs(math.degrees(result.state("theta")[-1])) < 1.0


def recovery_limit(kind: str, torque_limit: float, resolution: float,
                   duration: float) -> tuple[float, float]:
    """(largest pitch recovered, smallest pitch failed) [deg], ``resolution`` apart."""
    lo, hi = 1.0, 60.0
    if not recovers(kind, torque_limit, lo, duration):
        return 0.0, lo
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        if recovers(kind, torque_limit, mid, duration):
            lo = mid
        else:
            hi = mid
    return lo, hi


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--limits", type=float, nargs="+", default=[20.0, 40.0, 80.0],
                        help="torque limits [N m]")
    parser.add_argument("--resolution", type=float, default=0.25, help="bisection step [deg]")
    parser.add_argument("--duration", type=float, default=12.0, help="run length [s]")
    args = parser.parse_args()
    # the prediction models' NaN warnings after a fall are expected (the run stops there)
    warnings.filterwarnings("ignore", category=RuntimeWarning)
    print("| torque limit [N m] | mpc: recovers up to [deg] | nmpc: recovers up to [deg] |")
    print("|---:|---:|---:|")
    for limit in args.limits:
        row = [recovery_limit(k, limit, args.resolution, args.duration) for k in ("mpc", "nmpc")]
        print(f"| {limit:g} | " + " | ".join(f"{lo:.2f} (falls at {hi:.2f})" for lo, hi in row)
              + " |", flush=True)


if __name__ == "__main__":
    main()
