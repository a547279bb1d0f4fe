"""Tiny test plugins: a straight corridor env and an agent that walks it. Load with SGNAV_PLUGINS=tests.plugins.toy.

The corridor: the agent starts at x=0 facing the goal at x=length; MOVE_FORWARD advances 0.25 m; STOP ends the
episode; success if the agent stops within 0.1 m of the goal. ``TOY_KILL_AT_EPISODE=<index>`` makes the env kill
its own process with SIGKILL when that episode starts (the resume test's crash).
"""

from __future__ import annotations

import os
import signal
from dataclasses import dataclass

import numpy as np

from sgnav import ComponentSpec, hookimpl
from sgnav.interfaces import EpisodeReport
from sgnav.metrics import soft_spl, spl
from sgnav.types import Action, CameraIntrinsics, EpisodeInfo, EpisodeMetrics, Observation, Pose, TaskSpec

KILL_ENV = "TOY_KILL_AT_EPISODE"


@dataclass
class ToyLineConfig:
    num_episodes: int = 4
    length: float = 1.0  # [m]
    max_steps: int = 50
    api_token: str = ""  # a secret-looking field: the tracker must never log its value

    def __post_init__(self):
        if self.num_episodes < 1:
            raise ValueError(f"num_episodes={self.num_episodes} must be >= 1")


class ToyLineEnv:
    def __init__(self, config: ToyLineConfig):
        self.config = config
        self._episodes = [
            EpisodeInfo(f"toy_{i:03d}", "corridor", "chair", max_steps=config.max_steps)
            for i in range(config.num_episodes)
        ]
        self.intrinsics = CameraIntrinsics.from_hfov(4, 3, 79.0)

    def episodes(self):
        return list(self._episodes)

    def task_spec(self):
        return TaskSpec(forward_step=0.25, turn_angle=30.0, tilt_angle=30.0, agent_radius=0.18, camera_height=0.88,
                        hfov=79.0, min_depth=0.5, max_depth=5.0, success_distance=0.1, max_steps=self.config.max_steps)

    def close(self):
        self.closed = True

    def _obs(self):
        done = self.stopped or self.steps >= self.config.max_steps
        return Observation(
            rgb=np.zeros((3, 4, 3), np.uint8), depth=np.zeros((3, 4), np.float32),
            pose=Pose((self.x, 0.0, 0.0), 0.0), gps=np.array([0.0, self.x], np.float32), compass=0.0,
            goal_category="chair", intrinsics=self.intrinsics, step=self.steps, done=done,
        )

    def reset(self, episode_id):
        index = [e.episode_id for e in self._episodes].index(episode_id)
        if os.environ.get(KILL_ENV) == str(index):
            os.kill(os.getpid(), signal.SIGKILL)
        self.x, self.steps, self.stopped, self.walked = 0.0, 0, False, 0.0
        return self._obs()

    def step(self, action):
        action = Action.parse(action)
        self.steps += 1
        if action == Action.STOP:
            self.stopped = True
        elif action == Action.MOVE_FORWARD:
            self.x += 0.25
            self.walked += 0.25
        return self._obs()

    def episode_metrics(self):
        d = abs(self.config.length - self.x)
        success = self.stopped and d <= 0.1
        d0 = self.config.length
        return EpisodeMetrics(success, spl(success, d0, self.walked), soft_spl(d, d0, self.walked), d, d0,
                              self.walked, self.steps, 0)

    def ground_truth(self):
        return {"goal_x": self.config.length}


@dataclass
class ToyWalkerConfig:
    overshoot: int = 0  # extra forward steps past the goal (to make failures)


class ToyWalker:
    def __init__(self, config: ToyWalkerConfig, ctx):
        self.config, self.ctx = config, ctx

    def reset(self, episode, observation):
        self.goal_x = self.ctx.env.ground_truth()["goal_x"]

    def act(self, observation):
        with self.ctx.telemetry.time("planning"):
            if observation.pose.position[0] < self.goal_x - 0.1 + 0.25 * self.config.overshoot:
                return Action.MOVE_FORWARD
            return Action.STOP

    def episode_report(self):
        return EpisodeReport("overshoot" if self.config.overshoot else "")


@hookimpl
def sgnav_register_components():
    return [
        ComponentSpec(kind="env", name="toy_line", factory=lambda c, ctx: ToyLineEnv(c), schema=ToyLineConfig),
        ComponentSpec(kind="agent", name="toy_walker", factory=ToyWalker, schema=ToyWalkerConfig),
    ]
