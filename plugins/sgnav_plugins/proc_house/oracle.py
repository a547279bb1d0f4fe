"""Shortest-path oracle agent: follows the geodesic distance field to the nearest goal view point and stops.

Greedy step: try a forward move along every reachable heading (the current yaw plus multiples of the turn
angle) with the env's own move rule and take the one that lowers the geodesic distance to the goal most.
Where no single move helps (a narrow door that the 0.25 m x 30 deg move lattice meets at an awkward offset),
plan: A* over the positions the move lattice reaches (key: 2 cm cell, level), cost = path length, heuristic =
the geodesic distance, until the goal region; then follow that plan's headings. STOP once within the success
distance. It reads ``ctx.env.ground_truth()``: it validates the task and the metrics, and bounds real agents.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from sgnav.interfaces import EpisodeReport
from sgnav.types import Action, EpisodeInfo, Observation

if TYPE_CHECKING:
    from .env import GroundTruth

PLAN_KEY_CELL = 0.02  # [m] positions closer than this count as one A* node
REPLAN_AFTER = 10  # [steps] after a failed plan, go greedy this long before planning again


@dataclass
class OracleConfig:
    """Config of the ``oracle`` agent."""

    stop_margin: float = 0.02  # [m] stop this much inside the success distance
    max_expansions: int = 5000  # A* budget per plan

    def __post_init__(self) -> None:
        if not 0.0 <= self.stop_margin < 0.1:
            raise ValueError(f"stop_margin={self.stop_margin}: must be in [0, 0.1) m")
        if self.max_expansions < 1:
            raise ValueError(f"max_expansions={self.max_expansions}: must be >= 1")


class OracleAgent:
    """Implements :class:`sgnav.interfaces.Agent` on an env that offers ``ground_truth()`` (``proc_house``)."""

    def __init__(self, config: OracleConfig, env: Any) -> None:
        self.config = config
        self.env = env
        self._truth: GroundTruth | None = None
        self.plan: list[float] = []
        self.failed_plans = 0
        self.greedy_steps_left = 0

    @property
    def truth(self) -> GroundTruth:
        """The running episode's ground truth (taken at reset)."""
        if self._truth is None:
            raise RuntimeError("call reset() before act()")
        return self._truth

    def reset(self, episode: EpisodeInfo, observation: Observation) -> None:
        self._truth = self.env.ground_truth()
        env_config = self.env.config
        self.turn = math.radians(env_config.turn_angle)
        self.headings = max(1, round(2 * math.pi / self.turn))
        self.forward = env_config.forward_step
        self.stop_distance = env_config.success_distance - self.config.stop_margin
        self.plan = []
        self.failed_plans = 0
        self.greedy_steps_left = 0

    def act(self, observation: Observation) -> Action:
        position, yaw = observation.pose.position, observation.pose.yaw
        located = self.truth.navmesh.locate(position)
        if located is None:  # the env's move rule keeps the agent on the navigable area
            raise RuntimeError(f"oracle: the agent's position {position} is off the navigable area")
        level = located[0]
        here = self.truth.distance_to_goal(position, level)
        if here <= self.stop_distance:
            return Action.STOP
        if observation.collided:
            self.plan = []
        if not self.plan:
            turns, best = self.best_heading(position, level, yaw)
            self.greedy_steps_left = max(0, self.greedy_steps_left - 1)
            if best < here - 1e-3 or self.greedy_steps_left:
                return self.turn_or_move(turns)
            self.plan = self.shortest_moves(position, level, yaw) or []
            if not self.plan:
                self.failed_plans += 1
                self.greedy_steps_left = REPLAN_AFTER
                return self.turn_or_move(turns)
        turns = round(wrap(self.plan[0] - yaw) / self.turn) % self.headings
        if turns == 0:
            self.plan.pop(0)
        return self.turn_or_move(turns)

    def turn_or_move(self, left_turns: int) -> Action:
        """Move when facing the chosen heading, else turn toward it the short way round."""
        if left_turns == 0:
            return Action.MOVE_FORWARD
        return Action.TURN_LEFT if left_turns <= self.headings // 2 else Action.TURN_RIGHT

    def best_heading(self, position, level, yaw) -> tuple[int, float]:
        """(left turns to the best heading, distance to the goal after one move along it)."""
        best_turns, best = 0, math.inf
        for turns in sorted(range(self.headings), key=lambda t: min(t, self.headings - t)):
            moved = self.truth.try_move(position, level, yaw + turns * self.turn, self.forward)
            if moved is not None:
                value = self.truth.distance_to_goal(*moved)
                if value < best - 1e-6:
                    best_turns, best = turns, value
        return best_turns, best

    def shortest_moves(self, position, level, yaw) -> list[float] | None:
        """Headings [rad] of the shortest sequence of forward moves into the goal region (A*), or None."""
        def key(p, lv):
            return lv, round(p[0] / PLAN_KEY_CELL), round(p[2] / PLAN_KEY_CELL)

        start = key(position, level)
        cost = {start: 0.0}
        parent: dict[tuple, tuple | None] = {start: None}
        tie = itertools.count()
        heap = [(self.truth.distance_to_goal(position, level), next(tie), 0.0, position, level, start)]
        for _ in range(self.config.max_expansions):
            if not heap:
                return None
            _, _, g, p, lv, node = heapq.heappop(heap)
            if g > cost[node]:
                continue
            if self.truth.distance_to_goal(p, lv) <= self.stop_distance:
                headings = []
                step = parent[node]
                while step is not None:
                    node, heading = step
                    headings.append(heading)
                    step = parent[node]
                return headings[::-1]
            for turns in range(self.headings):
                heading = yaw + turns * self.turn
                moved = self.truth.try_move(p, lv, heading, self.forward)
                if moved is None:
                    continue
                q, lq = moved
                child, g_child = key(q, lq), g + math.dist(p, q)
                if g_child < cost.get(child, math.inf):
                    cost[child], parent[child] = g_child, (node, heading)
                    heapq.heappush(heap, (g_child + self.truth.distance_to_goal(q, lq), next(tie), g_child, q, lq, child))
        return None

    def episode_report(self) -> EpisodeReport:
        return EpisodeReport("oracle_no_plan" if self.failed_plans else "", {"oracle_failed_plans": self.failed_plans})


def wrap(angle: float) -> float:
    """Wrap to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def build_oracle(config: OracleConfig, ctx) -> OracleAgent:
    if ctx.env is None or not hasattr(ctx.env, "ground_truth"):
        from sgnav.errors import ConfigError

        raise ConfigError("agent=oracle needs an env with ground_truth(), e.g. env=proc_house")
    return OracleAgent(config, ctx.env)
