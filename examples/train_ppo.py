"""Train PPO (stable-baselines3) on ``ballbot/Balance-v0`` in residual mode. Not run in CI.

``pip install "ballbot[rl]"`` (stable-baselines3, which pulls torch), then::

    python examples/train_ppo.py --steps 200000 --envs 16 --out ppo-balance

The policy's action is added to Pham's double-loop controller's torques (residual mode, as
learning work on real ballbots does); observations are what the robot measures. The vector env
is the compiled batch (:class:`ballbot.envs.vector.BallbotVectorEnv`) behind
stable-baselines3's VecEnv interface. Writes ``OUT/learning_curve.png`` (mean episode return
per rollout), ``OUT/model.zip`` and prints the success rate of 100 seeded evaluation episodes
(no fall over the episode).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--envs", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("ppo-balance"))
    args = ap.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecEnv, VecNormalize

    from ballbot.envs import BallbotEnv
    from ballbot.envs.vector import BallbotVectorEnv

    options = dict(residual=True, episode_seconds=10.0)

    class SB3Vec(VecEnv):
        """stable-baselines3's VecEnv over the compiled vector env (SB3 resets in the same
        step and keeps the last observation in ``terminal_observation``)."""

        def __init__(self, n: int) -> None:
            self.env = BallbotVectorEnv("balance", n, threads=2, **options)
            super().__init__(n, self.env.single_observation_space,
                             self.env.single_action_space)
            self._actions = None

        def reset(self):
            obs, _ = self.env.reset(seed=args.seed)
            return obs

        def step_async(self, actions):
            self._actions = actions

        def step_wait(self):
            core = self.env.core
            obs, r, term, trunc, _ = core.step(self._actions)
            done = term | trunc
            infos = [{} for _ in range(self.num_envs)]
            for i in np.flatnonzero(done):
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(trunc[i])
                core.reset(int(i), self.env._rngs[i])
                obs[i] = core.observations(slice(i, i + 1))[0]
            return obs, r, done, infos

        def close(self):
            self.env.close()

        def get_attr(self, name, indices=None):
            return [getattr(self.env, name)] * self.num_envs

        def set_attr(self, name, value, indices=None):
            setattr(self.env, name, value)

        def env_method(self, name, *a, indices=None, **k):
            return [None] * self.num_envs

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * self.num_envs

    class Curve(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.points: list[tuple[int, float]] = []
            self._ret = None
            self._done: list[float] = []

        def _on_step(self) -> bool:
            r = self.locals["rewards"]
            d = self.locals["dones"]
            self._ret = r if self._ret is None else self._ret + r
            for i in np.flatnonzero(d):
                self._done.append(float(self._ret[i]))
                self._ret[i] = 0.0
            return True

        def _on_rollout_end(self) -> None:
            if self._done:
                self.points.append((self.num_timesteps, float(np.mean(self._done))))
                self._done = []

    venv = VecNormalize(SB3Vec(args.envs), norm_obs=True, norm_reward=True)
    model = PPO("MlpPolicy", venv, seed=args.seed, n_steps=256, batch_size=1024, verbose=0)
    curve = Curve()
    model.learn(total_timesteps=args.steps, callback=curve)
    args.out.mkdir(parents=True, exist_ok=True)
    model.save(args.out / "model.zip")
    if curve.points:
        s, ret = zip(*curve.points, strict=True)
        plt.plot(s, ret)
        plt.xlabel("env-steps")
        plt.ylabel("mean episode return")
        plt.title("PPO residual on ballbot/Balance-v0")
        plt.savefig(args.out / "learning_curve.png", dpi=120)
    venv.training = False
    env = BallbotEnv("balance", **options)
    wins = 0
    for seed in range(100):
        obs, _ = env.reset(seed=10_000 + seed)
        done = False
        while not done:
            a, _ = model.predict(venv.normalize_obs(obs[None]), deterministic=True)
            obs, _, term, trunc, info = env.step(a[0])
            done = term or trunc
        wins += info["success"]
    print(f"success rate over 100 seeded episodes: {wins}%")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
