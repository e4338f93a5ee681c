"""N environments stepped together in compiled code: Gymnasium's vector API.

:class:`BallbotVectorEnv` is a :class:`gymnasium.vector.VectorEnv` over one
:class:`~ballbot.envs.core.EnvCore` of N environments: one call of :meth:`step` advances all
of them by one control period in the compiled stepper (blocks of 16 lanes, ``threads`` worker
threads). Sub-environment i is seeded as ``seed + i`` (as Gymnasium's ``SyncVectorEnv`` seeds
its copies), so it runs the same episodes as a :class:`~ballbot.envs.BallbotEnv` reset with
``seed + i``, with the same numbers for the same actions.

Autoreset: ``AutoresetMode.NEXT_STEP`` (Gymnasium's default). A sub-environment whose episode
ended at a step is reset at the next :meth:`step` call: that call ignores its action and returns
its first observation of the new episode, reward 0 and ``terminated = truncated = False``.
``infos`` holds per-environment arrays (``status`` code, ``success`` where an episode ended,
with ``_success`` its mask).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ballbot.envs.core import EnvCore
from ballbot.envs.spaces import action_space, observation_space


class BallbotVectorEnv(VectorEnv):
    """N ballbot environments of one task (parameters: :class:`ballbot.envs.BallbotEnv`).

    Parameters
    ----------
    task : str
    num_envs : int
    threads : int
        Worker threads of the compiled stepper.
    **options
        As :class:`~ballbot.envs.BallbotEnv`.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, task: str = "balance", num_envs: int = 16, *, threads: int = 1,
                 **options: Any) -> None:
        self.core = EnvCore(task, num_envs, threads=threads, **options)
        self.num_envs = self.core.n
        self.single_observation_space = observation_space(task, self.core.privileged)
        self.single_action_space = action_space(self.core.bound)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self.dt = self.core.dt
        self._rngs = [seeding.np_random(None)[0] for _ in range(self.num_envs)]
        self._autoreset = np.zeros(self.num_envs, bool)

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"reset needs {n} seeds, got {len(seeds)}")
        for i, s in enumerate(seeds):
            if s is not None or seed is None:
                self._rngs[i] = seeding.np_random(s)[0]
            self.core.reset(i, self._rngs[i])
        self._autoreset[:] = False
        return self.core.observations(), self._infos()

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        resetting = self._autoreset
        active = None
        if resetting.any():
            for i in np.flatnonzero(resetting):
                self.core.reset(int(i), self._rngs[i])
            active = ~resetting
        obs, r, term, trunc, success = self.core.step(actions, active)
        done = self._autoreset = term | trunc  # a new array: the core's are overwritten
        infos = self._infos()
        infos["success"] = success.copy()
        infos["_success"] = done.copy()
        return obs.copy(), r.copy(), term.copy(), trunc.copy(), infos

    def _infos(self) -> dict[str, Any]:
        return {"status": self.core.stepper.env.status.copy()}

    def close_extras(self, **kwargs: Any) -> None:
        self.core.close()
