"""The learning environments (ballbot.envs) and the compiled stepper under them."""

from __future__ import annotations

import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
pytest.importorskip("numba")

import ballbot as bb  # noqa: E402
import ballbot.envs  # noqa: E402, F401
from ballbot.controllers.base import ReferenceSample  # noqa: E402
from ballbot.envs import ActionError, BallbotEnv  # noqa: E402
from ballbot.envs.vector import BallbotVectorEnv  # noqa: E402
from ballbot.errors import BallbotInputError  # noqa: E402


@pytest.mark.parametrize("env_id", ["ballbot/Balance-v0", "ballbot/Velocity-v0",
                                    "ballbot/Waypoints-v0"])
def test_check_env(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)


def test_check_env_residual_privileged_randomized():
    from gymnasium.utils.env_checker import check_env

    env = BallbotEnv("velocity", residual=True, privileged=True,
                     randomization="pham-robustness", robot=None)
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (23,)  # 10 measured + 3 command + 10 true


def _lqr_episodes(seeds, episode_seconds):
    """Episodes of the balance env under the LQR applied to the env's own observation."""
    env = BallbotEnv("balance", episode_seconds=episode_seconds)
    lqr = bb.make_controller(env.core.robot, "lqr", dt=env.dt)
    out = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        lqr.reset()
        k, done = 0, False
        while not done:
            action = lqr.step(k * env.dt, obs[:10], ReferenceSample())
            obs, _, term, trunc, info = env.step(action)
            k += 1
            done = term or trunc
        out.append((info["success"], info["status"], k))
    return out, env.core.max_steps


def test_lqr_policy_balances_short():
    # the LQR gains of bb.make_controller, fed the env's measured observation (sensors of the
    # robot file: 4000-count encoders); tilts up to 5 deg: every episode must reach the end
    results, n = _lqr_episodes(range(5), 2.0)
    assert all(ok and status == "ok" and k == n for ok, status, k in results)


@pytest.mark.slow
def test_lqr_policy_balances_100_episodes():
    results, n = _lqr_episodes(range(100), 10.0)
    assert all(ok and status == "ok" and k == n for ok, status, k in results)


def test_fall_terminates_by_simulator_status():
    env = BallbotEnv("balance", max_tilt=math.radians(5.0), sensors=None)
    env.reset(seed=3)
    for _ in range(env.core.max_steps):
        _, r, term, trunc, info = env.step(np.zeros(3))  # no torque: the robot falls
        if term:
            break
    assert term and not trunc and info["status"] == "fell" and not info["success"]
    assert r == -env.core.weights.fall_penalty
    tilt = math.acos(math.cos(info["state"][2]) * math.cos(info["state"][3]))
    assert tilt > env.core.fall_tilt  # the state where the kernel's fall test fired
    with pytest.raises(BallbotInputError, match="reset"):
        env.step(np.zeros(3))


def test_bad_actions_raise_and_out_of_range_is_clipped():
    env = BallbotEnv("balance")
    env.reset(seed=0)
    with pytest.raises(ActionError, match="finite"):
        env.step(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ActionError, match="shape"):
        env.step(np.zeros(2))
    with pytest.raises(ActionError):
        env.step("a")
    a = BallbotEnv("balance")
    b = BallbotEnv("balance")
    a.reset(seed=5)
    b.reset(seed=5)
    big = np.array([1e6, -1e6, 3.0])
    oa = a.step(big)[0]
    ob = b.step(np.clip(big, b.action_space.low, b.action_space.high))[0]
    np.testing.assert_array_equal(oa, ob)
    np.testing.assert_array_equal(a.core.stepper.env.applied[0], [30.0, -30.0, 3.0])


def test_voltage_needs_a_motor():
    with pytest.raises(BallbotInputError, match="voltage"):
        BallbotEnv("balance", action="voltage")


def test_seeded_and_reproducible():
    def run(seed):
        env = BallbotEnv("waypoints", residual=True)
        obs, _ = env.reset(seed=seed)
        rows = [obs]
        rng = np.random.default_rng(0)
        for _ in range(30):
            rows.append(env.step(rng.uniform(-1, 1, 3))[0])
        return np.array(rows)

    np.testing.assert_array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))


@pytest.mark.parametrize("task,options", [
    ("balance", dict(residual=True, episode_seconds=0.3)),
    ("velocity", dict(randomization="pham-robustness", robot=None, episode_seconds=0.45,
                      privileged=True)),
    # fast math mode: the block's wheel speeds read rhs_lanes' sines, a lone lane's call
    # vecmath's scalar functions (the encoders integrate them): the same numbers
    pytest.param("balance", dict(residual=True, episode_seconds=0.3, math_mode="fast"),
                 marks=pytest.mark.slow, id="balance-fast-math"),  # its own kernel: 30 s cold
])
def test_vector_env_equals_single_envs(task, options):
    # 20 envs: one vectorised block of 16 lanes and 4 lone lanes; episodes short enough that
    # both truncation (autoreset) and, without residual, falls happen
    n, seed = 20, 100
    vec = BallbotVectorEnv(task, n, threads=2, **options)
    singles = [BallbotEnv(task, **options) for _ in range(n)]
    obs_v, _ = vec.reset(seed=seed)
    obs_s = np.array([s.reset(seed=seed + i)[0] for i, s in enumerate(singles)])
    np.testing.assert_allclose(obs_v, obs_s, rtol=0, atol=1e-12)
    rng = np.random.default_rng(1)
    done = np.zeros(n, bool)
    n_done = 0
    for _ in range(60):
        actions = rng.uniform(-3.0, 3.0, (n, 3))
        obs_v, r_v, term_v, trunc_v, _ = vec.step(actions)
        rows = []
        for i, s in enumerate(singles):
            if done[i]:  # NEXT_STEP autoreset: this step resets, its action is ignored
                o, _ = s.reset()
                rows.append((o, 0.0, False, False))
                done[i] = False
            else:
                o, r, te, tr, _ = s.step(actions[i])
                rows.append((o, r, te, tr))
                done[i] = te or tr
                n_done += te or tr
        np.testing.assert_allclose(obs_v, np.array([row[0] for row in rows]), rtol=0,
                                   atol=1e-12)
        np.testing.assert_allclose(r_v, [row[1] for row in rows], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(term_v, [row[2] for row in rows])
        np.testing.assert_array_equal(trunc_v, [row[3] for row in rows])
    assert n_done >= n  # every env ended an episode at least once


def test_make_and_make_vec():
    env = gym.make("ballbot/Balance-v0")
    assert isinstance(env.unwrapped, BallbotEnv)
    vec = gym.make_vec("ballbot/Velocity-v0", num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (3, 13)
    assert vec.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP


def test_randomization_draws_per_episode_within_the_sweep():
    env = BallbotEnv("balance", randomization="pham-robustness", robot=None)
    nominal = env.core.randomizer.robot.body.mass
    masses = []
    for seed in (0, 0, 1):
        env.reset(seed=seed)
        draw = env.core.draws[0]
        masses.append(draw.robot.body.mass)
        assert len(draw.pushes) == 2  # the sweep's two 50 N impulses
    assert masses[0] == masses[1] != masses[2]  # seeded: same seed, same robot
    assert all(0.7 * nominal <= m <= 1.3 * nominal for m in masses)  # percent: 30


def test_residual_zero_action_is_the_compiled_loop():
    # residual mode with zero actions: the base law in the stepper must give what the compiled
    # loop gives for the same controller, sensors, seed and x0 (same arithmetic: to rounding)
    from ballbot.fastsim import simulate_batch
    from ballbot.fastsim.stepper import PeriodStepper
    from ballbot.sensors import SensorModel

    robot = bb.load_robot("pham-ball-segway")
    plant = bb.make_plant(robot, "3d")
    ctrl = bb.make_controller(robot, "lqr", dt=0.01)
    sensors = SensorModel.from_robot(robot, imu_angle_noise=1e-3, imu_rate_noise=1e-3)
    x0 = np.zeros(10)
    x0[2], x0[3] = 0.03, -0.02
    n_steps = 100
    res = simulate_batch(plant, ctrl, x0=x0, t_final=n_steps * 0.01, sensors=sensors, seed=4,
                         torque_limit=30.0, record=True)
    st = PeriodStepper(plant, ctrl, 1, max_samples=n_steps + 1)
    st.reset(0, x0, torque_limit=30.0, sensors=sensors, seed=4, residual=True)
    states = [st.env.x[0].copy()]
    for _ in range(n_steps):
        st.step()
        states.append(st.env.x[0].copy())
    np.testing.assert_allclose(np.array(states), res.states[0, :n_steps + 1], rtol=0,
                               atol=1e-12)


def test_readme_environments_example_runs_as_written():
    # The README's "Learning environments" block, verbatim: both ids make, reset and step.
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Learning environments\n", 1)[1].split("\n## ", 1)[0]
    (code,) = re.findall(r"^```python\n(.*?)^```$", section, flags=re.S | re.M)
    namespace: dict[str, object] = {"__name__": "__readme__"}
    exec(compile(code, "README.md (Learning environments)", "exec"), namespace)  # noqa: S102
    env, vec = namespace["env"], namespace["vec"]
    obs, _ = env.reset(seed=1)
    obs2, *_ = env.step(np.zeros(env.action_space.shape))
    assert obs.shape == obs2.shape == env.observation_space.shape
    vobs, _ = vec.reset(seed=1)
    assert vobs.shape == (256, *env.observation_space.shape)
    env.close()
    vec.close()


def test_single_and_vector_env_share_one_compiled_signature():
    # the single env's and the vector env's arrays must have the same numba types, so that
    # both call the compiled entry points (a second signature makes the stepper fall back to
    # the dispatcher, ~100 us a call); the single env's wheel matrix was F order (n = 1)
    env = BallbotEnv("balance", residual=True)
    vec = BallbotVectorEnv("balance", 17, residual=True)
    env.reset(seed=0)
    vec.reset(seed=0)
    for _ in range(2):
        env.step(np.zeros(3))
        vec.step(np.zeros((17, 3)))
    for core in (env.core, vec.core):
        assert core.stepper._entry is not None
        assert core._before.call is not core._before.fn
        assert core._after.call is not core._after.fn
    # a strided action (not C-contiguous) gives the numbers of the same contiguous action
    a = BallbotEnv("balance", residual=True)
    b = BallbotEnv("balance", residual=True)
    a.reset(seed=1)
    b.reset(seed=1)
    wide = np.array([[0.5, 9.0, -0.25, 9.0, 1.0, 9.0]])
    oa = a.step(wide[0, ::2])[0]
    ob = b.step(np.array([0.5, -0.25, 1.0]))[0]
    np.testing.assert_array_equal(oa, ob)


def test_period_reward_is_the_documented_formula():
    # rewards.period_reward against the module docstring's formulas computed here with NumPy
    # (same operations: equal to rounding, 1e-14)
    from ballbot.envs.rewards import (
        BALANCE,
        VELOCITY,
        WAYPOINTS,
        RewardWeights,
        period_reward,
    )

    w = RewardWeights()
    x = np.array([0.3, -0.2, 0.05, -0.08, 0.4, 0.2, -0.1, 0.0, 0.0, 0.3])
    tau = np.array([3.0, -6.0, 1.5])
    scale = np.full(3, 30.0)
    fall = math.radians(30.0)
    hold = np.array([0.1, 0.1])
    cmd = np.array([0.25, 0.0, 0.1])
    upright = 1.0 - (math.acos(math.cos(0.05) * math.cos(-0.08)) / fall) ** 2
    effort = w.effort_weight * np.mean((tau / scale) ** 2)
    wa = w.as_array()

    def r(task, **kw):
        args = dict(progress=0.0, reached=False, failed=False) | kw
        return period_reward(task, x, tau, fall, scale, wa, hold, cmd, args["progress"],
                             args["reached"], args["failed"])

    d2 = (0.3 - 0.1) ** 2 + (-0.2 - 0.1) ** 2
    assert r(BALANCE) == pytest.approx(upright - w.position_weight * d2 - effort, abs=1e-14)
    dv2 = (0.2 - 0.25) ** 2 + 0.1 ** 2
    assert r(VELOCITY) == pytest.approx(upright - dv2 / w.v_scale ** 2
                                        - w.yaw_weight * (0.3 - 0.1) ** 2 - effort, abs=1e-14)
    assert r(WAYPOINTS, progress=0.02, reached=True) == pytest.approx(
        upright + w.progress_weight * 0.02 + w.reach_bonus - effort, abs=1e-14)
    assert r(BALANCE, failed=True) == -w.fall_penalty


def test_vector_env_bad_action_raises_and_changes_nothing():
    # a NaN in one env's action: ActionError naming that env, and no env steps (a valid step
    # after it gives what a vector env that never saw the bad action gives, bit for bit)
    a = BallbotVectorEnv("balance", 6, residual=True)
    b = BallbotVectorEnv("balance", 6, residual=True)
    a.reset(seed=3)
    b.reset(seed=3)
    bad = np.zeros((6, 3))
    bad[4, 1] = np.nan
    with pytest.raises(ActionError, match="environment 4"):
        a.step(bad)
    with pytest.raises(ActionError, match="shape"):
        a.step(np.zeros((5, 3)))
    ok = np.full((6, 3), 0.5)
    np.testing.assert_array_equal(a.step(ok)[0], b.step(ok)[0])
    np.testing.assert_array_equal(a.core.steps, b.core.steps)


@pytest.mark.slow  # the fast mode's stepper is a kernel of its own: a 30 s cold compile
def test_environments_choose_the_math_mode():
    # issue 15: "the learning environments can choose the mode"; default exact. The fast
    # mode's kernel is another module; its observations stay within the rollout differences
    # docs/performance.md reports for the modes (1e-9 here: a 15-period episode)
    exact = BallbotEnv("balance")
    fast = BallbotEnv("balance", math_mode="fast")
    assert exact.core.stepper.math_mode == "exact"
    assert fast.core.stepper.kernel is not exact.core.stepper.kernel
    a, _ = exact.reset(seed=3)
    b, _ = fast.reset(seed=3)
    for _ in range(15):
        a, *_ = exact.step(np.array([0.2, -0.1, 0.05]))
        b, *_ = fast.step(np.array([0.2, -0.1, 0.05]))
    np.testing.assert_allclose(b, a, rtol=0.0, atol=1e-9)
    with pytest.raises(bb.BallbotInputError, match="math_mode 'slow'"):
        BallbotEnv("balance", math_mode="slow")
