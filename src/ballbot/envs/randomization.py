"""Domain randomisation from a sweep file's distributions, drawn per episode.

A sweep spec (:mod:`ballbot.sweep.spec`, docs/sweep-file.md) describes distributions of robot
parameters, initial-state entries, disturbances (pushes), sensor noise, delays and the torque
limit on a base scenario. :class:`DomainRandomizer` draws one of its samples per episode with the
sweep's own parser and sampler: the episode's seed (from the environment's generator) takes the
place of the sweep's root seed, and :meth:`~ballbot.sweep.spec.SweepSpec.case` gives the perturbed
scenario, from which the environment takes the robot, the sensor model and its noise seed, the
computation delay, the pushes and the torque limit. The task still draws the initial state and
the goal. A sample the robot-file rules reject (an invalid run of the sweep) is drawn again.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError

_MAX_DRAWS = 20


@dataclass(frozen=True)
class EpisodeDraw:
    """What randomisation sets for one episode (None: the environment's own setting)."""

    robot: Any
    sensors: Any
    delay_steps: int
    pushes: tuple[Any, ...]
    torque_limit: float | None
    noise_seed: int | None
    values: dict[str, Any]


class DomainRandomizer:
    """Per-episode draws of a sweep spec's distributions.

    Parameters
    ----------
    sweep : str, Path or SweepSpec
        A built-in sweep name, a sweep file or a loaded spec.
    """

    def __init__(self, sweep: str | Path | Any) -> None:
        from ballbot.sweep.spec import SweepSpec, load_sweep

        self.spec = sweep if isinstance(sweep, SweepSpec) else load_sweep(sweep)

    @property
    def robot(self) -> Any:
        """The sweep's nominal robot."""
        return self.spec.base.robot

    def draw(self, rng: np.random.Generator) -> EpisodeDraw:
        """One episode's draw, from ``rng`` (the episode's generator).

        Raises
        ------
        BallbotInputError
            If no valid sample comes in a row of draws.
        """
        reason = ""
        for _ in range(_MAX_DRAWS):
            seed = int(rng.integers(0, 2**63 - 1))
            case = replace(self.spec, seed=seed).case(0)
            if case.scenario is None:
                reason = case.invalid
                continue
            sc = case.scenario
            return EpisodeDraw(robot=sc.robot, sensors=sc.sensors, delay_steps=sc.delay_steps,
                               pushes=tuple(sc.disturbances), torque_limit=sc.torque_limit,
                               noise_seed=sc.seed, values=dict(case.values))
        raise BallbotInputError(f"{self.spec.source_file}: no valid sample in {_MAX_DRAWS} "
                                f"draws (last: {reason})")
