"""The Gymnasium environment: the checker, seeding, vector envs, frames and the filter's effect."""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
gym = pytest.importorskip("gymnasium")
pytest.importorskip("pygame")

import qpshare.envs  # noqa: E402
from qpshare.envs import ENV_ID, SharedControlEnv  # noqa: E402


def _episode(env: Any, seed: int) -> tuple[list[dict[str, Any]], list[float], str]:
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    observations, rewards = [obs], []
    while True:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            return observations, rewards, str(info["reason"])


def test_registered_and_passes_the_checker() -> None:
    from gymnasium.utils.env_checker import check_env

    assert ENV_ID in gym.registry
    env = gym.make(ENV_ID, scenario="paper_room", safety_filter=True, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    check_env(gym.make(ENV_ID, scenario="corridor_doorway").unwrapped)
    assert qpshare.envs.SharedControlEnv is SharedControlEnv


def test_same_seed_same_trajectory() -> None:
    a = gym.make(ENV_ID, scenario="corridor_doorway", max_time=3.0)
    b = gym.make(ENV_ID, scenario="corridor_doorway", max_time=3.0)
    obs_a, rew_a, why_a = _episode(a, 7)
    obs_b, rew_b, why_b = _episode(b, 7)
    assert why_a == why_b and rew_a == rew_b and len(obs_a) == len(obs_b)
    for x, y in zip(obs_a, obs_b, strict=True):
        for key in x:
            assert np.array_equal(x[key], y[key])
    obs_c, _, _ = _episode(a, 8)
    assert not all(
        np.array_equal(x["ranges"], y["ranges"]) for x, y in zip(obs_a, obs_c, strict=False)
    )


def test_vector_env() -> None:
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync", scenario="paper_room")
    obs, _ = envs.reset(seed=3)
    assert obs["ranges"].shape[0] == 2 and obs["goal"].shape == (2, 2)
    for _ in range(5):
        obs, reward, _, _, _ = envs.step(envs.action_space.sample())
    assert reward.shape == (2,) and envs.observation_space.contains(obs)
    envs.close()


def test_observation_reward_and_info() -> None:
    env = SharedControlEnv(
        "paper_room", safety_filter=True, time_penalty=2.0, progress_weight=0.0, max_time=1.0
    )
    obs, info = env.reset(seed=0)
    goal = np.array([8.5, 3.2]) - env.sim.q  # the chair faces +x at the start
    assert np.allclose(obs["goal"], goal, atol=1e-5)
    assert obs["valid"].dtype == np.int8 and np.all(obs["ranges"][obs["valid"] == 1] > 0.0)
    _, reward, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
    assert reward == pytest.approx(-2.0 * env.sim.dt)
    assert info["mode"] == "autonomous" and info["intervened"]  # the QP drives to the goal
    steps = 1
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
        steps += 1
    assert truncated and not terminated and info["reason"] == "timeout" and steps == 20


def test_invalid_beams_are_masked_not_free() -> None:
    from qpshare.sim.scenarios import load_scenario

    scenario = load_scenario(
        {
            "map": "paper_room",
            "start": [1.0, 4.0, 0.0],
            "goal": [8.5, 3.2],
            "sensors": {"laser": {"dropout": 0.3}},
        }
    )
    obs, _ = SharedControlEnv(scenario).reset(seed=1)
    invalid = obs["valid"] == 0
    assert 0.15 < invalid.mean() < 0.45 and np.all(obs["ranges"][invalid] == 0.0)


def test_rgb_frames() -> None:
    env = gym.make(ENV_ID, scenario="paper_room", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([1.0, 0.0], dtype=np.float32))
    frame = env.render()
    assert frame.shape == (540, 960, 3) and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 20


def test_the_filter_prevents_the_random_policy_s_collisions() -> None:
    collisions = {}
    for on in (False, True):
        env = gym.make(ENV_ID, scenario="corridor_doorway", safety_filter=on, max_time=8.0)
        reasons = [_episode(env, seed)[2] for seed in range(24)]
        collisions[on] = reasons.count("collision")
    assert collisions[True] == 0
    assert collisions[False] >= 3


def test_human_mode_opens_the_drive_window() -> None:
    import pygame

    from qpshare.envs.rendering import FRAME_SIZE

    env = gym.make(ENV_ID, scenario="paper_room", render_mode="human")
    env.reset(seed=0)
    env.step(np.array([0.5, 0.0], dtype=np.float32))
    window = pygame.display.get_surface()
    assert window is not None and window.get_size() == FRAME_SIZE
    assert len(np.unique(pygame.surfarray.array3d(window).reshape(-1, 3), axis=0)) > 20
    env.close()
    assert not pygame.display.get_init()


def test_an_agent_at_rest_is_truncated_at_the_time_limit_only() -> None:
    """Scenarios may end a run as 'stalled' after seconds at rest; the env must not."""
    env = SharedControlEnv("corridor_doorway", max_time=12.0)
    env.reset(seed=0)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
        steps += 1
    assert truncated and info["reason"] == "timeout" and steps == 240
