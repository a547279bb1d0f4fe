"""Multi-floor search: stairs found in the height map (both ends), unexplored stairwells, the stair memory, the
floor-change strategies on hand-made worlds, and the agent climbing to a target upstairs in the simulator."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from sgnav.decision.frontier import FrontierConfig, FrontierPolicy
from sgnav.decision.progress import StuckConfig
from sgnav.decision.spin import SpinConfig, SpinPolicy
from sgnav.decision.stairs import FloorChangePolicy, FloorLog, FloorVisit, StairsPolicy
from sgnav.grid import GridSpec
from sgnav.stair_discovery import StairDiscoveryConfig, discover_flights, find_stairwells
from sgnav.stairs import StairConfig
from sgnav.testing import PictureWorld, TableScore
from sgnav.types import Action
from sgnav_plugins.fusion import NearestFusion

GRID = GridSpec(0.05, 0.0, 0.0, (160, 120))  # 6 m (x) by 8 m (z)
WHOLE = (slice(0, 160), slice(0, 120))
TREAD = 5  # [cells] 0.25 m


def staircase(rise: float, treads: int, sign: float = 1.0, landing: bool = True) -> np.ndarray:
    """A flight 1 m wide (x 2-3 m) rising along +z from z = 2 m by ``rise`` per 0.25 m tread (falling when
    ``sign`` is -1), between walls, on a flat floor; the next floor's landing beyond it when ``landing``."""
    height = np.zeros(GRID.shape, np.float32)
    for i in range(treads):
        height[40 + TREAD * i : 40 + TREAD * (i + 1), 40:60] = sign * rise * (i + 1)
    end = 40 + TREAD * treads
    height[end:, 40:60] = sign * rise * (treads + 1) if landing else np.nan
    height[:, 38:40] = height[:, 60:62] = 1.6  # walls, as high as the height cap keeps them
    return height


def test_a_staircase_of_018_m_treads_is_found_with_both_ends():
    flights = discover_flights(staircase(0.18, 15), GRID, 0.0, WHOLE, 1.8, StairDiscoveryConfig())
    assert len(flights) == 1
    flight = flights[0]
    assert flight.direction == "up" and flight.reaches_floor
    # bottom: on the floor in front of the first tread (z 2.0-2.25 m); top: on the landing at 16 x 0.18 m
    assert flight.bottom == pytest.approx([2.5, 0.0, 1.775], abs=0.06)
    assert flight.top == pytest.approx([2.5, 2.88, 5.975], abs=0.06)
    assert flight.box[0] >= 1.9 and flight.box[2] <= 3.1


def test_a_flight_seen_from_below_is_found_up_to_the_treads_seen():
    height = staircase(0.18, 15)
    height[height > 1.6] = np.nan  # above the mapping's height cap
    flight, = discover_flights(height, GRID, 0.0, WHOLE, 1.8, StairDiscoveryConfig())
    assert flight.direction == "up" and not flight.reaches_floor
    assert flight.bottom == pytest.approx([2.5, 0.0, 1.775], abs=0.06)
    assert flight.top[0] == pytest.approx(2.5, abs=0.06) and 1.2 < flight.top[1] < 1.65 and flight.top[2] > 3.5


def test_a_flight_down_seen_from_above_has_its_top_at_the_floor():
    height = staircase(0.18, 15, sign=-1.0, landing=False)
    flight, = discover_flights(height, GRID, 5.0, WHOLE, 1.8, StairDiscoveryConfig())
    assert flight.direction == "down"
    assert flight.top == pytest.approx([2.5, 5.0, 1.775], abs=0.06)  # the entrance, on this floor
    assert flight.bottom[1] == pytest.approx(5.0 - 15 * 0.18, abs=0.1) and flight.bottom[2] > 5.0


@pytest.mark.parametrize("height", [
    np.zeros(GRID.shape, np.float32),  # a flat floor
    np.where(np.arange(160)[:, None] >= 80, 0.4, 0.0).astype(np.float32) * np.ones((1, 120), np.float32),  # a step
    staircase(0.4, 6),  # treads too high to climb
    staircase(0.18, 2),  # two treads: a platform, not a flight to another floor
])
def test_a_flat_floor_a_high_step_or_a_platform_is_no_flight(height):
    assert discover_flights(height, GRID, 0.0, WHOLE, 1.8, StairDiscoveryConfig()) == []


def test_an_unexplored_stairwell_is_a_wide_hole_in_the_height_map_outside_blind_zones():
    explored = np.zeros(GRID.shape, bool)
    explored[10:150, 10:110] = True  # the house seen so far; the unknown around it is the outside
    height = np.where(explored, 0.0, np.nan).astype(np.float32)
    height[40:115, 40:60] = np.nan  # a 1 x 3.75 m opening: seen across, never seen into
    height[100:104, 100:104] = np.nan  # a small gap behind furniture
    explored[20:40, 80:100] = False  # a 1 x 1 m corner never looked at: too small for a flight
    height[20:40, 80:100] = np.nan
    blind = np.zeros(GRID.shape, bool)
    blind[10:30, 10:30] = True
    height[10:30, 10:30] = np.nan  # the floor under the camera where the agent spun
    wells = find_stairwells(explored, height, blind, GRID, StairDiscoveryConfig())
    assert len(wells) == 1
    assert wells[0].center == pytest.approx((2.5, 3.875), abs=0.05) and wells[0].area == pytest.approx(3.75, rel=0.1)
    explored[40:115, 40:60] = False  # never explored at all (nothing beyond it to see across it): still a well
    assert len(find_stairwells(explored, height, blind, GRID, StairDiscoveryConfig())) == 1
    explored[10:150, 10:110] = False  # nothing explored around it: the unknown outside the house is no well
    explored[0:5, 0:5] = True
    assert find_stairwells(explored, height, blind, GRID, StairDiscoveryConfig()) == []


def test_an_opening_looked_across_beside_a_room_not_entered_yet_is_a_stairwell_with_across_openings():
    """An opening the agent walked beside (seen across, no height) merges with the unknown of the room next to it
    into one component too large for a stairwell; with ``across_openings`` its looked-across part is the
    stairwell (step 4), and the room's unknown alone is none; without it (the default) there is none."""
    explored = np.zeros(GRID.shape, bool)
    explored[10:150, 10:110] = True
    height = np.where(explored, 0.0, np.nan).astype(np.float32)
    height[40:115, 40:60] = np.nan  # the opening: 1 x 3.75 m, seen across
    explored[40:115, 60:100] = False  # the room beside it, not entered yet: 2 x 3.75 m never seen
    height[40:115, 60:100] = np.nan
    blind = np.zeros(GRID.shape, bool)
    across = StairDiscoveryConfig(across_openings=True)
    assert find_stairwells(explored, height, blind, GRID, StairDiscoveryConfig()) == []
    wells = find_stairwells(explored, height, blind, GRID, across)
    assert len(wells) == 1
    assert wells[0].center == pytest.approx((2.5, 3.875), abs=0.05) and wells[0].area == pytest.approx(3.75, rel=0.1)
    explored[40:115, 40:60] = False  # the opening never seen across either: one unknown, a room's, no well
    assert find_stairwells(explored, height, blind, GRID, across) == []


def test_a_frames_blind_zone_is_what_it_explored_under_its_lowest_ray():
    """Cells a frame explores within the camera's blind radius are its blind zone; cells explored before (seen
    from farther) or left unexplored (behind a wall) are not."""
    world = PictureWorld("""
        ##########
        #........#
        #...A....#
        #........#
        ##########""", block=0.5)
    memory, floor = world.world.stairs, world.world.active_floor
    grid = floor.grid
    x, z = world.find("A")
    near = grid.world_to_cell(x + 1.0, z)  # 1 m east: within the level camera's blind radius (about 1.46 m)
    floor.explored[near] = False  # not explored by the painting: the next frame explores it
    world.situation()  # the first frame: it explored every painted cell around the agent
    blind = memory._blind[floor.index]
    assert blind[grid.world_to_cell(x + 0.5, z)] and not blind[grid.world_to_cell(x + 2.0, z)]
    floor.explored[near] = True  # explored by a frame 2.5 m away, which sees it
    world.situation(position=(x - 1.5, z), step=2)
    assert not blind[near]
    world.situation(position=(x + 0.25, z), step=3)  # a frame next to it did not explore it: not its blind zone
    assert not blind[near]


# -- the stair memory ---------------------------------------------------------------------------------------

STAIR_HALL = """
    ##############
    #A...........#
    #............#
    #.....ss.....#
    #............#
    ##############
"""


def test_two_object_nodes_of_one_flight_and_its_height_map_flight_are_one_known_stair():
    world = PictureWorld(STAIR_HALL, block=0.5)
    (x0, z), (x1, _) = world.blocks("s")
    world.add_object("stairs", (x0, z), height=1.5)
    world.add_object("stairs", (x1, z), height=0.9)
    world.situation()
    stairs = world.world.stairs.stairs
    assert len(stairs) == 1 and stairs[0].direction == "up" and stairs[0].sources == {"detection"}


def test_a_climb_makes_the_stair_a_known_way_back_from_the_new_floor():
    world = PictureWorld(STAIR_HALL, block=0.5)
    x, z = world.find("s")
    world.add_object("stairs", (x, z), height=1.5)
    world.situation()
    memory = world.world.stairs
    stair = memory.stairs[0]
    upper = world.world.floors.enter_floor(2.8)
    back = memory.link(stair, upper)
    assert stair.leads_to == upper.index and stair.status == "climbed"
    assert back.floor == upper.index and back.direction == "down" and back.leads_to == 0
    assert back.bottom == pytest.approx(stair.bottom) and back.top == pytest.approx(stair.top)


# -- leaving a floor: the strategies ------------------------------------------------------------------------

# A room open to the east (frontiers left) with a flight up in it (three treads of 0.5 m).
OPEN_HALL = """
    ################
    #A..............
    #...............
    #......sss......
    #..............#
    ################
"""

# A closed room (nothing left to explore) with a stair up in it.
CLOSED_HALL = OPEN_HALL.replace(".\n", "#\n")

UPSTAIRS_TABLE = {"bedroom": 0.9}  # a score that rates an upper floor's rooms (a bed's)
DOWNSTAIRS_TABLE = {"living room": 0.9, "kitchen": 0.9}  # and one that rates a ground floor's (a sofa's)


def floor_policies(world: PictureWorld, score=None, **config):
    """The stairs policy and both floor-change stages (early, explored) sharing one floor log."""
    spin = SpinPolicy(SpinConfig(), 12)
    stairs = StairsPolicy(StairConfig(**config), world.world, spin, floor_band=0.1)
    frontier = FrontierPolicy(FrontierConfig(), NearestFusion(), 0.05, score)
    log = FloorLog()
    early = FloorChangePolicy(stairs, "early", log, frontier, score)
    explored = FloorChangePolicy(stairs, "explored", log, score=score)
    for policy in (spin, stairs, frontier, early, explored):
        policy.reset(None)
    spin.turns_left = 0
    return stairs, early, explored


def hall_with_stair(picture: str = OPEN_HALL) -> PictureWorld:
    """The picture with its ``s`` blocks one flight rising eastward (its entrance at the floor)."""
    world = PictureWorld(picture, block=0.5)
    for i, position in enumerate(world.blocks("s")):
        world.add_object("stairs", position, height=0.3 + 0.6 * i)
    return world


def first_early_leave(world: PictureWorld, early: FloorChangePolicy, last_step: int,
                      before_each_step: Callable[[int], None] | None = None) -> int | None:
    """The first step, from 1 to ``last_step``, at which the early stage leaves the floor for a bed; None if
    it stays."""
    for step in range(1, last_step + 1):
        if before_each_step is not None:
            before_each_step(step)
        if early.propose(world.situation(step=step, target="bed")) is not None:
            return step
    return None


def test_exhaust_leaves_only_once_no_frontier_is_left():
    world = hall_with_stair()
    stairs, early, explored = floor_policies(world, strategy="exhaust", min_stay=0, decide_every=1)
    assert all(early.propose(world.situation(step=step)) is None for step in range(1, 30))
    goal = explored.propose(world.situation(step=30))  # the frontier policy proposed nothing
    assert goal is not None and goal.policy == "stairs" and stairs.climber.attempts == 1
    assert early.columns() == {"early_floor_changes": 0} and explored.columns() == {"floors_explored": 1}


@pytest.mark.parametrize("table, leaves", [(UPSTAIRS_TABLE, True), (DOWNSTAIRS_TABLE, False)],
                         ids=["upper-floor rooms score", "ground-floor rooms score"])
def test_floor_score_leaves_when_the_floor_upstairs_scores_above_this_one(table, leaves):
    world = hall_with_stair()
    stairs, early, _ = floor_policies(world, TableScore(table), strategy="floor_score", min_stay=0,
                                      decide_every=1)
    goal = early.propose(world.situation(target="bed"))
    assert (goal is not None and goal.policy == "stairs") == leaves
    assert stairs.climber.attempts == int(leaves) and early.early_leaves == int(leaves)


def test_floor_score_waits_min_stay_steps_and_decides_every_few_steps():
    world = hall_with_stair()
    _, early, _ = floor_policies(world, TableScore(UPSTAIRS_TABLE), strategy="floor_score", min_stay=20,
                                 decide_every=7)
    assert early.propose(world.situation(step=1)) is None  # arrival on the floor: step 1
    assert early.propose(world.situation(step=15)) is None  # a decision step (14 steps on), but too early
    assert early.propose(world.situation(step=24)) is None  # long enough (23 steps on), not a decision step
    assert early.propose(world.situation(step=29)) is not None  # 28 steps on: a decision step


def test_floor_score_stays_when_a_frontier_here_scores_better():
    world = hall_with_stair()
    x, z = world.blocks(".")[-1]  # a free block at the open east side, next to the frontier
    world.add_object("bed", (x, z))
    _, early, _ = floor_policies(world, TableScore({"bedroom": 0.5, "bed": 1.0}), strategy="floor_score",
                                 min_stay=0, decide_every=1)
    assert early.propose(world.situation(target="bed")) is None


def test_budget_leaves_after_budget_steps_without_a_new_object_category_on_the_floor():
    world = hall_with_stair()
    stairs, early, _ = floor_policies(world, strategy="budget", budget_steps=5, min_stay=0, decide_every=1)
    assert early.propose(world.situation(step=1)) is None
    assert early.propose(world.situation(step=4)) is None
    world.add_object("chair", world.find("A"))  # new evidence at step 5: the budget restarts
    assert early.propose(world.situation(step=5)) is None
    world.add_object("chair", world.find("."))  # another chair, a category seen on the floor before: no evidence
    assert early.propose(world.situation(step=9)) is None
    goal = early.propose(world.situation(step=10))
    assert goal is not None and goal.policy == "stairs" and stairs.climber.attempts == 1


@pytest.mark.parametrize("left_explored", [False, True], ids=["left with frontiers", "left explored"])
def test_a_visited_floor_is_revisited_only_when_it_was_left_with_frontiers(left_explored):
    world = hall_with_stair(CLOSED_HALL)
    stairs, _, explored = floor_policies(world, strategy="exhaust")
    world.situation()
    up = world.world.stairs.stairs[0]
    floors = world.world.floors
    upper = floors.enter_floor(2.8)  # the floor the stair was climbed to, visited and left again
    world.world.stairs.link(up, upper)
    floors.enter_floor(0.0)
    explored.log.visits[upper.index] = type(explored.log.visit(world.situation()))(0, 0, 0, left_explored)
    goal = explored.propose(world.situation(step=2))
    assert (goal is not None) != left_explored
    assert stairs.climber.attempts == int(not left_explored)


@pytest.mark.parametrize("start", [(0.75, 0.75), (7.25, 0.75)], ids=["west corner", "east corner"])
def test_with_no_way_out_known_the_agent_looks_into_an_unexplored_stairwell_at_both_ends(start):
    world = PictureWorld(CLOSED_HALL.replace("s", "."), block=0.5)
    floor = world.world.active_floor
    rows, cols = world.world.floors.grid.world_to_cell(np.array([4.5, 7.0]), np.array([1.0, 2.5]))
    floor.height[rows[0] : rows[1], cols[0] : cols[1]] = np.nan  # explored, never seen into: an opening
    stairs, _, explored = floor_policies(world, strategy="exhaust")
    goal = explored.propose(world.situation(position=start))
    assert goal is not None and goal.policy == "stairs" and stairs.probe is not None
    looked_from = []
    x, z, yaw, pitch = 0.0, 0.0, 0.0, 0.0
    for step in range(2, 40):  # walk to each view cell, turn to the well, look: the goals say how
        if goal.cell is not None:
            assert goal.pitch == pytest.approx(np.deg2rad(-30))
            x, z = (float(v) for v in world.world.floors.grid.cell_to_world(*goal.cell))
            assert not (4.5 <= x <= 7.0 and 1.0 <= z <= 2.5)  # beside the well, not in it
            looked_from.append((x, z))
        elif goal.action == Action.LOOK_DOWN:
            pitch = float(np.deg2rad(-30))
        else:
            yaw += np.pi / 6 if goal.action == Action.TURN_LEFT else -np.pi / 6
        goal = stairs.propose(world.situation(position=(x, z), yaw=yaw, step=step, pitch=pitch))
        if goal is None:
            break
    assert stairs.probe is None and stairs.probes == 1 and len(looked_from) == 2
    nearer, farther = looked_from  # the end nearer the agent first
    west, east = sorted(looked_from)
    assert west[0] < 5.3 and east[0] > 6.2  # at the well's two ends (x 4.5 and 7 m: its long axis runs east-west)
    assert nearer == (west if start[0] < 4 else east)
    assert world.world.stairs.stairwells(floor) == []  # looked into: not offered again
    assert explored.propose(world.situation(step=60)) is None  # nothing found there, nothing else: stop


@pytest.mark.parametrize("walked, gives_up", [(3, False), (StuckConfig().window, True)],
                         ids=["verdict on moves before the walk", "stuck for a window on the way"])
def test_a_look_gives_up_its_view_cell_when_stuck_for_a_window_on_the_way_to_it(walked, gives_up):
    """A stuck verdict a few steps after a view cell was chosen is about the turns and tilts before (a look at the
    well's other end): the walk goes on; one a whole window into the walk drops the cell (the next end is tried)."""
    world = PictureWorld(CLOSED_HALL.replace("s", "."), block=0.5)
    floor = world.world.active_floor
    rows, cols = world.world.floors.grid.world_to_cell(np.array([4.5, 7.0]), np.array([1.0, 2.5]))
    floor.height[rows[0] : rows[1], cols[0] : cols[1]] = np.nan  # explored, never seen into: an opening
    stairs, _, explored = floor_policies(world, strategy="exhaust")
    situation = world.situation(position=(0.75, 0.75))
    goal = explored.propose(situation)
    assert goal is not None and goal.cell is not None and stairs.probe is not None
    stairs.probe.steps = walked
    situation.stuck = True
    stairs.on_progress(goal, situation)
    assert (stairs.probe.cell is None) == gives_up


@pytest.mark.parametrize("early_stairwells", [True, False])
def test_leaving_early_looks_into_a_stairwell_only_with_early_stairwells(early_stairwells):
    world = PictureWorld(CLOSED_HALL.replace("s", "."), block=0.5)
    floor = world.world.active_floor
    rows, cols = world.world.floors.grid.world_to_cell(np.array([4.5, 7.0]), np.array([1.0, 2.5]))
    floor.height[rows[0] : rows[1], cols[0] : cols[1]] = np.nan  # explored, never seen into: an opening
    stairs, early, explored = floor_policies(world, strategy="budget", budget_steps=5, min_stay=0, decide_every=1,
                                             early_stairwells=early_stairwells)
    assert early.propose(world.situation(step=1)) is None  # arrival on the floor
    goal = early.propose(world.situation(step=10))  # 9 steps without a new object category
    assert (goal is not None and stairs.probe is not None) == early_stairwells
    assert early.early_leaves == int(early_stairwells)
    if not early_stairwells:  # the floor explored, the stairwell is a way out after all
        goal = explored.propose(world.situation(step=11))
        assert goal is not None and goal.policy == "stairs" and stairs.probe is not None


@pytest.mark.parametrize("strategy, radius, looks", [("floor_score", 2.5, True), ("floor_score", 0.0, False),
                                                     ("exhaust", 2.5, False)])
def test_a_stairwell_near_the_agent_is_looked_into_before_the_floor_is_explored(strategy, radius, looks):
    world = PictureWorld(OPEN_HALL.replace("s", "."), block=0.5)
    floor = world.world.active_floor
    rows, cols = world.world.floors.grid.world_to_cell(np.array([2.5, 5.0]), np.array([1.0, 2.5]))
    floor.height[rows[0] : rows[1], cols[0] : cols[1]] = np.nan  # an opening 1.5 m from the agent
    stairs, early, _ = floor_policies(world, TableScore(UPSTAIRS_TABLE), strategy=strategy,
                                      well_look_radius=radius)
    goal = early.propose(world.situation(step=1))  # the floor has frontiers, nothing is known of a way out
    assert (goal is not None and goal.policy == "stairs" and stairs.probe is not None) == looks
    assert early.early_leaves == 0  # a look is no floor change


@pytest.mark.parametrize("table, leaves_at", [(UPSTAIRS_TABLE, 1), ({}, 6), (DOWNSTAIRS_TABLE, None)],
                         ids=["upper-floor rooms score", "no floor scores", "ground-floor rooms score"])
def test_score_or_budget_leaves_for_a_better_floor_at_once_else_after_the_budget_for_one_not_worse(table, leaves_at):
    """A floor that scores higher is taken at once; after the budget, one that scores about the same is taken
    too, but not one that scores lower than this floor by more than the margin."""
    world = hall_with_stair()
    stairs, early, _ = floor_policies(world, TableScore(table), strategy="score_or_budget", budget_steps=5,
                                      min_stay=0, decide_every=1)
    assert first_early_leave(world, early, last_step=10) == leaves_at
    assert stairs.climber.attempts == int(leaves_at is not None)


@pytest.mark.parametrize("early_revisit, leaves_at", [(True, 1), (False, None)])
def test_leaving_early_goes_back_to_a_visited_floor_only_with_early_revisit(early_revisit, leaves_at):
    """The stair leads to a floor visited before and left with frontiers: leaving early takes it only with
    ``early_revisit``; once this floor has no frontier left, it is a way out either way."""
    world = hall_with_stair()
    stairs, early, explored = floor_policies(world, TableScore(UPSTAIRS_TABLE), strategy="score_or_budget",
                                             budget_steps=5, min_stay=0, decide_every=1, early_revisit=early_revisit)
    world.situation(step=0)  # the stair memory sees the flight
    (stair,) = world.world.stairs.on_floor(world.world.floors.current)
    stair.leads_to = world.world.floors.current + 1
    early.log.visits[stair.leads_to] = FloorVisit(arrived=0, categories=set(), evidence_step=0)
    assert first_early_leave(world, early, last_step=10) == leaves_at
    assert stairs.climber.attempts == int(leaves_at is not None)
    if leaves_at is None:
        goal = explored.propose(world.situation(step=11, target="bed"))
        assert goal is not None and goal.policy == "stairs" and stairs.climber.attempts == 1


@pytest.mark.parametrize("max_stay, leaves_at", [(0, None), (8, 9)])
def test_with_max_stay_a_floor_showing_new_categories_is_left_after_that_many_steps(max_stay, leaves_at):
    """A new object category every step keeps the budget's clock at zero; ``max_stay`` ends the stay anyway (the
    agent arrived at step 1)."""
    world = hall_with_stair()
    _, early, _ = floor_policies(world, TableScore({}), strategy="score_or_budget", budget_steps=5, min_stay=0,
                                 decide_every=1, max_stay=max_stay)

    def new_category(step: int) -> None:
        world.add_object(f"category_{step}", world.find("A"))

    assert first_early_leave(world, early, last_step=12, before_each_step=new_category) == leaves_at


@pytest.mark.parametrize("half_life, leaves_at", [(0, None), (5, 12)])
def test_a_floor_without_new_evidence_loses_value_until_an_unvisited_floor_beats_it(half_life, leaves_at):
    """This (ground) floor's rooms score above the floor upstairs', and nothing new turns up here: with
    ``value_half_life`` its value halves every that many steps until the upper floor's prior beats it by the
    margin; without, the agent stays for good."""
    world = hall_with_stair()
    _, early, _ = floor_policies(world, TableScore({"bedroom": 0.5, "living room": 0.9, "kitchen": 0.9}),
                                 strategy="floor_score", min_stay=0, decide_every=1, value_half_life=half_life)
    assert first_early_leave(world, early, last_step=40) == leaves_at


def test_a_floor_value_rising_is_new_evidence_and_restarts_the_halving():
    visit = FloorVisit(arrived=0, categories=set(), evidence_step=0)
    assert visit.discounted(0.4, step=10, half_life=10) == 0.4  # the first value is the best so far
    assert visit.discounted(0.4, step=30, half_life=10) == pytest.approx(0.1)  # two half-lives later
    assert visit.discounted(0.41, step=30, half_life=10) == pytest.approx(0.1025)  # a rise within noise: no evidence
    assert visit.discounted(0.5, step=40, half_life=10) == 0.5  # new evidence: the clock starts again
    assert visit.discounted(0.5, step=40, half_life=0) == 0.5


# A closed room with a stair up (u) and a stair down (d).
TWO_WAYS = """
    ################
    #A.............#
    #..u...........#
    #...........d..#
    ################
"""


@pytest.mark.parametrize("table, direction", [(UPSTAIRS_TABLE, "up"), (DOWNSTAIRS_TABLE, "down")],
                         ids=["upper-floor rooms score", "ground-floor rooms score"])
def test_with_floor_score_an_explored_floor_is_left_toward_the_better_scored_floor(table, direction):
    world = PictureWorld(TWO_WAYS, block=0.5)
    world.add_object("stairs", world.find("u"), height=1.5)
    world.add_object("stairs", world.find("d"), height=-1.5)
    stairs, _, explored = floor_policies(world, TableScore(table), strategy="floor_score")
    goal = explored.propose(world.situation(target="bed"))
    assert goal is not None and stairs.climber.attempt.direction == direction


# -- in the simulator ---------------------------------------------------------------------------------------


def test_the_agent_climbs_to_find_a_bed_upstairs(tmp_path):
    """A two-floor house whose only bed is upstairs: weighing the floors (``floor_score``), the baseline takes
    the stairs before its floor is explored, climbs, and stops at the bed."""
    from tests.test_nav_agent import context, run_episode

    env_config = {"name": "proc_house", "seed": 1, "num_houses": 2, "episodes_per_house": 2, "min_floors": 2,
                  "max_floors": 2}
    ctx = context(tmp_path, env=env_config, agent={"name": "sgnav", "build_scene_graph": False,
                                                   "stairs": {"strategy": "floor_score"}})
    env = ctx.env = ctx.build("env")
    episode = next(e for e in env.episodes() if e.episode_id == "val_1_0001_01")
    obs = env.reset(episode.episode_id)
    gt = env.ground_truth()
    assert episode.goal_category == "bed" and env.level == 0
    assert {o.floor for o in gt.objects if o.category == "bed"} == {1}
    agent = ctx.build("agent")
    run_episode(agent, env, obs, episode)
    report = agent.episode_report()
    assert env.episode_metrics().success
    assert report.columns["early_floor_changes"] == 1 and report.columns["stair_climbs"] == 1
    assert report.columns["floors_visited"] == 2 and env.level == 1
    # where the steps before the climb went: to the first stair mapped, to the first attempt, to the arrival
    seen, attempt, climb, last = (report.columns[k] for k in ("first_stair_seen_step", "first_attempt_step",
                                                                "first_climb_step", "last_climb_step"))
    assert 1 <= seen <= attempt < climb == last <= agent.steps  # one climb: the first is the last
    assert env.episode_metrics().extra["goal_on_final_floor"] == 1 and env.episode_metrics().extra["goal_on_start_floor"] == 0


@pytest.mark.parametrize("make, key", [
    (lambda: StairConfig(strategy="upstairs"), "stairs.strategy"),
    (lambda: StairConfig(score_margin=1.5), "stairs.score_margin"),
    (lambda: StairConfig(budget_steps=0), "stairs.budget_steps"),
    (lambda: StairDiscoveryConfig(max_rise=0.05), "stairs.discovery.floor_band"),
    (lambda: StairDiscoveryConfig(min_slope=2.0), "stairs.discovery.min_slope"),
    (lambda: StairDiscoveryConfig(well_min_area=20.0), "stairs.discovery.well_min_area"),
])
def test_bad_stair_settings_are_refused_with_the_key_named(make, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        make()


def test_a_stairwell_that_shrank_after_a_look_is_offered_again_up_to_the_look_limit():
    """An unexplored area wider than its opening is looked into from its edge, which may be too far from the
    flight's top to see down it; what the look leaves unexplored, if it shrank by WELL_SHRINK, is offered again
    (WELL_LOOKS looks at most), an unchanged one is not."""
    from sgnav.mapping import FloorMap
    from sgnav.stair_discovery import Stairwell
    from sgnav.stairs import WELL_LOOKS, WELL_SHRINK, StairMemory

    memory = StairMemory(StairConfig())
    floor = FloorMap.empty(0, 0.0, GRID, clearance=0.2)

    def well(z1: float) -> Stairwell:
        area = 1.0 * z1
        return Stairwell(np.zeros((1, 2), int), (0.5, z1 / 2), (0.0, 0.0, 1.0, z1), area)

    first = well(6.0)
    assert not memory.looked_into(0, first.box, first.area)
    memory.mark_probed(floor, first)
    assert memory.looked_into(0, first.box, first.area)  # the same area: looked into
    assert memory.looked_into(0, first.box)  # a stair's box (no area): looked into once touched
    assert not memory.looked_into(1, first.box, first.area)  # another floor
    smaller = well(6.0 * WELL_SHRINK)
    assert not memory.looked_into(0, smaller.box, smaller.area)  # the look mapped a fifth of it: look again
    areas = [smaller]
    for _ in range(WELL_LOOKS - 1):
        memory.mark_probed(floor, areas[-1])
        areas.append(well(areas[-1].box[3] * WELL_SHRINK))
    assert memory.looked_into(0, areas[-1].box, areas[-1].area)  # the look limit


def test_a_stairwell_that_grew_after_a_look_is_offered_again_with_across_openings():
    """A look into the part of an opening known then (its far end still unknown, or unreachable for a view) does
    not rule out the whole opening found later: with ``discovery.across_openings`` a stairwell whose area the
    largest place it touches is at most WELL_SHRINK of is offered again, one that grew less is not; without it
    (the default) neither is."""
    from sgnav.mapping import FloorMap
    from sgnav.stair_discovery import Stairwell
    from sgnav.stairs import WELL_SHRINK, StairMemory

    def well(z1: float) -> Stairwell:
        return Stairwell(np.zeros((1, 2), int), (0.5, z1 / 2), (0.0, 0.0, 1.0, z1), 1.0 * z1)

    slightly_larger, grown = well(2.0 / WELL_SHRINK * 0.95), well(2.0 / WELL_SHRINK * 1.05)
    for across, grown_offered in ((True, True), (False, False)):
        memory = StairMemory(StairConfig(discovery=StairDiscoveryConfig(across_openings=across)))
        memory.mark_probed(FloorMap.empty(0, 0.0, GRID, clearance=0.2), well(2.0))
        assert memory.looked_into(0, slightly_larger.box, slightly_larger.area)
        assert memory.looked_into(0, grown.box, grown.area) is not grown_offered
