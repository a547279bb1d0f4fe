"""The navigation mesh: open where the agent's disc fits and the move lattice can follow, closed where it cannot.

A hand-built test house: a 4 x 4 m room cut by a wall across ``z = 2`` with one gap; a chair behind the wall,
so the gap is the only way to the goal.
"""

import math

import numpy as np
import pytest

from sgnav.types import Action
from sgnav_plugins.proc_house.env import ProcHouseConfig, ProcHouseEnv, World
from sgnav_plugins.proc_house.episodes import ObjectNavEpisode
from sgnav_plugins.proc_house.geometry import SceneBuilder
from sgnav_plugins.proc_house.house import Floor, House, ObjectInstance, Room
from sgnav_plugins.proc_house.oracle import OracleAgent, OracleConfig

CONFIG = ProcHouseConfig(width=64, height=48)
WALL_Z = (1.96, 2.06)  # [m] the dividing wall's faces: the cell centre at z = 1.775 clears it by 0.185 m
GAP_START = 1.8  # [m] x where the gap begins
START = (2.0, 0.0, 0.6)  # [m] feet position in front of the wall
SCENE = "test/gap_house"


def gap_house(gap: float) -> House:
    """The test house with a gap of ``gap`` [m] in the dividing wall (see the module docstring)."""
    builder = SceneBuilder()
    grey, red = builder.material((150, 150, 150)), builder.material((160, 40, 40))
    builder.add_box((0.0, -0.1, 0.0), (4.0, 0.0, 4.0), grey, support=True)
    builder.add_box((0.0, 0.0, WALL_Z[0]), (GAP_START, 2.5, WALL_Z[1]), grey)
    builder.add_box((GAP_START + gap, 0.0, WALL_Z[0]), (4.0, 2.5, WALL_Z[1]), grey)
    chair_lo, chair_hi = np.array([1.8, 0.0, 3.2]), np.array([2.3, 0.9, 3.7])
    builder.add_box(tuple(chair_lo), tuple(chair_hi), red, instance=1)
    chair = ObjectInstance(1, "chair", chair_lo, chair_hi, room_id=0, floor=0)
    room = Room(0, "living room", 0, (0.0, 0.0, 4.0, 4.0), 0.0)
    return House(0, 4.0, 4.0, [Floor(0, 0.0, 2.5)], [room], [chair], [], builder.build())


def gap_cells_open(world: World) -> bool:
    """Whether any cell whose centre lies inside the wall's thickness is navigable (only those in the gap can be)."""
    grid = world.navmesh.grid
    _, z = grid.cell_to_world(np.arange(grid.shape[0]), 0)
    rows = np.flatnonzero((z > WALL_Z[0]) & (z < WALL_Z[1]))
    return bool(world.navmesh.navigable[0, rows].any())


def start_geodesic(world: World) -> float:
    """Geodesic distance [m] from :data:`START` to the nearest chair view point."""
    return world.geodesic_distance(START, world.goals["chair"][0].view_points[0]) if world.goals else math.inf


@pytest.mark.parametrize("gap", [0.62, 0.55])
def test_a_gap_the_disc_and_the_move_lattice_fit_is_navigable_and_the_oracle_walks_it(gap):
    """0.62 m: 0.26 m to spare beyond the 0.36 m disc (a gap the former 0.2 m opening closed); 0.55 m: close to
    the narrowest gap kept, 2 radius + 3 cells."""
    world = World(SCENE, CONFIG, gap_house(gap))
    assert gap_cells_open(world)
    straight = math.dist(START, (2.0, 0.0, 3.2 - 1.0))
    assert straight <= start_geodesic(world) <= straight + 0.3
    episode = ObjectNavEpisode("gap", SCENE, START, 0.3, "chair", start_geodesic(world), straight)
    env = ProcHouseEnv(CONFIG, episodes=[episode], houses={SCENE: world.house})
    obs = env.reset("gap")
    agent = OracleAgent(OracleConfig(), env)
    agent.reset(env.episodes()[0], obs)
    while not obs.done:
        obs = env.step(agent.act(obs))
    metrics = env.episode_metrics()
    assert metrics.success and metrics.collisions == 0 and agent.failed_plans == 0
    assert env.position[2] > WALL_Z[1]


@pytest.mark.parametrize("gap", [0.34, 0.42])
def test_a_gap_narrower_than_the_disc_or_the_lattice_is_blocked(gap):
    """0.34 m: the 0.36 m disc does not fit; 0.42 m: it fits with 6 cm to spare, less than the move lattice's
    sideways drift (0.25 m x sin 15 deg = 6.5 cm), so no start heading is sure to get through."""
    world = World(SCENE, CONFIG, gap_house(gap))
    assert not gap_cells_open(world)
    assert start_geodesic(world) == math.inf


def test_the_move_rule_checks_the_exact_disc_next_to_an_obstacle():
    """A navigable cell whose centre clears the wall by 0.185 m (less than radius + half a cell diagonal): a move
    within that cell ending 0.182 m from the wall is allowed, one ending 0.175 m from it is blocked."""
    world = World(SCENE, CONFIG, gap_house(0.62))
    navmesh, grid = world.navmesh, world.navmesh.grid
    x, _ = grid.cell_to_world(0, np.arange(grid.shape[1]))
    _, z = grid.cell_to_world(np.arange(grid.shape[0]), 0)
    col = int(np.argmin(np.abs(x - 1.0)))
    row = int(np.argmin(np.abs(z - 1.775)))
    assert navmesh.navigable[0, row, col]
    start = (float(x[col]), 0.0, float(z[row]))
    toward_wall = math.pi  # yaw pi faces +z
    clearance = WALL_Z[0] - start[2]
    assert clearance == pytest.approx(0.185)
    assert navmesh.try_move(start, 0, toward_wall, clearance - 0.182) is not None
    assert navmesh.try_move(start, 0, toward_wall, clearance - 0.175) is None


def test_blocked_moves_are_collisions_in_the_env():
    world = World(SCENE, CONFIG, gap_house(0.34))
    episode = ObjectNavEpisode("wall", SCENE, (1.0, 0.0, 1.5), math.pi, "chair", math.inf, math.inf)
    env = ProcHouseEnv(CONFIG, episodes=[episode], houses={SCENE: world.house})
    env.reset("wall")
    for _ in range(4):
        obs = env.step(Action.MOVE_FORWARD)
    assert obs.collided and WALL_Z[0] - env.position[2] >= CONFIG.agent_radius
