"""Train PPO (stable-baselines3) on ``ballbot/Balance-v0`` in residual mode. Not run in CI.

``pip install "ballbot[rl]"`` (stable-baselines3, which pulls torch), then::

    python examples/train_ppo.py --steps 200000 --envs 16 --out ppo-balance

The policy's action is added to Pham's double-loop controller's torques (residual mode, as
learning work on real ballbots does); observations are what the robot measures. The vector env
is the compiled batch (:class:`ballbot.envs.vector.BallbotVectorEnv`) behind
stable-baselines3's VecEnv interface. ``--direct``: the action is the wheel torques alone (no
base controller: PPO must learn to balance). Writes ``OUT/learning_curve.png`` (mean episode
return per rollout), ``OUT/summary.json``, ``OUT/model.zip`` and prints the success rate of 100
seeded evaluation episodes (no fall over the episode) and, for comparison, that of the zero
action on the same seeds. torch runs on ``--torch-threads`` CPU threads (default 1).
Measured runs: docs/environments.md.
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
    ap.add_argument("--torch-threads", type=int, default=1,
                    help="torch's CPU threads (1 on a shared machine)")
    ap.add_argument("--eval-episodes", type=int, default=100)
    ap.add_argument("--direct", action="store_true",
                    help="the action is the wheel torques alone (no base controller)")
    args = ap.parse_args()

    import json
    import time

    import torch

    torch.set_num_threads(args.torch_threads)
    t_start = time.perf_counter()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecEnv, VecNormalize

    from ballbot.envs import BallbotEnv
    from ballbot.envs.vector import BallbotVectorEnv

    options = dict(residual=not args.direct, episode_seconds=10.0)
    mode = "direct torques" if args.direct else "residual"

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
            obs, r = obs.copy(), r.copy()  # the core's arrays: the next step overwrites them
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
            r = self.training_env.get_original_reward()  # the env's reward, not normalised
            d = self.locals["dones"]
            self._ret = r.copy() if self._ret is None else self._ret + r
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
    t_train = time.perf_counter() - t_start
    args.out.mkdir(parents=True, exist_ok=True)
    model.save(args.out / "model.zip")
    if curve.points:
        s, ret = zip(*curve.points, strict=True)
        fig, ax = plt.subplots(figsize=(5.0, 3.0))
        ax.plot(s, ret)
        ax.set_xlabel("env-steps")
        ax.set_ylabel("mean episode return")
        ax.set_title(f"PPO ({mode}) on ballbot/Balance-v0", fontsize=10)
        fig.tight_layout()
        fig.savefig(args.out / "learning_curve.png", dpi=80)
    venv.training = False
    env = BallbotEnv("balance", **options)

    def evaluate(policy) -> tuple[int, float]:
        """Episodes balanced (no fall to the end) and mean return over the seeded episodes."""
        wins, total = 0, 0.0
        for seed in range(args.eval_episodes):
            obs, _ = env.reset(seed=10_000 + seed)
            done = False
            while not done:
                obs, r, term, trunc, info = env.step(policy(obs))
                total += r
                done = term or trunc
            wins += info["success"]
        return wins, total / args.eval_episodes

    def ppo(obs):
        return model.predict(venv.normalize_obs(obs[None]), deterministic=True)[0][0]

    wins, mean_return = evaluate(ppo)
    # zero action: the base controller alone (residual), no torque at all (direct)
    base_wins, base_return = evaluate(lambda obs: np.zeros(3))
    summary = {"steps": args.steps, "direct": args.direct, "envs": args.envs, "seed": args.seed,
               "train_wall_s": round(t_train, 1),
               "total_wall_s": round(time.perf_counter() - t_start, 1),
               "eval_episodes": args.eval_episodes, "ppo_success": int(wins),
               "ppo_mean_return": mean_return, "base_success": int(base_wins),
               "base_mean_return": base_return, "curve": curve.points}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1))
    n = args.eval_episodes
    print(f"PPO ({mode}): {wins}/{n} seeded episodes balanced, mean return {mean_return:.2f}")
    print(f"zero action: {base_wins}/{n}, mean return {base_return:.2f}")
    print(f"training wall time {t_train:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
