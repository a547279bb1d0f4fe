"""The stairs policies: a climb (or a look into a stairwell) in progress (:class:`StairsPolicy`), and the decision
to leave the floor (:class:`FloorChangePolicy`).

A climb, step by step (the algorithms are in :mod:`sgnav.stairs`):

1. approach: walk on the 2D map to the reachable cell nearest the stair's entrance (with none within 1.5 m,
   the attempt fails unless the entrance itself is that close; so does an approach the stuck monitor catches
   once it is a stuck window old);
2. climb: on the 2.5D map, head for the highest (lowest, going down) reachable cell of the window around
   the agent within the stair's corridor, the camera tilted down by ``climb_pitch`` to see the treads; when
   nothing higher is reachable, head for the stair's far end; when that is not reachable either (treads in
   the camera's blind zone, a landing under the old floor's slab), step on along the stair (a few moves in a row);
3. arrival: enough floor points at the feet far from the old floor, two level moves in a row (or a blocked
   move: a wall where the flight ends), and nothing higher left to climb: the world model enters the new floor (the stair becomes a known way back), and the agent
   spins to look around.

An attempt longer than ``max_climb_steps``, or whose goal cannot be reached, fails; its stair is not offered
again (unless a new observation moves its entrance: the attempt went to the wrong place), except once, when
nothing else is left on the floor (the agent would stop).

A look into a stairwell walks to a reachable cell beside the nearer end of an unexplored stairwell, faces it with
the camera tilted down, then does the same at its other end (a flight is seen from the end it is entered at), and
marks it looked into: a flight down there is then in the height map. A stair seen only from
its far end is looked at the same way (its box is the place), so that its entrance is seen.

When to leave (``agent.stairs.strategy``): a floor-change policy before the frontier policy (``early``) leaves
when the strategy says so, one after it (``explored``) when no frontier is left here (every strategy):

- ``exhaust``: only when no frontier is left (the appendix's rule);
- ``floor_score``: every ``decide_every`` steps, when the best floor a known stair leads to has an expected
  score (its floor node, :mod:`sgnav.decision.floors`, rated by the ``score`` component) above this floor's by
  ``score_margin``; this floor's is the best exploitation gain of its frontiers over the object and region
  levels, and at least its own prior's score (a frontier with nothing known near it leads to more of the
  floor);
- ``budget``: after ``budget_steps`` without new semantic evidence on the floor: an object category not seen on
  it before (or, with ``max_stay``, after that many steps on the floor: a large floor shows new categories for
  long after the target's rooms were ruled out);
- ``score_or_budget``: when either rule says so: a better floor at once, else, after the budget, a fruitless floor
  for one whose score is not below this floor's by more than ``score_margin`` (not for a floor that is probably
  worse: the target is more likely in the unexplored rest of this one).

Every strategy but ``exhaust`` also looks into an unexplored stairwell within ``well_look_radius`` of the agent,
before the floor is explored, while no way down is known: a flight down is only seen from above its opening.

Early leaving waits ``min_stay`` steps after arriving on a floor. A way out leads to a floor not visited yet, or
to a visited floor that was left with frontiers; the better score comes first (``floor_score``), then floors not
visited yet, then the nearer entrance. While no way down is known, unexplored stairwells are ways out too once
the floor has no frontier left (also when leaving early with ``early_stairwells``): they are looked into.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from scipy import ndimage

from sgnav import portable
from sgnav.commonsense import priors_named
from sgnav.decision.exploitation import ExploitationConfig, Level, exploitation_gains, graph_views, node_scores
from sgnav.decision.floors import (
    StairDestination,
    destination_view,
    floor_node,
    own_floor_view,
    stair_destinations,
    visited_beyond,
)
from sgnav.decision.progress import StuckConfig
from sgnav.decision.situation import NavGoal, Situation
from sgnav.decision.spin import SpinPolicy
from sgnav.decision.target import turn_toward
from sgnav.interfaces import NodeView
from sgnav.mapping import segment_clear
from sgnav.nav_maps import nearest_cell
from sgnav.stair_discovery import Stairwell
from sgnav.stairs import (
    MIN_MOVE,
    SCORED_STRATEGIES,
    TIE_HEIGHT,
    KnownStair,
    StairClimber,
    StairConfig,
    arrived_on_new_floor,
    boxes_touch,
    climbing_goal,
    corridor_mask,
    region_of_box,
)
from sgnav.types import Action, EpisodeInfo
from sgnav.world_model import WorldModel

APPROACH_DONE = 0.3
"""[m] the approach ends when the reachable cell nearest the entrance is this close."""

APPROACH_RADIUS = 1.5
"""[m] the approach heads for the reachable cell nearest the entrance within this; with none, the attempt fails
unless the entrance itself is this close."""

ENTRANCE_TOLERANCE = 0.4
"""[m] leaving early, a stair is taken only when its entrance was seen this close to the floor's height."""

WELL_VIEW = (0.3, 1.0)
"""[m] a stairwell is looked into from a reachable cell this far (least, most) from it."""

WELL_END = 0.8
"""[m] a look at one end of a stairwell is from a cell whose nearest well cell lies this close to the end."""

WELL_SEARCH = 6.0
"""[m] side of the square searched for a flight around the spot of a stairwell just looked into."""

ARRIVED_CELLS = 2
"""[cells] a view cell this close to the agent counts as reached."""

STEP_ON = 0.3
"""[m] when the only climbing goal left is this close, the agent steps on toward the stair's far end."""

LEVEL_MOVES = 2
"""Moves in a row that kept the feet level before arrival (one can run along a tread)."""

STEP_ON_MOVES = 6
"""Moves in a row an attempt may step on blindly toward the stair's far end."""

FAR_END_RADIUS = 1.5
"""[m] the climbing goal at the far end is the reachable cell nearest to it within this."""

VALUE_RISE = 0.02
"""A floor's value rising by more than this over its best since arrival is new evidence of the target (less is
noise of the frontiers' gains)."""


@dataclass
class Probe:
    """A look into an unexplored stairwell: the well, the ends it is still to be looked into at (a flight is seen
    from the end it is entered at; rails guard the others), the cell it is looked into from now (None: not
    chosen), and the steps walked toward that cell."""

    well: Stairwell
    ends: list[int] = field(default_factory=lambda: [0, 1])
    cell: tuple[int, int] | None = None
    steps: int = 0


class StairsPolicy:
    """A stair climb or a stairwell look in progress (see the module docstring).

    Args:
        config: the stair procedure's parameters.
        world: the world model, told when the agent arrives on a floor and which places it looked into (its only
            writes).
        spin: the spin policy, restarted on arrival.
        floor_band: points within this height of the feet are floor points [m] (the mapping's).
        stuck_window: the stuck monitor's window [steps]: a verdict within the first this many steps of a walk to
            a stair's entrance or to a look's view cell judges moves made before it (a spin, the turns of a look),
            so it neither fails the approach nor drops the view cell.
    """

    name: str = "stairs"
    timing_module: str | None = "planning"

    def __init__(self, config: StairConfig, world: WorldModel, spin: SpinPolicy, floor_band: float,
                 stuck_window: int = StuckConfig().window) -> None:
        self.config = config
        self.world = world
        self.spin = spin
        self.floor_band = floor_band
        self.stuck_window = stuck_window
        self.climb_pitch = float(np.deg2rad(config.climb_pitch))

    def reset(self, episode: EpisodeInfo) -> None:
        self.climber = StairClimber(self.config)
        self.probe: Probe | None = None
        self.probes = 0
        # where a cross-floor episode's steps go: to the first stair mapped, to the first attempt, to the first
        # climb, and from the last climb on (the steps left to search the floor the episode ended on)
        self.first_attempt_step: int | None = None
        self.first_climb_step: int | None = None
        self.last_climb_step: int | None = None

    @property
    def climbing(self) -> bool:
        """An attempt is in its climbing stage."""
        return self.climber.attempt is not None and self.climber.attempt.phase == "climb"

    def propose(self, situation: Situation) -> NavGoal | None:
        if self.climber.attempt is not None:
            return self.stair_goal(situation)
        if self.probe is not None:
            return self.probe_goal(situation)
        return None

    def start(self, situation: Situation, stair: KnownStair) -> NavGoal | None:
        """Start an attempt on ``stair``."""
        if self.first_attempt_step is None:
            self.first_attempt_step = situation.step
        self.climber.start(stair, situation.world.active_floor)
        return self.stair_goal(situation)

    def start_probe(self, situation: Situation, well: Stairwell) -> NavGoal | None:
        """Start looking into ``well``, at its end nearer the agent first."""
        agent = np.array(situation.nav.agent_cell())
        nearer_first = np.argsort(portable.hypot(*(well.ends() - agent).T), kind="stable")
        self.probe = Probe(well, [int(end) for end in nearer_first])
        self.probes += 1
        return self.probe_goal(situation)

    # -- the climb ----------------------------------------------------------------------------------------

    def stair_goal(self, situation: Situation) -> NavGoal | None:
        """Stages 1 and 2 of the procedure, or the arrival spin; None (attempt failed) when the stair cannot
        be used."""
        attempt = self.climber.attempt
        assert attempt is not None
        attempt.steps += 1
        if attempt.steps > self.config.max_climb_steps:
            self.climber.fail()
            return None
        nav = situation.nav
        floor = situation.world.active_floor
        grid = floor.grid
        stair = attempt.stair = self.world.stairs.get(attempt.stair.stair_id)  # it may have been merged
        if attempt.phase == "approach":
            row, col = grid.world_to_cell(stair.entrance[0], stair.entrance[2])
            cell = nav.nearest_reachable((int(row), int(col)), radius=APPROACH_RADIUS)
            agent = nav.agent_cell()
            if cell is None:  # no way to the entrance (any more): climb from here only when it is near
                if portable.hypot(row - agent[0], col - agent[1]) * grid.resolution > APPROACH_RADIUS:
                    self.climber.fail()
                    return None
            elif portable.hypot(cell[0] - agent[0], cell[1] - agent[1]) * grid.resolution > APPROACH_DONE:
                return NavGoal(self.name, cell=cell, node_id=stair.stair_id)
            attempt.phase = "climb"
        pose = situation.observation.pose
        attempt.record_motion(pose.position)
        distance = nav.distance("2.5d")
        window_cells = int(round(self.config.window / grid.resolution))
        corridor = self.config.corridor / grid.resolution
        agent = nav.agent_cell()
        cell = climbing_goal(floor.height, distance, agent, window_cells, attempt.direction,
                             self.stair_axis(stair, situation), corridor)
        if self.arrived(situation, cell):
            return self.spin.propose(situation)
        if cell is None or not self.beyond_feet(cell, situation):
            cell = self.stair_far_end(stair, situation)
        if cell is None or portable.hypot(cell[0] - agent[0], cell[1] - agent[1]) * grid.resolution <= STEP_ON:
            return self.step_on(situation)
        attempt.steps_on = 0
        return NavGoal(self.name, cell=cell, layers="2.5d", pitch=self.climb_pitch, node_id=stair.stair_id)

    def step_on(self, situation: Situation) -> NavGoal | None:
        """Nothing left to climb is reachable on the map (treads in the camera's blind zone, a landing under the
        old floor's slab): turn along the stair (from its entrance to its far end) and step on, at most
        ``STEP_ON_MOVES`` level moves in a row (a move that rose or fell climbed a tread: the count starts again);
        a blocked move, or one more, fails the attempt."""
        attempt = self.climber.attempt
        assert attempt is not None
        if attempt.changed_level:
            attempt.steps_on = 0
        if attempt.steps_on >= STEP_ON_MOVES or (attempt.steps_on and situation.observation.collided):
            self.climber.fail()
            return None
        pose = situation.observation.pose
        stair = attempt.stair
        feet = np.array([pose.position[0], pose.position[2]])
        along = (stair.far_end - stair.entrance)[[0, 2]]
        if portable.hypot(*along) < MIN_MOVE or abs(stair.far_end[1] - stair.entrance[1]) < TIE_HEIGHT:
            along = stair.far_end[[0, 2]] - feet  # no rise seen along it: head for its far end
        ahead = feet + along / max(float(portable.hypot(*along)), 1e-9)
        turn = turn_toward(pose, float(ahead[0]), float(ahead[1]), situation.task.turn_angle)
        if turn is None:
            attempt.steps_on += 1
        action = Action.MOVE_FORWARD if turn is None else turn
        return NavGoal(self.name, action=action, pitch=self.climb_pitch, node_id=attempt.stair.stair_id)

    def beyond_feet(self, cell: tuple[int, int], situation: Situation) -> bool:
        """``cell`` lies more than the floor band above the feet (below, going down)."""
        attempt = self.climber.attempt
        assert attempt is not None
        floor = situation.world.active_floor
        sign = 1 if attempt.direction == "up" else -1
        return bool((floor.height[cell] + floor.base_height - situation.observation.pose.position[1]) * sign
                    > self.floor_band)

    def stair_axis(self, stair: KnownStair, situation: Situation) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) of the stair's entrance and of a point ``run_on`` beyond its far end (onto the landing)."""
        grid = situation.world.floors.grid
        entrance, far = stair.entrance[[0, 2]], stair.far_end[[0, 2]]
        along = far - entrance
        length = float(portable.hypot(*along))
        end = far + along / length * self.config.run_on if length > 0 else far
        cells = [np.array(grid.world_to_cell(p[0], p[1]), dtype=np.float64) for p in (entrance, end)]
        return cells[0], cells[1]

    def arrived(self, situation: Situation, climbing_cell: tuple[int, int] | None) -> bool:
        """Stage 3: enough floor points at the feet (in a frame at this height), far from the old floor (at the known floor's height, for a
        stair climbed before), ``LEVEL_MOVES`` level moves or a blocked one, and nothing higher (lower, when descending) left to
        climb in the window, since the camera looks down at the treads while climbing and sees many points at
        the feet height on every tread. On arrival the new floor's maps start."""
        attempt = self.climber.attempt
        assert attempt is not None
        world = situation.world
        mapping = world.last_mapping
        feet = situation.observation.pose.position[1]
        if mapping is not None and mapping.floor_points > self.config.floor_points:
            attempt.floor_seen = feet
        if not arrived_on_new_floor(attempt.floor_seen, feet, attempt.start_base, self.config):
            return False
        if attempt.level_moves < LEVEL_MOVES and not situation.observation.collided:
            return False  # a blocked move at the top (a wall where the flight ends) arrives without level moves
        known = attempt.stair.leads_to
        if known is not None and abs(world.floors.floors[known].base_height - feet) > self.floor_band:
            return False  # a stair climbed before: its floor's height is known
        if climbing_cell is not None and self.beyond_feet(climbing_cell, situation):
            return False
        self.world.enter_floor(situation.observation, via=attempt.stair)
        if self.first_climb_step is None:
            self.first_climb_step = situation.step
        self.last_climb_step = situation.step
        self.climber.finish()
        self.spin.restart()
        return True

    def stair_far_end(self, stair: KnownStair, situation: Situation) -> tuple[int, int] | None:
        """The reachable cell nearest to the stair's far end (its top going up, its bottom going down), among
        those of its corridor not behind the feet (not lower going up, not higher going down)."""
        attempt = self.climber.attempt
        assert attempt is not None
        floor = situation.world.active_floor
        grid = floor.grid
        end = grid.world_to_cell(stair.far_end[0], stair.far_end[2])
        reach = int(np.ceil(FAR_END_RADIUS / grid.resolution))
        window = (slice(max(int(end[0]) - reach, 0), max(int(end[0]) + reach + 1, 0)),
                  slice(max(int(end[1]) - reach, 0), max(int(end[1]) + reach + 1, 0)))
        sign = 1 if attempt.direction == "up" else -1
        feet = situation.observation.pose.position[1]
        with np.errstate(invalid="ignore"):
            ahead = (floor.height[window] + floor.base_height - feet) * sign >= -self.floor_band
        start, stop = self.stair_axis(stair, situation)
        usable = np.zeros(grid.shape, bool)
        usable[window] = (np.isfinite(situation.nav.distance("2.5d")[window]) & ahead
                          & corridor_mask(grid.shape, window, start, stop, self.config.corridor / grid.resolution))
        return nearest_cell(usable, (int(end[0]), int(end[1])), reach)

    # -- a look into a stairwell --------------------------------------------------------------------------

    def probe_goal(self, situation: Situation) -> NavGoal | None:
        """Walk to a view cell beside one end of the stairwell, face it with the camera down, then the other
        end; None once looked (or once a stair is known there)."""
        probe = self.probe
        assert probe is not None
        nav = situation.nav
        while probe.cell is None:
            if not probe.ends or self.stair_found(probe.well, situation):
                self.end_probe(situation)
                return None
            probe.cell = self.well_view_cell(probe.well, probe.ends.pop(0), situation)
            probe.steps = 0
        agent = nav.agent_cell()
        if portable.hypot(probe.cell[0] - agent[0], probe.cell[1] - agent[1]) > ARRIVED_CELLS:
            probe.steps += 1
            return NavGoal(self.name, cell=probe.cell, pitch=self.climb_pitch)
        rows, cols = probe.well.cells[:, 0], probe.well.cells[:, 1]
        nearest = int(np.argmin((rows - agent[0]) ** 2 + (cols - agent[1]) ** 2))
        x, z = situation.world.floors.grid.cell_to_world(rows[nearest], cols[nearest])
        pose = situation.observation.pose
        turn = turn_toward(pose, float(x), float(z), situation.task.turn_angle)
        if turn is not None:
            return NavGoal(self.name, action=turn, pitch=self.climb_pitch)
        if abs(pose.pitch - self.climb_pitch) > 1e-3:  # the agent tilts the camera before any goal's action
            return NavGoal(self.name, action=Action.LOOK_DOWN, pitch=self.climb_pitch)
        # this frame looked into the well (the world model has mapped it): search it, then the next end
        self.world.stairs.search_height_map(situation.world.active_floor, float(x), float(z), WELL_SEARCH)
        probe.cell = None
        return self.probe_goal(situation)

    def stair_found(self, well: Stairwell, situation: Situation) -> bool:
        """A known stair of this floor covers the well."""
        floor = situation.world.floors.current
        return any(boxes_touch(stair.box, well.box, 0.0) for stair in situation.world.stairs.on_floor(floor))

    def well_view_cell(self, well: Stairwell, end: int, situation: Situation) -> tuple[int, int] | None:
        """The reachable cell nearest the agent (by path) that lies ``WELL_VIEW`` from the well's ``end``, outside
        the well, with a clear line to it (a rail around an opening hides what is below: the camera is lower than
        a rail)."""
        nav = situation.nav
        floor = situation.world.active_floor
        grid = floor.grid
        distance = nav.distance("2d")
        reach = int(np.ceil(WELL_VIEW[1] / grid.resolution)) + 1
        r0, c0 = np.maximum(well.cells.min(axis=0) - reach, 0)
        r1, c1 = np.minimum(well.cells.max(axis=0) + reach + 1, grid.shape)
        inside = np.zeros((r1 - r0, c1 - c0), bool)
        inside[well.cells[:, 0] - r0, well.cells[:, 1] - c0] = True
        gap, (near_row, near_col) = ndimage.distance_transform_edt(~inside, return_indices=True)
        end_row, end_col = well.ends()[end] - np.array([r0, c0])
        at_end = portable.hypot(near_row - end_row, near_col - end_col) * grid.resolution <= WELL_END
        local = distance[r0:r1, c0:c1]
        usable = (np.isfinite(local) & at_end & (gap * grid.resolution >= WELL_VIEW[0])
                  & (gap * grid.resolution <= WELL_VIEW[1]))
        # what hides the well stands above the floor (a rail, a wall), unlike the opening's own holes; a thin
        # rail seen edge-on leaves gaps in the occupancy: lines through gaps of two cells do not count
        passable = ~ndimage.binary_dilation(floor.standing_obstacles()[r0:r1, c0:c1], iterations=2)
        rows, cols = np.nonzero(usable)
        for index in np.argsort(local[rows, cols], kind="stable"):
            row, col = int(rows[index]), int(cols[index])
            if segment_clear(passable, row, col, int(near_row[row, col]), int(near_col[row, col])):
                return row + int(r0), col + int(c0)
        return None

    def end_probe(self, situation: Situation) -> None:
        assert self.probe is not None
        self.world.stairs.mark_probed(situation.world.active_floor, self.probe.well)
        self.probe = None

    # -- feedback -----------------------------------------------------------------------------------------

    def on_unreachable(self, goal: NavGoal, situation: Situation) -> None:
        """A climb fails; a look gives up its view cell (the next end is tried)."""
        if self.climber.attempt is not None:
            self.climber.fail()
        elif self.probe is not None:
            self.probe.cell = None

    def on_progress(self, goal: NavGoal, situation: Situation) -> None:
        """Stuck on the way to a stair's entrance, the attempt fails (the planner is going round in circles: the
        rest of the attempt's budget would go the same way), unless the attempt is younger than the stuck window
        (the verdict is then about the moves before it; the window restarts, so a real stall is caught a window
        later); on the stair, its own step budget bounds the climb. A look gives up its view cell when the agent
        is stuck on the way to it, by the same rule (the turns and tilts of a look at the other end are moves in
        place)."""
        if not situation.stuck:
            return
        attempt = self.climber.attempt
        if attempt is not None and attempt.phase == "approach":
            if attempt.steps >= self.stuck_window:
                self.climber.fail()
        elif attempt is None and self.probe is not None and self.probe.steps >= self.stuck_window:
            self.probe.cell = None

    def columns(self) -> dict[str, Any]:
        return {
            "stairs_seen": len(self.world.stairs.stairs),
            "stair_attempts": self.climber.attempts,
            "stair_climbs": self.climber.climbs,
            "stair_failures": self.climber.failures,
            "stairwells_probed": self.probes,
            "first_stair_seen_step": self.world.stairs.first_seen_step,
            "first_attempt_step": self.first_attempt_step,
            "first_climb_step": self.first_climb_step,
            "last_climb_step": self.last_climb_step,
        }


# -- leaving a floor ------------------------------------------------------------------------------------------


@dataclass
class FloorVisit:
    """What the floor-change policies remember of a floor: the step the agent (last) arrived, the object
    categories seen there and the step the last new one appeared (new semantic evidence), whether it was left
    with no frontier, and the best value the floor had since the agent arrived with the step it was reached (new
    evidence of the target)."""

    arrived: int
    categories: set[str]
    evidence_step: int
    explored: bool = False
    best_value: float = -1.0
    value_step: int = 0

    def discounted(self, value: float, step: int, half_life: int) -> float:
        """``value`` halved every ``half_life`` steps since the floor's value last rose by more than
        ``VALUE_RISE`` over its best (0: ``value`` as is)."""
        if value > self.best_value + VALUE_RISE:
            self.best_value, self.value_step = value, step
        if half_life <= 0:
            return value
        return value * float(portable.power(0.5, (step - self.value_step) / half_life))


@dataclass
class FloorLog:
    """The floors of an episode as the floor-change policies saw them."""

    visits: dict[int, FloorVisit] = field(default_factory=dict)
    current: int | None = None

    def reset(self) -> None:
        self.visits.clear()
        self.current = None

    def visit(self, situation: Situation) -> FloorVisit:
        """This step on the current floor: an arrival when the floor changed; a category not seen on the floor
        before is new evidence (more chairs are not)."""
        floor = situation.world.floors.current
        categories = {node.category for node in situation.world.objects.nodes.values() if node.floor == floor}
        visit = self.visits.get(floor)
        if visit is None:
            visit = self.visits[floor] = FloorVisit(situation.step, categories, situation.step, value_step=situation.step)
        elif floor != self.current:
            visit.arrived = situation.step
            visit.evidence_step = situation.step
            visit.best_value, visit.value_step = -1.0, situation.step
        if not categories <= visit.categories:
            visit.categories |= categories
            visit.evidence_step = situation.step
        self.current = floor
        return visit

    def worth_visiting(self, destination: int | None, revisit: bool = True) -> bool:
        """A floor not visited yet, or (``revisit``) one left with frontiers."""
        if destination is None or destination not in self.visits:
            return True
        return revisit and not self.visits[destination].explored


@dataclass(frozen=True)
class WayOut:
    """A way to another floor: a known stair (with the floor it leads to), or an unexplored stairwell; its
    expected score (``floor_score``; else 0) and the straight-line distance to its entrance [m]."""

    destination: StairDestination | None
    well: Stairwell | None
    value: float
    distance: float

    def rank(self) -> tuple[float, bool, float]:
        """Sort key, best first: higher score, a floor not visited yet, nearer."""
        unvisited = self.destination is None or self.destination.floor is None
        return -self.value, not unvisited, self.distance


class FloorChangePolicy:
    """Leave the floor by a known stair, or look into a stairwell for one (see the module docstring).

    Its goals belong to the stairs policy, which carries the attempt on.

    Args:
        stairs: the stairs policy.
        stage: ``early`` (before the frontier policy: the strategy's rule) or ``explored`` (after it: no
            frontier is left here).
        log: the floors as seen so far (shared by both stages).
        frontier: the frontier policy (its frontiers, for ``floor_score``).
        score: the ``score`` component (``floor_score``).
        exploitation: the local subgraph's parameters (``floor_score``).
    """

    timing_module: str | None = "planning"

    def __init__(
        self,
        stairs: StairsPolicy,
        stage: Literal["early", "explored"],
        log: FloorLog,
        frontier: Any = None,
        score: Any = None,
        exploitation: ExploitationConfig | None = None,
    ) -> None:
        self.stairs = stairs
        self.stage = stage
        self.name = "floor_change" if stage == "explored" else "leave_floor"
        self.log = log
        self.config = stairs.config
        self.frontier = frontier
        self.score = score
        self.exploitation = exploitation or ExploitationConfig()
        self.priors = priors_named(self.config.floor_priors)
        if stage == "early" and self.config.strategy in SCORED_STRATEGIES and (score is None or frontier is None):
            raise ValueError(f"stairs.strategy={self.config.strategy} needs a score component and the frontier policy")

    def reset(self, episode: EpisodeInfo) -> None:
        self.log.reset()
        self.early_leaves = 0
        self.retried: set[int] = set()  # ids of the failed stairs tried once more

    def propose(self, situation: Situation) -> NavGoal | None:
        visit = self.log.visit(situation)
        if self.stage == "explored":
            visit.explored = True
            goal = self.leave(self.ways_out(situation), situation)
            return goal if goal is not None else self.retry_failed(situation)
        strategy = self.config.strategy
        if strategy == "exhaust":
            return None
        look = self.look_into_near_well(situation)
        if look is not None:
            return look
        stayed = situation.step - visit.arrived
        if stayed < self.config.min_stay or stayed % self.config.decide_every:
            return None
        max_stay = self.config.max_stay
        stalled = situation.step - visit.evidence_step >= self.config.budget_steps or 0 < max_stay <= stayed
        if strategy == "budget":
            return self.leave_early(self.ways_out(situation), situation) if stalled else None
        ways = self.ways_out(situation)
        if not ways:
            return None
        best = min(ways, key=WayOut.rank)
        here = visit.discounted(self.value_here(situation), situation.step, self.config.value_half_life)
        if best.value > here + self.config.score_margin:
            return self.leave_early([best], situation)
        if strategy == "score_or_budget" and stalled:  # a fruitless floor, left for one not clearly worse
            return self.leave_early([w for w in ways if w.value >= here - self.config.score_margin], situation)
        return None

    def look_into_near_well(self, situation: Situation) -> NavGoal | None:
        """Look into an unexplored stairwell within ``well_look_radius`` of the agent while no way down is known
        and the floor below is worth visiting: it costs a few steps here, and a flight down is only seen from
        above its opening."""
        if self.config.well_look_radius <= 0:
            return None
        world = situation.world
        known = stair_destinations(world, world.floors.current, self.config.min_floor_separation)
        agent = np.array(situation.nav.agent_cell())
        reach = self.config.well_look_radius / world.floors.grid.resolution
        near = [well for well in self.open_stairwells(situation, known)
                if np.min(portable.hypot(*(well.cells - agent).T)) <= reach]
        return self.stairs.start_probe(situation, near[0]) if near else None

    def leave_early(self, ways: list[WayOut], situation: Situation) -> NavGoal | None:
        goal = self.leave(ways, situation)
        if goal is not None or self.stairs.probe is not None:
            self.early_leaves += 1
        return goal

    def leave(self, ways: list[WayOut], situation: Situation) -> NavGoal | None:
        """Take the best way out: climb its stair, or look into its stairwell."""
        for way in sorted(ways, key=WayOut.rank):
            if way.destination is not None:
                goal = self.stairs.start(situation, way.destination.stair)
            else:
                assert way.well is not None
                goal = self.stairs.start_probe(situation, way.well)
            if goal is not None:
                return goal
        return None

    def retry_failed(self, situation: Situation) -> NavGoal | None:
        """Nothing else is left here: each failed stair of this floor is tried once more (an approach that went
        round in circles, or a climb cut short, may go through from where the agent is now); the agent would
        stop otherwise."""
        floor = situation.world.floors.current
        failed = [s for s in situation.world.stairs.on_floor(floor) if s.status == "failed" and s.stair_id not in self.retried]
        for stair in failed:
            self.retried.add(stair.stair_id)
            stair.status = "new"
        return self.leave(self.ways_out(situation), situation) if failed else None

    # -- ways out and their scores ------------------------------------------------------------------------

    def open_stairwells(self, situation: Situation, known: list[StairDestination]) -> list[Stairwell]:
        """The stairwells of this floor not looked into yet, while no stair down is known (``known``: this
        floor's stairs) and the floor below is worth visiting: ways down, maybe."""
        world = situation.world
        below = visited_beyond(world, world.floors.current, "down", self.config.min_floor_separation)
        if any(d.direction == "down" for d in known) or not self.log.worth_visiting(below, self.revisits()):
            return []
        return world.stairs.stairwells(world.active_floor)

    def revisits(self) -> bool:
        """Whether a visited floor left with frontiers is a way out: always once this floor has none left, and
        leaving early only with ``early_revisit``."""
        return self.stage == "explored" or self.config.early_revisit

    def ways_out(self, situation: Situation) -> list[WayOut]:
        """The known stairs to floors worth visiting, and, while no stair down is known and the floor below is
        worth visiting, the stairwells not looked into yet (ways down, maybe; leaving early, only with
        ``early_stairwells``). Leaving early, a stair whose
        entrance was not seen at the floor (a flight seen from its far end) is a place to look at first."""
        world = situation.world
        floor = world.floors.current
        separation = self.config.min_floor_separation
        x, _, z = situation.observation.pose.position
        known = stair_destinations(world, floor, separation)
        base = world.active_floor.base_height
        destinations, looks = [], []
        revisit = self.revisits()
        for d in known:
            if not self.log.worth_visiting(d.floor, revisit):
                continue
            if self.stage == "explored" or abs(d.stair.entrance[1] - base) <= ENTRANCE_TOLERANCE:
                destinations.append(d)
            elif not world.stairs.looked_into(floor, d.stair.box):
                looks.append(d)
        views = [destination_view(world, d, floor, self.priors) for d in destinations + looks]
        wells = [region_of_box(d.stair.box, world.floors.grid) for d in looks]
        if self.stage == "explored" or self.config.early_stairwells:
            stairwells = self.open_stairwells(situation, known)
            below = visited_beyond(world, floor, "down", separation)
            wells += stairwells
            views += [floor_node(world, below, "down", well.center, floor, self.priors) for well in stairwells]
        values = self.floor_values(views, situation)
        ways = [WayOut(d, None, v, float(portable.hypot(d.stair.entrance[0] - x, d.stair.entrance[2] - z)))
                for d, v in zip(destinations, values)]
        ways += [WayOut(None, well, v, float(portable.hypot(well.center[0] - x, well.center[1] - z)))
                 for well, v in zip(wells, values[len(destinations):])]
        return ways

    def floor_values(self, views: list[NodeView], situation: Situation) -> list[float]:
        """The score of each floor node (0 without ``floor_score`` or a score)."""
        if self.config.strategy not in SCORED_STRATEGIES or self.score is None or not views:
            return [0.0] * len(views)
        return [float(np.clip(v, 0.0, 1.0)) for v in self.score.score(views, situation.target)]

    def value_here(self, situation: Situation) -> float:
        """This floor's expected score: its frontiers' best exploitation gain over the object and region levels,
        at least its own prior's score; 0 without frontiers."""
        frontiers = self.frontier.frontiers(situation)
        if not frontiers:
            return 0.0
        world = situation.world
        floor = world.floors.current
        own = own_floor_view(world, floor, self.config.min_floor_separation, self.priors)
        prior = float(np.clip(self.score.score([own], situation.target)[0], 0.0, 1.0))
        levels: list[Level] = [level for level in self.exploitation.levels if level != "floor"]
        if not levels:
            return prior
        x, _, z = situation.observation.pose.position
        views = graph_views(world, floor, (x, z), None)
        scores = node_scores(views, self.score, situation.target)
        gains = exploitation_gains(frontiers, views, scores, replace(self.exploitation, levels=levels))
        return max(prior, max(gains))

    # -- feedback (its goals belong to the stairs policy) -------------------------------------------------

    def on_unreachable(self, goal: NavGoal, situation: Situation) -> None:
        """Never owns a goal."""

    def on_progress(self, goal: NavGoal, situation: Situation) -> None:
        """Never owns a goal."""

    def columns(self) -> dict[str, Any]:
        if self.stage == "explored":
            return {"floors_explored": sum(visit.explored for visit in self.log.visits.values())}
        return {"early_floor_changes": self.early_leaves}
