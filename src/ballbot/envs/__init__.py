"""Ballbot environments for learning (Gymnasium), on the compiled loop (docs/environments.md).

``import ballbot.envs`` registers the environments with Gymnasium::

    import gymnasium as gym
    import ballbot.envs  # noqa: F401  (or: gym.make("ballbot.envs:ballbot/Balance-v0"))

    env = gym.make("ballbot/Balance-v0")
    vec = gym.make_vec("ballbot/Balance-v0", num_envs=256, vectorization_mode="vector_entry_point")

======================  =====================================================================
``spaces.py``           observation layout, spaces, action checks
``rewards.py``          the rewards: one compiled definition (``period_reward``)
``compiled.py``         the per-period bookkeeping in compiled code (actions, rewards,
                        terminations, references, observations)
``core.py``             N episodes of a task on the compiled stepper (shared by both envs)
``env.py``              the single environments (:class:`BallbotEnv`)
``vector.py``           the vector environment (:class:`BallbotVectorEnv`), autoreset
``randomization.py``    domain randomisation from a sweep spec's distributions
======================  =====================================================================

Gymnasium 1.x has no plugin entry points (``gymnasium.envs`` entry-point group of older
versions), so registration happens on import of this package.
"""

from __future__ import annotations

from ballbot.envs.env import BallbotEnv
from ballbot.envs.spaces import ActionError

ENV_IDS: dict[str, str] = {
    "ballbot/Balance-v0": "balance",
    "ballbot/Velocity-v0": "velocity",
    "ballbot/Waypoints-v0": "waypoints",
}
"""The registered ids and their tasks."""


def register() -> None:
    """Register the environments with Gymnasium (done on import; safe to repeat)."""
    from gymnasium.envs.registration import register as gym_register
    from gymnasium.envs.registration import registry

    for env_id, task in ENV_IDS.items():
        if env_id in registry:
            continue
        gym_register(id=env_id, entry_point="ballbot.envs.env:BallbotEnv",
                     vector_entry_point="ballbot.envs.vector:BallbotVectorEnv",
                     kwargs={"task": task})


register()

__all__ = ["ENV_IDS", "ActionError", "BallbotEnv", "register"]
