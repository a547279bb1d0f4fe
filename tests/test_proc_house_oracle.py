"""The shortest-path oracle validates the task and metrics end to end."""

import numpy as np

from sgnav.interfaces import Agent
from sgnav_plugins.proc_house.env import ProcHouseConfig, ProcHouseEnv
from sgnav_plugins.proc_house.oracle import OracleAgent, OracleConfig


def test_oracle_solves_episodes_with_near_optimal_paths():
    env = ProcHouseEnv(ProcHouseConfig(num_houses=8, episodes_per_house=5, multi_floor_share=0.6))
    agent = OracleAgent(OracleConfig(), env)
    assert isinstance(agent, Agent)
    rows = []
    for episode in env.episodes():
        obs = env.reset(episode.episode_id)
        agent.reset(episode, obs)
        while not obs.done:
            obs = env.step(agent.act(obs))
        metrics = env.episode_metrics()
        rows.append((metrics.success, metrics.spl, metrics.extra["cross_floor"], metrics.distance_to_goal))
    success, spl, cross, distance = np.array(rows, dtype=float).T
    assert len(rows) >= 30
    assert cross.sum() >= 3
    assert success.mean() >= 0.99
    assert spl.mean() >= 0.95
    assert np.all(distance[success == 1] <= env.config.success_distance)
    assert success[cross == 1].mean() >= 0.99
