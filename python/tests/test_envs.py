"""tether.envs (issue 11): the Gymnasium pendulum passes check_env, plays
Pendulum-v1's task, and its vectorised version on step_many matches it.
Skipped without gymnasium, unless TETHER_REQUIRE_EXTRAS=1 (as in CI)."""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pytest

import tether

if os.environ.get("TETHER_REQUIRE_EXTRAS") != "1":
    pytest.importorskip("gymnasium")

import gymnasium as gym
from gymnasium.utils.env_checker import check_env

from tether.envs import BoxPushEnv, PendulumSwingUpEnv, TetherVectorEnv


def test_it_passes_gymnasiums_env_checker() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a checker warning is a failure too
        check_env(PendulumSwingUpEnv(), skip_render_check=True)
    check_env(gym.make("tether/PendulumSwingUp-v0").unwrapped, skip_render_check=True)
    check_env(gym.make("tether/PendulumSwingUp-v0", render_mode="rgb_array").unwrapped)


def test_rgb_array_shows_the_pole_where_it_is() -> None:
    env = PendulumSwingUpEnv(render_mode="rgb_array")
    env.reset(options={"theta": 0.0, "theta_dot": 0.0})  # upright
    up = env.render()
    assert up is not None and up.shape == (256, 256, 3) and up.dtype == np.uint8
    red = (up[..., 0] > 150) & (up[..., 1] < 120)
    rows = np.nonzero(red.any(axis=1))[0]
    assert rows.max() < 140 and rows.min() < 40  # above the hinge at the centre
    env.reset(options={"theta": math.pi / 2, "theta_dot": 0.0})  # pointing to -x
    left = env.render()
    assert left is not None
    cols = np.nonzero(((left[..., 0] > 150) & (left[..., 1] < 120)).any(axis=0))[0]
    assert cols.max() < 140 and cols.min() < 40
    assert PendulumSwingUpEnv().render() is None
    with pytest.raises(ValueError, match="render_mode"):
        PendulumSwingUpEnv(render_mode="human")


def test_the_world_stays_the_same_object_across_resets() -> None:
    from tether.viz import Recorder

    env = PendulumSwingUpEnv()
    env.reset(seed=0)
    rec = Recorder(env.world)
    rec.record(steps=3)
    env.reset(seed=1)
    assert rec.world is env.world and env.world.time == 0
    env.step(np.zeros(1, dtype=np.float32))
    rec.capture()
    assert len(rec) == 5


def test_spaces_and_episode_length_are_pendulum_v1s() -> None:
    env = PendulumSwingUpEnv(max_episode_steps=50)
    assert env.observation_space.shape == (3,) and env.action_space.shape == (1,)
    np.testing.assert_array_equal(env.observation_space.high, [1, 1, 8])
    np.testing.assert_array_equal(env.action_space.high, [1])
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert obs[0] ** 2 + obs[1] ** 2 == pytest.approx(1, abs=1e-5)
    for t in range(50):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated and truncated == (t == 49)
        assert -(math.pi**2 + 0.1 * 64 + 0.004) <= float(reward) <= 0
        assert env.observation_space.contains(obs)
    with pytest.raises(ValueError, match="max_episode_steps"):
        PendulumSwingUpEnv(max_episode_steps=0)


def test_the_same_seed_plays_the_same_episode() -> None:
    runs = []
    for _ in range(2):
        env = PendulumSwingUpEnv()
        obs, _ = env.reset(seed=11)
        env.action_space.seed(5)
        trace = [obs]
        for _ in range(30):
            trace.append(env.step(env.action_space.sample())[0])
        # A second episode after the first: reset leaves nothing of it behind.
        trace.append(env.reset(seed=11)[0])
        runs.append(np.array(trace))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_it_is_a_pendulum() -> None:
    env = PendulumSwingUpEnv()
    # Hanging straight down it stays there.
    env.reset(options={"theta": math.pi, "theta_dot": 0.0})
    for _ in range(40):
        obs, *_ = env.step(np.zeros(1, dtype=np.float32))
    assert obs[0] == pytest.approx(-1, abs=1e-4) and abs(obs[2]) < 1e-3
    # Small swings: the period of a hinged 1 m pole, 2π √(I / (m g l/2)) ≈ 1.64 s.
    env.reset(options={"theta": math.pi - 0.05, "theta_dot": 0.0})
    sines = []
    for _ in range(80):
        obs, *_ = env.step(np.zeros(1, dtype=np.float32))
        sines.append(obs[1])
    s = np.array(sines)
    crossings = np.nonzero(np.diff(np.sign(s)) != 0)[0] * 0.05
    period = 2 * np.mean(np.diff(crossings))
    assert period == pytest.approx(2 * math.pi * math.sqrt((1 / 3) / (10 * 0.5)), rel=0.03)
    # Full torque one way spins it up against gravity within a few seconds (energy pumping).
    env.reset(options={"theta": math.pi, "theta_dot": 0.0})
    best = -1.0
    for _ in range(200):
        obs, *_ = env.step(np.array([np.sign(obs[2] or 1.0)], dtype=np.float32))
        best = max(best, float(obs[0]))
    assert best > 0.99, "the pole never came up"
    # The hinge keeps it in its plane.
    state = env.world.get_state()
    assert abs(state[2]) < 1e-4


def test_the_vector_env_steps_every_world_with_step_many_as_one_env_would() -> None:
    n = 8
    venv = TetherVectorEnv(PendulumSwingUpEnv, n, max_episode_steps=5, threads=2)
    obs, _ = venv.reset(seed=10)
    assert obs.shape == (n, 3) and venv.observation_space.contains(obs)
    singles = [PendulumSwingUpEnv(max_episode_steps=5) for _ in range(n)]
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(env.reset(seed=10 + i)[0], obs[i])  # sub-env i is seeded 10 + i
    rng = np.random.default_rng(1)
    for t in range(5):
        actions = rng.uniform(-1, 1, size=(n, 1)).astype(np.float32)
        obs, rewards, terminated, truncated, _ = venv.step(actions)
        for i, env in enumerate(singles):
            o, r, te, tr, _ = env.step(actions[i])
            np.testing.assert_array_equal(obs[i], o)
            assert rewards[i] == r and terminated[i] == te and truncated[i] == tr
        for a, b in zip(venv.worlds, singles):
            # Bit for bit (snapshots differ only in each World's identity).
            assert a.get_state().tobytes() == b.world.get_state().tobytes()
    assert truncated.all()
    # Next-step autoreset: the step after an episode ends starts a new one, with reward 0.
    obs, rewards, terminated, truncated, _ = venv.step(np.zeros((n, 1), dtype=np.float32))
    assert (rewards == 0).all() and not truncated.any()
    assert all(w.time == 0 for w in venv.worlds)
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(env.reset()[0], obs[i])  # each continues its own seeded stream
    obs, rewards, *_ = venv.step(np.zeros((n, 1), dtype=np.float32))
    assert (rewards < 0).all()
    with pytest.raises(TypeError, match="env_class"):
        TetherVectorEnv(dict, 2)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="num_envs"):
        TetherVectorEnv(PendulumSwingUpEnv, 0)


def test_box_push_passes_the_checker_and_the_box_goes_where_it_is_pushed() -> None:
    check_env(gym.make("tether/BoxPush-v0", render_mode="rgb_array").unwrapped)
    env = BoxPushEnv(render_mode="rgb_array")
    obs, _ = env.reset(seed=0, options={"box": (0, 0), "ball": (-0.6, 0), "goal": (1.2, 0), "yaw": 0.0})
    np.testing.assert_allclose(obs[[0, 1, 2, 3, 8, 9]], [-0.6, 0, 0, 0, 1.2, 0], atol=1e-6)
    total = 0.0
    for t in range(100):
        obs, reward, terminated, truncated, _ = env.step(np.array([1.0, 0.0], dtype=np.float32))
        total += float(reward)
        if terminated:
            break
    assert terminated, f"the box stopped at {obs[2:4]}"
    assert 20 < t < 60  # about 1.2 m at 1 m/s, less the gap and the box's lag
    assert abs(obs[3]) < 0.05  # pushed square on, it goes straight
    image = env.render()
    assert image is not None and image.shape == (256, 256, 3)
    # Without a push it stays put: friction holds it, nothing drifts.
    env.reset(seed=1, options={"box": (0, 0), "ball": (1, 1), "goal": (-1, -1), "yaw": 0.3})
    for _ in range(40):
        obs, *_ = env.step(np.zeros(2, dtype=np.float32))
    np.testing.assert_allclose(obs[2:4], [0, 0], atol=1e-3)


def test_make_vec_uses_the_step_many_env() -> None:
    envs = gym.make_vec("tether/PendulumSwingUp-v0", num_envs=4, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, TetherVectorEnv) and len(envs.unwrapped.worlds) == 4
    obs, _ = envs.reset(seed=2)
    obs, rewards, *_ = envs.step(envs.action_space.sample())
    assert obs.shape == (4, 3) and rewards.shape == (4,)
    envs.close()
    boxes = gym.make_vec("tether/BoxPush-v0", num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = boxes.reset(seed=0)
    obs, *_ = boxes.step(boxes.action_space.sample())
    assert obs.shape == (3, 10)
