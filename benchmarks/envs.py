"""Throughput of the learning environments (issue 13): env-steps per second. Not a test.

``python benchmarks/run.py --envs`` (a section of the benchmark report), or alone:
``python benchmarks/envs.py [--json]``.

Timed in one process, each on the balance task of Pham's ball segway (3D model, 15 ms control
period, 1 ms RK4 steps, the robot file's sensors), random actions in residual mode (the base
controller keeps the robot up, so the episodes run to their end):

* the single env (``ballbot/Balance-v0``: one lane of the compiled stepper, Python ``step``);
* the vector env (:class:`ballbot.envs.vector.BallbotVectorEnv`) at 16, 256 and 4096
  environments, 2 threads;
* the common way: a Gymnasium ``MujocoEnv``-style environment on the project's MJCF
  (:func:`ballbot.crosscheck.mjcf`), MuJoCo stepping ``frame_skip = 15`` physics steps of
  1 ms per action from Python, one env (RK4, the MJCF's integrator, and MuJoCo's default
  semi-implicit Euler), the same torques through the same drive matrix.

An env-step is one control period of one environment.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from typing import Any

import numpy as np


class MujocoBalanceEnv:
    """A MujocoEnv-style balance env: MuJoCo steps ``frame_skip`` times per action.

    Observation: the package's 10-state from MuJoCo's ``qpos``/``qvel``; reward: the
    environments' upright term; terminated beyond 30 deg of tilt.
    """

    def __init__(self, integrator: str = "RK4", frame_skip: int = 15) -> None:
        import gymnasium as gym

        from ballbot.crosscheck import MujocoBallbot

        self.sim = MujocoBallbot("pham-ball-segway", timestep=1e-3, integrator=integrator)
        self.frame_skip = frame_skip
        self.action_space = gym.spaces.Box(-30.0, 30.0, (3,), np.float64)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (10,), np.float64)
        self.cos_fall = math.cos(math.radians(30.0))

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        rng = np.random.default_rng(seed)
        x0 = np.zeros(10)
        x0[2:4] = rng.uniform(-0.03, 0.03, 2)
        self.sim.reset(x0)
        return self.sim.state(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        a = np.clip(np.asarray(action, dtype=float), -30.0, 30.0)
        self.sim.set_actuator_torques(a)
        self.sim.step(self.frame_skip)
        x = self.sim.state()
        c = math.cos(x[2]) * math.cos(x[3])
        reward = 1.0 - (math.acos(min(c, 1.0)) / math.radians(30.0)) ** 2
        return x, reward, c < self.cos_fall, False, {}


def _rate(step: Any, n_envs: int, seconds: float) -> float:
    """Env-steps per second of ``step()`` (best of three windows of ``seconds``)."""
    best = 0.0
    for _ in range(3):
        k = 0
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            step()
            k += 1
        best = max(best, k * n_envs / (time.perf_counter() - t0))
    return best


def env_throughput(sizes: tuple[int, ...] = (16, 256, 4096), threads: int = 2,
                   seconds: float = 1.0) -> dict[str, Any]:
    """The env-steps per second of each path (module docstring)."""
    import ballbot.envs  # noqa: F401
    from ballbot.envs import BallbotEnv
    from ballbot.envs.vector import BallbotVectorEnv

    out: dict[str, Any] = {"load_average_before": os.getloadavg()}
    rng = np.random.default_rng(0)
    env = BallbotEnv("balance", residual=True)
    env.reset(seed=0)
    actions = rng.uniform(-1.0, 1.0, (64, 3))
    state = {"k": 0}

    def single() -> None:
        k = state["k"] = state["k"] + 1
        _, _, term, trunc, _ = env.step(actions[k % 64])
        if term or trunc:
            env.reset()

    single()
    out["single env"] = _rate(single, 1, seconds)
    for n in sizes:
        vec = BallbotVectorEnv("balance", n, threads=threads, residual=True)
        vec.reset(seed=0)
        acts = rng.uniform(-1.0, 1.0, (n, 3))
        vec.step(acts)
        out[f"vector env N={n}, {threads} threads"] = _rate(lambda v=vec, a=acts: v.step(a),
                                                            n, seconds)
        vec.close()
    try:
        import mujoco  # noqa: F401
    except ImportError:
        out["mujoco"] = "skipped: mujoco is not installed"
    else:
        for integrator in ("RK4", "Euler"):
            mj = MujocoBalanceEnv(integrator)
            mj.reset(seed=0)
            ctrl = _lqr()

            def mj_step(m: MujocoBalanceEnv = mj, ctrl: Any = ctrl) -> None:
                x = m.sim.state()
                _, _, term, _, _ = m.step(ctrl(x))
                if term:
                    m.reset()

            out[f"mujoco env ({integrator}, frame_skip 15), 1 env"] = _rate(mj_step, 1, seconds)
    out["load_average_after"] = os.getloadavg()
    mj_rates = [v for k, v in out.items() if k.startswith("mujoco env")]
    if mj_rates:
        out["ratios"] = {k: v / max(mj_rates) for k, v in out.items()
                         if isinstance(v, float) and not k.startswith("mujoco")}
    return out


def _lqr() -> Any:
    """A cheap balancing policy for the MuJoCo env (the LQR's state gain, no integrators):
    keeps its episodes long so the timing is of stepping, not of resets."""
    import ballbot as bb

    d = bb.design("pham-ball-segway", "lqr", dt=0.015)
    return lambda x: d.u0 - d.K @ x


if __name__ == "__main__":
    report = env_throughput()
    if "--json" in sys.argv:
        print(json.dumps(report, indent=2, default=float))
    else:
        for key, value in report.items():
            print(f"{key:<45} {value if not isinstance(value, float) else f'{value:,.0f}'}")
