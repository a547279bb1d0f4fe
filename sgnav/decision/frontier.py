"""The frontier policy: detect the floor's frontiers, give each its gains, let the fusion choose one.

Steps of :meth:`FrontierPolicy.propose`:

1. ``frontiers``: reachable frontiers of the current floor (:func:`sgnav.frontiers.detect_frontiers`),
   except those near a given-up waypoint; when none is found on a reused distance field, once more on a
   fresh one;
2. ``candidates``: each frontier with its path distance and the gains the fusion uses (computed once per
   step and frontier, however often step 3 repeats): the exploitation gain over the scene graph near it
   (:mod:`sgnav.decision.exploitation`, timed as ``exploitation``), the exploration gain along its planned
   path (:mod:`sgnav.decision.exploration`, timed as ``exploration``; one distance field from the agent
   serves every path);
3. ``choose``: the fusion's choice; a chosen waypoint within ``reached`` of the agent that is still a
   frontier is given up (the agent stands there and it did not go away), and the fusion chooses again.

Every decision (candidates with their gains, the choice) is recorded for the episode's report. A frontier
pursued for more than ``patience`` steps, found unreachable, or pursued while the agent is stuck, is given up;
once nothing else is left on the floor, the given-up frontiers are tried again (``retries`` times per floor)
before the floor counts as explored.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sgnav import portable
from sgnav.decision.exploitation import ExploitationConfig, FloorViews, exploitation_gains, graph_views, node_scores
from sgnav.decision.exploration import ExplorationConfig, exploration_gains
from sgnav.decision.situation import NavGoal, Situation
from sgnav.frontiers import Frontier, detect_frontiers
from sgnav.interfaces import FrontierCandidate
from sgnav.telemetry import Telemetry
from sgnav.types import EpisodeInfo


@dataclass
class FrontierConfig:
    """``agent.frontier``: frontier detection and pursuit.

    Attributes:
        min_size: smallest frontier cluster [cells].
        reached: a chosen waypoint this close that is still a frontier is given up [m].
        patience: steps spent on one frontier before giving it up [steps].
        blacklist_radius: frontiers whose waypoint lies this close to a given-up one are skipped; a goal this
            close to the pursued one is the same frontier [m].
        retries: times per floor the given-up frontiers are tried again once nothing else is left to explore
            there (a frontier given up after a stuck spell may well be reachable now).
        exploitation: the exploitation gain (:class:`sgnav.decision.exploitation.ExploitationConfig`).
        exploration: the exploration gain (:class:`sgnav.decision.exploration.ExplorationConfig`).
    """

    min_size: int = 5
    reached: float = 0.5
    patience: int = 80
    blacklist_radius: float = 0.5
    retries: int = 1
    exploitation: ExploitationConfig = field(default_factory=ExploitationConfig)
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)

    def __post_init__(self) -> None:
        if self.min_size < 1:
            raise ValueError(f"frontier.min_size={self.min_size} must be >= 1 [cells]")
        if self.retries < 0:
            raise ValueError(f"frontier.retries={self.retries} must be >= 0")
        if self.patience < 1:
            raise ValueError(f"frontier.patience={self.patience} must be >= 1 [steps]")
        if self.reached < 0 or self.blacklist_radius < 0:
            raise ValueError(
                f"frontier.reached={self.reached} and blacklist_radius={self.blacklist_radius} must be >= 0 [m]"
            )


@dataclass
class Pursuit:
    """The frontier being pursued: its floor, cell, and the step it was chosen."""

    floor: int
    cell: tuple[int, int]
    since: int


class FrontierPolicy:
    """Frontier exploration through the configured fusion (see the module docstring).

    Args:
        config: its parameters.
        fusion: the ``fusion`` component.
        resolution: the maps' cell size [m].
        score: the ``score`` component (needed when the fusion uses the exploitation gain).
        telemetry: the gains are timed under ``exploitation`` and ``exploration``.
        floor_views: the floor nodes of the scene graph's floor level (None: no floor level).
    """

    name: str = "frontier"
    timing_module: str | None = "frontiers"

    def __init__(
        self,
        config: FrontierConfig,
        fusion: Any,
        resolution: float,
        score: Any = None,
        telemetry: Telemetry | None = None,
        floor_views: FloorViews | None = None,
    ) -> None:
        self.config = config
        self.fusion = fusion
        self.reached_cells = config.reached / resolution
        self.same_cells = config.blacklist_radius / resolution
        self.ray_cells = config.exploration.ray_cells(resolution)
        self.score = score
        self.telemetry = telemetry or Telemetry()
        self.floor_views = floor_views
        if "exploitation" in fusion.uses_gains and score is None:
            raise ValueError("the fusion uses the exploitation gain: the frontier policy needs a score")

    def reset(self, episode: EpisodeInfo) -> None:
        self.blacklist: list[tuple[int, int, int]] = []  # (floor, row, col) of given-up waypoints
        self.pursuit: Pursuit | None = None
        self.given_up = 0
        self.retried = 0
        self.retries_left: dict[int, int] = {}  # floor -> times its given-up frontiers may still be retried
        self.decisions: list[dict[str, Any]] = []
        self._gains_step = -1
        self._gains: dict[tuple[int, int], tuple[float | None, float | None]] = {}  # this step's, by waypoint
        self._scored: tuple[Any, np.ndarray] | None = None  # this step's node views and scores

    # -- steps --------------------------------------------------------------------------------------------

    def frontiers(self, situation: Situation) -> list[Frontier]:
        """Reachable frontiers of the current floor, except those near given-up waypoints."""
        world, nav = situation.world, situation.nav
        floor = world.active_floor
        found = detect_frontiers(
            nav.navigable(), floor.explored, nav.distance("2d"), floor.grid, floor.base_height,
            self.config.min_size, floor.index,
        )
        found = [f for f in found if not self.blacklisted(f.floor, f.cell)]
        if not found and not nav.epoch_is_fresh:
            nav.new_epoch()
            return self.frontiers(situation)
        return found

    def candidates(self, frontiers: Sequence[Frontier], situation: Situation) -> list[FrontierCandidate]:
        """The frontiers as the fusion sees them, with the gains it uses."""
        gains = self.gains(frontiers, situation)
        pursued = self.pursuit
        return [
            FrontierCandidate(
                frontier=f,
                distance=f.distance,
                exploitation_gain=gains[f.cell][0],
                exploration_gain=gains[f.cell][1],
                pursued=pursued is not None and pursued.floor == f.floor and self.same_place(pursued.cell, f.cell),
            )
            for f in frontiers
        ]

    def gains(self, frontiers: Sequence[Frontier], situation: Situation) -> dict[tuple[int, int], tuple]:
        """(S_s, S_g) of each frontier by waypoint, each computed once per step (None: the fusion does not use it)."""
        if self._gains_step != situation.step:
            self._gains_step, self._gains, self._scored = situation.step, {}, None
        new = [f for f in frontiers if f.cell not in self._gains]
        uses = self.fusion.uses_gains
        if new:
            exploit = self.exploitation(new, situation) if "exploitation" in uses else [None] * len(new)
            explore = self.exploration(new, situation) if "exploration" in uses else [None] * len(new)
            self._gains.update({f.cell: (s, g) for f, s, g in zip(new, exploit, explore)})
        return self._gains

    def exploitation(self, frontiers: Sequence[Frontier], situation: Situation) -> list[float]:
        with self.telemetry.time("exploitation"):
            if self._scored is None:
                x, _, z = situation.observation.pose.position
                views = graph_views(situation.world, situation.world.floors.current, (x, z), self.floor_views)
                self._scored = (views, node_scores(views, self.score, situation.target))
            views, scores = self._scored
            return exploitation_gains(frontiers, views, scores, self.config.exploitation)

    def exploration(self, frontiers: Sequence[Frontier], situation: Situation) -> list[float]:
        with self.telemetry.time("exploration"):
            floor = situation.world.active_floor
            paths = [situation.nav.path_cells(f.cell) for f in frontiers]
            c = self.config.exploration
            gains = exploration_gains(
                floor.obstacles(), ~floor.explored, paths, max_points=c.max_points, num_rays=c.num_rays,
                ray_length=self.ray_cells, gamma=c.gamma, normaliser=c.normaliser,
            )
            return [float(g) for g in gains]

    def propose(self, situation: Situation) -> NavGoal | None:
        agent = np.array(situation.nav.agent_cell())
        while True:
            candidates = self.candidates(self.frontiers(situation), situation)
            index = self.fusion.choose(candidates)
            self.record(situation, candidates, index)
            if index is None:
                if not candidates and self.retry_given_up(situation.world.floors.current):
                    continue
                return None
            frontier = candidates[index].frontier
            if portable.hypot(*(np.array(frontier.cell) - agent)) > self.reached_cells:
                return NavGoal(self.name, cell=frontier.cell, frontier=frontier)
            self.give_up(frontier.floor, frontier.cell)

    def record(self, situation: Situation, candidates: Sequence[FrontierCandidate], index: int | None) -> None:
        self.decisions.append({
            "step": situation.step,
            "floor": situation.world.floors.current,
            "chosen": index,
            "candidates": [
                {
                    "cell": [int(c.frontier.cell[0]), int(c.frontier.cell[1])],
                    "distance": round(float(c.distance), 3),
                    "exploitation_gain": c.exploitation_gain,
                    "exploration_gain": c.exploration_gain,
                }
                for c in candidates
            ],
        })

    # -- give-ups -----------------------------------------------------------------------------------------

    def same_place(self, a: tuple[int, int], b: tuple[int, int]) -> bool:
        """Two waypoint cells within ``blacklist_radius`` of each other."""
        return (a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 <= self.same_cells**2

    def blacklisted(self, floor: int, cell: tuple[int, int]) -> bool:
        return any(f == floor and self.same_place((r, c), cell) for f, r, c in self.blacklist)

    def retry_given_up(self, floor: int) -> bool:
        """Nothing is left to explore on ``floor`` but frontiers given up (after a stuck spell, a detour, a
        blocked path): forget them, at most ``retries`` times per floor, before concluding the floor is done."""
        if self.retries_left.get(floor, self.config.retries) <= 0 or not any(f == floor for f, _, _ in self.blacklist):
            return False
        self.retries_left[floor] = self.retries_left.get(floor, self.config.retries) - 1
        self.blacklist = [entry for entry in self.blacklist if entry[0] != floor]
        self.retried += 1
        return True

    def give_up(self, floor: int, cell: tuple[int, int]) -> None:
        self.blacklist.append((floor, cell[0], cell[1]))
        self.given_up += 1
        self.pursuit = None

    # -- feedback -----------------------------------------------------------------------------------------

    def on_unreachable(self, goal: NavGoal, situation: Situation) -> None:
        assert goal.cell is not None
        self.give_up(situation.world.floors.current, goal.cell)

    def on_progress(self, goal: NavGoal, situation: Situation) -> None:
        """Give up a frontier pursued longer than ``patience``, or pursued while stuck."""
        assert goal.cell is not None
        floor = situation.world.floors.current
        pursuit = self.pursuit
        if pursuit is None or pursuit.floor != floor or not self.same_place(pursuit.cell, goal.cell):
            self.pursuit = Pursuit(floor, goal.cell, situation.step)
        elif situation.step - pursuit.since > self.config.patience:
            self.give_up(floor, goal.cell)
        if situation.stuck:
            self.give_up(floor, goal.cell)

    def columns(self) -> dict[str, Any]:
        return {"frontiers_given_up": self.given_up, "frontier_retries": self.retried,
                "frontier_decisions": len(self.decisions)}
