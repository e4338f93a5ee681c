"""Throughput of the learning environments (issue 13): env-steps per second. Not a test.

``python benchmarks/run.py --envs`` (a section of the benchmark report), or alone:
``python benchmarks/envs.py [--json]``.

Timed in one process, each on the balance task of Pham's ball segway (3D model, 15 ms control
period, 1 ms RK4 steps, the robot file's sensors), random actions in residual mode (the base
controller keeps the robot up, so the episodes run to their end):

* the single env (``ballbot/Balance-v0``: one lane of the compiled stepper, Python ``step``);
* the vector env (:class:`ballbot.envs.vector.BallbotVectorEnv`) at 16, 256 and 4096
  environments, 2 threads, and at 4096 in the ``fast`` math mode (``math_mode="fast"``: the
  plant's ``sin``, ``cos`` and ``tanh`` in vector code, docs/performance.md);
* the common way: a Gymnasium ``MujocoEnv``-style environment on the project's MJCF
  (:func:`ballbot.crosscheck.mjcf`), MuJoCo stepping ``frame_skip = 15`` physics steps of
  1 ms per action from Python, one env (RK4, the MJCF's integrator, and MuJoCo's default
  semi-implicit Euler), the same torques through the same drive matrix: an LQR episode's
  torques replayed (:func:`_lqr_plan`), so that no policy is timed.

An env-step is one control period of one environment. Each path is timed per wall-clock second
and per CPU-second of the process (:func:`_rate`): on the shared development machine the
second is the load-independent one.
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

    As Gymnasium's ``MujocoEnv`` environments do: the observation is ``qpos`` and ``qvel``
    concatenated, the reward and termination read MuJoCo's body frame after the step (``xmat``,
    computed at the last physics step's start): the environments' upright term, terminated
    beyond 30 deg of tilt. The package's 10-state (``state_from_mujoco``, ~50 us in Python) is
    not computed per step: that is a policy's business, not the env's.
    """

    def __init__(self, integrator: str = "RK4", frame_skip: int = 15) -> None:
        import gymnasium as gym
        import mujoco

        from ballbot.crosscheck import MujocoBallbot

        self.sim = MujocoBallbot("pham-ball-segway", timestep=1e-3, integrator=integrator)
        self.frame_skip = frame_skip
        self.action_space = gym.spaces.Box(-30.0, 30.0, (3,), np.float64)
        n_obs = self.sim.model.nq + self.sim.model.nv
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n_obs,), np.float64)
        self.cos_fall = math.cos(math.radians(30.0))
        self._body = mujoco.mj_name2id(self.sim.model, mujoco.mjtObj.mjOBJ_BODY, "body")
        # the body's upright axis in its own frame (the MJCF's body frame is the armature
        # frame): world z at the upright state
        self.sim.reset(np.zeros(10))
        self._up = self.sim.data.xmat[self._body].reshape(3, 3)[2].copy()

    def _obs(self) -> np.ndarray:
        return np.concatenate((self.sim.data.qpos, self.sim.data.qvel))

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        rng = np.random.default_rng(seed)
        x0 = np.zeros(10)
        x0[2:4] = rng.uniform(-0.03, 0.03, 2)
        self.sim.reset(x0)
        return self._obs(), {}

    def cos_tilt(self) -> float:
        """cos(tilt) of the body now (MuJoCo's body frame)."""
        return float(self.sim.data.xmat[self._body, 6:9] @ self._up)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        a = np.clip(np.asarray(action, dtype=float), -30.0, 30.0)
        self.sim.set_actuator_torques(a)
        self.sim.step(self.frame_skip)
        c = self.cos_tilt()
        reward = 1.0 - (math.acos(min(c, 1.0)) / math.radians(30.0)) ** 2
        return self._obs(), reward, c < self.cos_fall, False, {}


def _lqr_plan(env: MujocoBalanceEnv, n: int = 667) -> np.ndarray:
    """The torques of one closed-loop episode under the LQR (from the package's state, outside
    the timing), to be replayed: MuJoCo is deterministic, so the same reset and torques give
    the same balanced episode, and the timing is of the env alone (the compiled envs' timing
    has no policy either: fixed random actions)."""
    ctrl = _lqr()
    env.reset(seed=0)
    plan = []
    for _ in range(n):
        a = ctrl(env.sim.state())
        plan.append(a)
        if env.step(a)[2]:
            break
    env.reset(seed=0)
    return np.array(plan)


def _rate(step: Any, n_envs: int, seconds: float) -> tuple[float, float]:
    """Env-steps per second of ``step()``: per wall-clock second and per CPU-second of this
    process (all its threads), each the best of three windows of ``seconds``.

    The CPU rate does not depend on what else the machine runs (a shared machine gives a
    process a share of a core: the wall rate falls with the load, the CPU rate barely); with
    T threads on T free cores, wall ~ T x CPU rate.
    """
    best_wall = best_cpu = 0.0
    for _ in range(3):
        k = 0
        t0, c0 = time.perf_counter(), time.process_time()
        while time.perf_counter() - t0 < seconds:
            step()
            k += 1
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        best_wall = max(best_wall, k * n_envs / wall)
        best_cpu = max(best_cpu, k * n_envs / max(cpu, 1e-9))
    return best_wall, best_cpu


CPU = ", per CPU-second"
"""Suffix of the per-CPU-second rows."""


def env_throughput(sizes: tuple[int, ...] = (16, 256, 4096), threads: int = 2,
                   seconds: float = 1.0) -> dict[str, Any]:
    """The env-steps per second of each path (module docstring), per wall-clock and per
    CPU-second, and their ratios to the MuJoCo env's (RK4 and Euler)."""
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

    def record(path: str, rates: tuple[float, float]) -> None:
        out[path], out[path + CPU] = rates

    single()
    record("single env", _rate(single, 1, seconds))
    runs = [(n, "exact") for n in sizes] + [(max(sizes), "fast")]
    for n, mode in runs:
        vec = BallbotVectorEnv("balance", n, threads=threads, residual=True, math_mode=mode)
        vec.reset(seed=0)
        acts = rng.uniform(-1.0, 1.0, (n, 3))
        vec.step(acts)
        suffix = ", fast math" if mode == "fast" else ""
        record(f"vector env N={n}, {threads} threads{suffix}",
               _rate(lambda v=vec, a=acts: v.step(a), n, seconds))
        vec.close()
    try:
        import mujoco  # noqa: F401
    except ImportError:
        out["mujoco"] = "skipped: mujoco is not installed"
    else:
        for integrator in ("RK4", "Euler"):
            mj = MujocoBalanceEnv(integrator)
            plan = _lqr_plan(mj)
            at = {"k": 0}

            def mj_step(m: MujocoBalanceEnv = mj, plan: np.ndarray = plan,
                        at: dict = at) -> None:
                k = at["k"]
                _, _, term, _, _ = m.step(plan[k])
                k += 1
                if term or k == len(plan):
                    m.reset(seed=0)
                    k = 0
                at["k"] = k

            record(f"mujoco env ({integrator}, frame_skip 15), 1 env", _rate(mj_step, 1, seconds))
    out["load_average_after"] = os.getloadavg()
    ratios = {}
    for integrator in ("RK4", "Euler"):
        mj_key = f"mujoco env ({integrator}, frame_skip 15), 1 env"
        if mj_key not in out:
            continue
        for k, v in list(out.items()):
            if isinstance(v, float) and not k.startswith("mujoco") and not k.endswith(CPU):
                ratios[f"{k} / mujoco {integrator}"] = v / out[mj_key]
                ratios[f"{k} / mujoco {integrator}{CPU}"] = out[k + CPU] / out[mj_key + CPU]
    if ratios:
        out["ratios"] = ratios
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
            if isinstance(value, dict):
                for k, v in value.items():
                    print(f"{k:<60} {v:.1f}")
            else:
                print(f"{key:<60} {value if not isinstance(value, float) else f'{value:,.0f}'}")
