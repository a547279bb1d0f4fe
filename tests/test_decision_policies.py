"""Each goal policy on hand-made picture worlds, without the simulator: proposals, give-ups, recovery, stuck and
stair-failure paths, and the agent loop's execution of a goal."""

from __future__ import annotations

import sys
from dataclasses import dataclass, replace

import numpy as np
import pytest

from sgnav import ComponentSpec, hookimpl
from sgnav.context import BuildContext
from sgnav.decision.escape import EscapeConfig, EscapePolicy, boxed_in, escape_point
from sgnav.decision.frontier import FrontierConfig, FrontierPolicy
from sgnav.decision.progress import StuckConfig, StuckMonitor, diagnose_failure
from sgnav.decision.spin import SpinConfig, SpinPolicy
from sgnav.decision.stairs import STEP_ON_MOVES, FloorChangePolicy, FloorLog, StairsPolicy
from sgnav.decision.target import TargetConfig, TargetPolicy
from sgnav.registry import load_registry
from sgnav.stairs import StairConfig, arrived_on_new_floor
from sgnav.telemetry import Telemetry
from sgnav.testing import Box, BoxWorld, BoxWorldEnv, PictureWorld, ScriptedVerifier, room
from sgnav.types import Action, Pose
from sgnav_plugins.fmm_planner import fmm_distance
from sgnav_plugins.fusion import NearestFusion

RESOLUTION = 0.05
STUCK_WINDOW = 10
"""[steps] the stuck window of the stairs policies built here."""

# Two ways out of a room (blocks of 0.5 m): a wide opening east, a door south near the agent.
TWO_EXITS = """
    ############
    #A..........
    #...........
    #..........#
    #####..#####
"""

# A chair in the east of a closed room.
CHAIR_ROOM = """
    ##########
    #A.......#
    #........#
    #......c.#
    #........#
    ##########
"""


def frontier_policy(**config) -> FrontierPolicy:
    policy = FrontierPolicy(FrontierConfig(**config), NearestFusion(), RESOLUTION)
    policy.reset(None)
    return policy


def target_policy(verifier=None, **config) -> TargetPolicy:
    policy = TargetPolicy(TargetConfig(**config), verifier or ScriptedVerifier(), Telemetry())
    policy.reset(None)
    return policy


# -- spin ---------------------------------------------------------------------------------------------------


def test_spin_turns_a_full_circle_then_passes_and_restarts_on_request():
    world = PictureWorld(CHAIR_ROOM, {"c": "chair"}, block=0.5)
    spin = SpinPolicy(SpinConfig(), turns_per_circle=12)
    spin.reset(None)
    situation = world.situation()
    goals = []
    while (goal := spin.propose(situation)) is not None:
        goals.append(goal)
        spin.on_progress(goal, situation)
    assert len(goals) == 12 and all(g.action == Action.TURN_LEFT for g in goals)
    spin.restart()
    assert spin.propose(situation) is not None
    disabled = SpinPolicy(SpinConfig(enabled=False), turns_per_circle=12)
    disabled.reset(None)
    assert disabled.propose(situation) is None


# -- escape -------------------------------------------------------------------------------------------------

# The agent in a corner: walls north and west, 0.125 m from its centre (within the clearance kept from them).
CORNER = """
    ##########
    #A.......#
    #........#
    #........#
    #........#
    #........#
    ##########
"""


def escape_policy(**config) -> EscapePolicy:
    policy = EscapePolicy(EscapeConfig(**config))
    policy.reset(None)
    return policy


def test_escape_turns_away_from_the_walls_it_stands_too_close_to_and_steps_forward():
    world = PictureWorld(CORNER, block=0.25)
    situation = world.situation()
    assert boxed_in(situation)
    x, z = escape_point(situation, EscapeConfig().radius)
    agent_x, agent_z = world.start.position[0], world.start.position[2]
    assert x >= agent_x and z >= agent_z and (x, z) != (agent_x, agent_z)  # into the room, not into a wall
    policy = escape_policy()
    yaw, actions = 0.0, []
    while (goal := policy.propose(world.situation(yaw=yaw))) is not None and goal.action != Action.MOVE_FORWARD:
        actions.append(goal.action)
        yaw += np.deg2rad(world.task.turn_angle) * (1 if goal.action == Action.TURN_LEFT else -1)
    assert goal is not None and len(actions) <= world.task.turns_per_circle // 2
    assert len(set(actions)) == 1 and policy.escapes == 1  # one way round, one escape
    in_the_open = world.situation(position=(agent_x + 0.5, agent_z + 0.5))
    assert not boxed_in(in_the_open) and policy.propose(in_the_open) is None


def test_escapes_stop_after_max_escapes_and_none_with_zero():
    world = PictureWorld(CORNER, block=0.25)
    policy = escape_policy(max_escapes=2)
    yaw = 0.0
    moves = 0
    for _ in range(3 * world.task.turns_per_circle):
        goal = policy.propose(world.situation(yaw=yaw))
        if goal is None:
            break
        if goal.action == Action.MOVE_FORWARD:
            moves += 1  # the agent stays put, as after a blocked move
        else:
            yaw += np.deg2rad(world.task.turn_angle) * (1 if goal.action == Action.TURN_LEFT else -1)
    assert moves == 2 and policy.escapes == 2 and policy.propose(world.situation(yaw=yaw)) is None
    assert escape_policy(max_escapes=0).propose(world.situation()) is None


# -- frontier -----------------------------------------------------------------------------------------------


def test_frontier_policy_goes_to_the_nearest_exit_and_records_the_decision():
    world = PictureWorld(TWO_EXITS, block=0.5)
    policy = frontier_policy()
    situation = world.situation()
    frontiers = policy.frontiers(situation)
    assert len(frontiers) == 2
    goal = policy.propose(situation)
    nearest = min(frontiers, key=lambda f: f.distance)
    assert goal is not None and goal.policy == "frontier" and goal.cell == nearest.cell
    decision = policy.decisions[-1]
    assert decision["chosen"] is not None and len(decision["candidates"]) == 2
    assert decision["candidates"][decision["chosen"]]["cell"] == list(nearest.cell)


def test_unreachable_and_overdue_frontiers_are_given_up():
    world = PictureWorld(TWO_EXITS, block=0.5)
    policy = frontier_policy(patience=3, retries=0)
    situation = world.situation()
    first = policy.propose(situation)
    policy.on_unreachable(first, situation)  # the planner found no way: the next choice is the other exit
    second = policy.propose(world.situation(step=2))
    assert second.cell != first.cell and policy.given_up == 1
    for step in range(3, 8):  # pursued longer than its patience
        policy.on_progress(second, world.situation(step=step))
    assert policy.given_up == 2
    assert policy.propose(world.situation(step=9)) is None  # both exits given up


def test_a_frontier_pursued_while_stuck_is_given_up():
    world = PictureWorld(TWO_EXITS, block=0.5)
    policy = frontier_policy()
    situation = world.situation()
    goal = policy.propose(situation)
    situation.stuck = True
    policy.on_progress(goal, situation)
    assert policy.given_up == 1 and policy.blacklisted(0, goal.cell)


def test_a_chosen_frontier_the_agent_stands_at_is_given_up_and_the_next_chosen():
    world = PictureWorld(TWO_EXITS, block=0.5)
    policy = frontier_policy()
    nearest = min(policy.frontiers(world.situation()), key=lambda f: f.distance)
    x, z = world.world.floors.grid.cell_to_world(*nearest.cell)
    goal = policy.propose(world.situation(position=(float(x), float(z) - 0.2), step=2))
    assert policy.given_up == 1 and goal is not None and goal.cell != nearest.cell


# -- target -------------------------------------------------------------------------------------------------


def test_target_policy_walks_to_a_view_cell_of_an_accepted_chair():
    world = PictureWorld(CHAIR_ROOM, {"c": "chair"}, block=0.5)
    verifier = ScriptedVerifier()
    policy = target_policy(verifier)
    goal = policy.propose(world.situation())
    assert goal is not None and goal.cell is not None and goal.node_id == 0
    x, z = world.world.floors.grid.cell_to_world(*goal.cell)
    chair = np.array(world.find("c"))
    assert np.hypot(x - chair[0], z - chair[1]) < 0.25 + 0.6  # within stop distance of the chair's box
    request = verifier.requests[0]
    assert request.target == "chair" and request.node.label == "chair" and request.num_detections == 1


def test_target_policy_faces_the_chair_and_stops_when_near():
    world = PictureWorld(CHAIR_ROOM, {"c": "chair"}, block=0.5)
    policy = target_policy()
    cx, cz = world.find("c")
    west = world.situation(position=(cx - 0.6, cz), yaw=0.0)  # looking along -z (north): chair to the east
    goal = policy.propose(west)
    assert goal.action == Action.TURN_RIGHT and goal.reason == "target"
    facing = world.situation(position=(cx - 0.6, cz), yaw=-np.pi / 2, step=2)  # looking east
    assert policy.propose(facing).action == Action.STOP


def test_a_rejected_chair_is_not_pursued_until_it_is_seen_again():
    world = PictureWorld(CHAIR_ROOM, {"c": "chair"}, block=0.5)
    verifier = ScriptedVerifier({0: "rejected"})
    policy = target_policy(verifier)
    assert policy.propose(world.situation()) is None
    assert policy.propose(world.situation(step=2)) is None
    assert len(verifier.requests) == 1  # one verdict per node and evidence
    world.world.objects.nodes[0].num_detections += 1  # new evidence: asked again
    policy.propose(world.situation(step=3))
    assert len(verifier.requests) == 2
    assert policy.columns()["verifier_rejected"] == 2 and policy.target_seen


def test_an_unreachable_or_stuck_target_waits_retry_steps():
    world = PictureWorld(CHAIR_ROOM, {"c": "chair"}, block=0.5)
    policy = target_policy(retry_steps=5)
    situation = world.situation(step=1)
    goal = policy.propose(situation)
    policy.on_unreachable(goal, situation)
    assert policy.propose(world.situation(step=3)) is None
    goal = policy.propose(world.situation(step=7))
    assert goal is not None
    stuck = world.situation(step=8)
    stuck.stuck = True
    policy.on_progress(goal, stuck)
    assert policy.propose(world.situation(step=9)) is None


def test_low_confidence_candidates_are_ignored():
    world = PictureWorld(CHAIR_ROOM, block=0.5)
    world.add_object("chair", world.find("."), confidence=0.3)
    policy = target_policy(min_confidence=0.5)
    assert policy.propose(world.situation()) is None and not policy.target_seen


# -- stairs ---------------------------------------------------------------------------------------------------

# A walled-off stair: the agent cannot reach it.
WALLED_STAIR = """
    ##########
    #A...#...#
    #....#.s.#
    #....#...#
    ##########
"""


def stairs_policies(world: PictureWorld, **config) -> tuple[StairsPolicy, FloorChangePolicy, SpinPolicy]:
    """The stairs policy, the floor change once the floor is explored, and the spin (done)."""
    spin = SpinPolicy(SpinConfig(), 12)
    stairs = StairsPolicy(StairConfig(**config), world.world, spin, floor_band=0.1, stuck_window=STUCK_WINDOW)
    floor_change = FloorChangePolicy(stairs, "explored", FloorLog())
    for policy in (spin, stairs, floor_change):
        policy.reset(None)
    spin.turns_left = 0
    return stairs, floor_change, spin


def add_rising_stair(world: PictureWorld, char: str = "s") -> int:
    x, z = world.find(char)
    return world.add_object("stairs", (x, z), height=1.5)


def test_floor_change_without_stairs_proposes_nothing():
    world = PictureWorld(CHAIR_ROOM, block=0.5)
    stairs, floor_change, _ = stairs_policies(world)
    assert floor_change.propose(world.situation()) is None
    assert world.world.stairs.stairs == [] and stairs.climber.attempts == 0


def test_an_unreachable_stair_fails_its_attempt_and_is_tried_once_more_only_when_nothing_else_is_left():
    world = PictureWorld(WALLED_STAIR, block=0.5)
    add_rising_stair(world)
    stairs, floor_change, _ = stairs_policies(world)
    approach = floor_change.propose(world.situation())
    assert stairs.climber.attempts == 1 and approach.policy == "stairs" and approach.layers == "2d"
    x, z = world.world.floors.grid.cell_to_world(*approach.cell)  # the reachable cell nearest the entrance
    at_entrance = world.situation(position=(float(x), float(z)), step=2, yaw=np.pi / 2)  # facing west
    step_on = stairs.propose(at_entrance)  # nothing higher is reachable, nor the far end: step on toward it
    assert stairs.climbing and step_on.action in (Action.TURN_LEFT, Action.TURN_RIGHT)
    assert step_on.pitch == pytest.approx(np.deg2rad(-30))
    far = world.world.stairs.stairs[0].far_end
    toward = float(np.arctan2(-(far[0] - x), -(far[2] - z)))  # facing the stair (habitat yaw: forward is -z)
    facing = world.situation(position=(float(x), float(z)), step=3, yaw=toward)
    assert stairs.propose(facing).action == Action.MOVE_FORWARD
    blocked = world.situation(position=(float(x), float(z)), step=4, yaw=toward, collided=True)
    assert stairs.propose(blocked) is None  # the wall: the attempt fails
    assert stairs.climber.attempt is None and stairs.climber.failures == 1
    assert world.world.stairs.stairs[0].status == "failed"
    assert floor_change.ways_out(world.situation(step=5)) == []  # the stair failed: no way out
    assert diagnose_failure("", True, stairs.climber.failures, stairs.climbing, False) == "stair_failure"
    retry = floor_change.propose(world.situation(step=5))  # but nothing else is left: once more, not twice
    assert retry is not None and retry.policy == "stairs" and stairs.climber.attempts == 2
    stairs.on_unreachable(retry, world.situation(step=6))
    assert stairs.climber.failures == 2 and floor_change.propose(world.situation(step=7)) is None


def at_height(situation, feet: float):
    """``situation`` with the agent's feet at ``feet`` [m] (on a stair's tread)."""
    pose = situation.observation.pose
    lifted = Pose((pose.position[0], feet, pose.position[2]), pose.yaw, pose.pitch, pose.camera_height)
    return replace(situation, observation=replace(situation.observation, pose=lifted))


@pytest.mark.parametrize("rise", [0.0, 0.17], ids=["level moves", "each move climbs a tread"])
def test_stepping_on_blindly_fails_after_a_few_level_moves_but_goes_on_while_the_moves_climb(rise):
    world = PictureWorld(WALLED_STAIR, block=0.5)
    add_rising_stair(world)
    stairs, floor_change, _ = stairs_policies(world)
    approach = floor_change.propose(world.situation())
    x, z = (float(v) for v in world.world.floors.grid.cell_to_world(*approach.cell))
    far = world.world.stairs.stairs[0].far_end
    toward = float(np.arctan2(-(far[0] - x), -(far[2] - z)))
    goals = [stairs.propose(at_height(world.situation(position=(x, z), step=step, yaw=toward), rise * step))
             for step in range(2, STEP_ON_MOVES + 5)]
    if rise:  # the treads are in the camera's blind zone, and every move rose by one: the climb goes on
        assert all(goal is not None and goal.action == Action.MOVE_FORWARD for goal in goals)
        assert stairs.climber.failures == 0
    else:
        assert [goal is None for goal in goals].index(True) == STEP_ON_MOVES  # that many moves, then it fails
        assert stairs.climber.failures == 1


@pytest.mark.parametrize("floor_seen, feet, arrived", [
    (None, 2.9, False),  # no frame saw the floor at the feet
    (2.9, 2.9, True),
    (2.6, 2.9, False),  # the floor was seen a tread lower
    (1.2, 1.2, False),  # a landing halfway: too near the old floor
])
def test_arrival_wants_the_floor_seen_at_the_feet_far_from_the_old_floor(floor_seen, feet, arrived):
    assert arrived_on_new_floor(floor_seen, feet, 0.0, StairConfig()) == arrived


@pytest.mark.parametrize("age, fails", [(3, False), (STUCK_WINDOW, True)],
                         ids=["verdict on moves before the attempt", "stuck for a window on the way"])
def test_an_approach_that_gets_stuck_fails_its_attempt_once_it_is_a_stuck_window_old(age, fails):
    """A stuck verdict a few steps into an approach is about what the agent did before it (a spin in place): the
    approach goes on; one a whole window into it fails the attempt."""
    world = PictureWorld(WALLED_STAIR.replace("#...#", "#....", 1), block=0.5)
    add_rising_stair(world)
    stairs, floor_change, _ = stairs_policies(world)
    situation = world.situation()
    approach = floor_change.propose(situation)
    assert approach.cell is not None and stairs.climber.attempt.phase == "approach"
    stairs.on_progress(approach, situation)
    assert stairs.climber.attempt is not None  # moving on
    stairs.climber.attempt.steps = age
    situation.stuck = True  # the planner goes round in circles, or the agent spun in place before
    stairs.on_progress(approach, situation)
    assert (stairs.climber.attempt is None) == fails and stairs.climber.failures == int(fails)


def test_a_stair_the_planner_finds_no_way_to_fails_its_attempt():
    world = PictureWorld(WALLED_STAIR, block=0.5)
    add_rising_stair(world)
    stairs, floor_change, _ = stairs_policies(world)
    situation = world.situation()
    approach = floor_change.propose(situation)
    stairs.on_unreachable(approach, situation)
    assert stairs.climber.attempt is None and stairs.climber.failures == 1 and not stairs.climbing


def test_a_climb_longer_than_its_budget_fails():
    world = PictureWorld(WALLED_STAIR.replace("#...#", "#....", 1), block=0.5)
    add_rising_stair(world)
    stairs, floor_change, _ = stairs_policies(world, max_climb_steps=3)
    goal = floor_change.propose(world.situation())
    assert goal is not None and goal.policy == "stairs"
    steps = [stairs.propose(world.situation(step=step)) for step in range(2, 5)]
    assert steps[-1] is None and stairs.climber.failures == 1


# -- progress and diagnosis ---------------------------------------------------------------------------------


def test_the_stuck_monitor_counts_spells_and_restarts_its_window():
    monitor = StuckMonitor(StuckConfig(window=4, distance=0.3))
    for _ in range(3):
        monitor.record((0.0, 0.0, 0.0))
    assert not monitor.check()  # the window is not full yet
    monitor.record((0.1, 0.0, 0.0))
    assert monitor.check() and monitor.spells == 1
    assert not monitor.is_stuck()  # the window restarted
    for x in (0.0, 0.2, 0.4, 0.6):
        monitor.record((x, 0.0, 0.0))
    assert not monitor.check()


@pytest.mark.parametrize(
    "stop_reason, target_seen, stair_failures, climbing, stuck_now, expected",
    [
        ("target", True, 0, False, False, "false_positive_stop"),
        ("explored_all", False, 0, False, False, "target_never_seen"),
        ("explored_all", False, 1, False, False, "stair_failure"),
        ("explored_all", True, 0, False, False, "explored_all"),
        ("", True, 0, True, False, "stair_failure"),
        ("", True, 0, False, True, "stuck"),
        ("", True, 0, False, False, "step_budget"),  # the budget ran out, however many stuck spells it had
        ("", False, 0, False, False, "target_never_seen"),
    ],
)
def test_failure_diagnosis(stop_reason, target_seen, stair_failures, climbing, stuck_now, expected):
    assert diagnose_failure(stop_reason, target_seen, stair_failures, climbing, stuck_now) == expected


# -- the agent's execution of a goal --------------------------------------------------------------------------


class NoWayPlanner:
    """A planner whose distances are right but that finds no way to move toward any goal."""

    def reset(self) -> None: ...

    def distance_field(self, traversable, source, resolution, map_key=None):
        return fmm_distance(traversable, source, resolution)

    def path(self, traversable, source, goal, resolution, map_key=None):
        return np.zeros((0, 2), np.int64)

    def act(self, traversable, grid, pose, goal, collided=False, map_key=None):
        return None


@hookimpl
def sgnav_register_components():
    return [ComponentSpec("planner", "no_way", lambda config, ctx: NoWayPlanner(), NoParameters)]


@dataclass
class NoParameters:
    pass


def test_unreachable_goals_are_given_up_while_the_agent_turns_in_place(tmp_path):
    """Recovery: every frontier the planner cannot reach is given up and the agent turns instead, until
    nothing is left to explore."""
    registry = load_registry([sys.modules[__name__]])
    walls = room(6.0, 4.0)[:3] + [Box((6.0, 0, 0), (6.1, 2.5, 1.5)), Box((6.0, 0, 2.5), (6.1, 2.5, 4.0))]  # a door east
    env = BoxWorldEnv(BoxWorld(walls), Pose((4.5, 0.0, 2.0), 0.0), goal_category="bed")
    config = {"agent": {"name": "sgnav", "build_scene_graph": False}, "detector": {"name": "sim_semantic"},
              "planner": {"name": "no_way"}, "fusion": {"name": "nearest"}, "verifier": {"name": "none"},
              "predictor": {"name": "none"}, "score": {"name": "cooccurrence"}}
    agent = BuildContext(registry, config, tmp_path, env=env).build("agent")
    obs = env.reset()
    agent.reset(env.episode, obs)
    actions = []
    while not obs.done:
        actions.append(agent.act(obs))
        obs = env.step(actions[-1])
    report = agent.episode_report()
    assert actions[-1] == Action.STOP and set(actions[:-1]) == {Action.TURN_LEFT}
    assert report.columns["frontiers_given_up"] >= 1 and report.columns["stop_reason"] == "explored_all"
    assert env.pose.position == env.start.position


def test_given_up_frontiers_are_tried_again_once_nothing_else_is_left():
    world = PictureWorld(TWO_EXITS, block=0.5)
    policy = frontier_policy(retries=1)
    situation = world.situation()
    for frontier in policy.frontiers(situation):
        policy.give_up(0, frontier.cell)  # both exits given up (say, after stuck spells)
    goal = policy.propose(world.situation(step=2))
    assert goal is not None and policy.retried == 1  # retried rather than concluding the floor is explored
    for frontier in policy.frontiers(world.situation(step=3)):
        policy.give_up(0, frontier.cell)
    assert policy.propose(world.situation(step=4)) is None  # the one retry of the floor is spent


def test_an_undecided_chair_is_inspected_from_nearby_but_never_stopped_at():
    world = PictureWorld(CHAIR_ROOM, {"c": "chair"}, block=0.5)
    policy = target_policy(ScriptedVerifier({0: "undecided"}), retry_steps=5)
    goal = policy.propose(world.situation())
    assert goal is not None and goal.reason == "inspect" and goal.cell is not None and goal.action is None
    x, z = world.world.floors.grid.cell_to_world(*goal.cell)
    assert policy.propose(world.situation(position=(float(x), float(z)), step=2)) is None  # there: let it wait
    assert policy.propose(world.situation(step=3)) is None
    assert target_policy(ScriptedVerifier({0: "undecided"}), inspect_undecided=False).propose(world.situation()) is None
