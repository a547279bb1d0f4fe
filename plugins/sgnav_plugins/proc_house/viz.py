"""``sgnav house``: a PNG of a house and one of its episodes.

Top: one top-down panel per floor (rooms coloured by type and labelled, walls cut at 0.9 m above the floor,
objects, stairs, the episode's start, goal objects and their view points, the oracle's path). Bottom: a strip
of first-person frames along the oracle's path: RGB, depth (near = bright) and semantic instances.
"""

from __future__ import annotations

import argparse
import colorsys
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from sgnav.errors import SgnavError
from sgnav.types import GOAL_CATEGORIES, REGION_TYPES

from .env import ProcHouseConfig, ProcHouseEnv, World, floors_of, scene_id_of
from .episodes import sample_episodes
from .oracle import OracleAgent, OracleConfig
from .priors import prior_correlation
from .tables import GENERATOR_TABLES

PIXELS_PER_METRE = 32
WALL_CUT = 0.9  # [m] above the floor
FRAMES_IN_STRIP = 5
ROOM_COLOURS = {
    kind: tuple(int(255 * c) for c in colorsys.hsv_to_rgb(i / len(REGION_TYPES), 0.32, 0.97))
    for i, kind in enumerate(REGION_TYPES)
}
GOAL_COLOUR = (220, 30, 30)
OBJECT_COLOUR = (110, 110, 120)
STAIR_COLOUR = (150, 100, 50)
PATH_COLOUR = (30, 80, 220)


def draw_floor(world: World, floor: int, episode, goals, path) -> Image.Image:
    house, scale = world.house, PIXELS_PER_METRE
    image = Image.new("RGB", (int(house.width * scale) + 40, int(house.depth * scale) + 56), (255, 255, 255))
    draw = ImageDraw.Draw(image)

    def px(x: float, z: float) -> tuple[float, float]:
        return 20 + x * scale, 36 + z * scale

    def rect(lo, hi, **style) -> None:
        draw.rectangle([px(lo[0], lo[1]), px(hi[0], hi[1])], **style)

    draw.text((20, 8), f"floor {floor} (y = {house.floors[floor].base_height:.2f} m)", fill=(0, 0, 0))
    for room in (r for r in house.rooms if r.floor == floor):
        rect(room.rect[:2], room.rect[2:], fill=ROOM_COLOURS[room.type])
    scene = house.scene
    cut = house.floors[floor].base_height + WALL_CUT
    walls = (scene.level == floor) & (scene.instance == 0) & (scene.lo[:, 1] <= cut) & (scene.hi[:, 1] >= cut)
    for b in np.flatnonzero(walls):
        rect(scene.lo[b, [0, 2]], scene.hi[b, [0, 2]], fill=(40, 40, 40))
    for stair in house.stairs:
        if floor in (stair.from_floor, stair.to_floor):
            rect(stair.bbox_min[[0, 2]], stair.bbox_max[[0, 2]], fill=STAIR_COLOUR, outline=(60, 40, 20))
            label = "stairs up" if stair.from_floor == floor else "stairs down"
            draw.text(px(stair.bbox_min[0] + 0.05, (stair.bbox_min[2] + stair.bbox_max[2]) / 2), label, fill=(255, 255, 255))
    goal_ids = {g.object_id for g in goals}
    for obj in (o for o in house.objects if o.floor == floor):
        is_goal = obj.object_id in goal_ids
        rect(obj.bbox_min[[0, 2]], obj.bbox_max[[0, 2]], fill=GOAL_COLOUR if is_goal else OBJECT_COLOUR, outline=(0, 0, 0))
        if obj.category in GOAL_CATEGORIES:
            draw.text(px(obj.bbox_min[0], obj.bbox_max[2]), obj.category, fill=(120, 0, 0) if is_goal else (0, 0, 0))
    for room in (r for r in house.rooms if r.floor == floor):
        x, z = room.center
        draw.text(px(x - 0.06 * len(room.type), z - 0.15), room.type, fill=(0, 0, 0))
    for goal in (g for g in goals if g.floor == floor):
        for x, _, z in goal.view_points[::3]:
            cx, cz = px(x, z)
            draw.point((cx, cz), fill=GOAL_COLOUR)
    on_floor = [px(p[0], p[2]) for p, level in path if level == floor]
    if len(on_floor) > 1:
        draw.line(on_floor, fill=PATH_COLOUR, width=2)
    if episode.info.get("start_floor", 0) == floor:
        sx, sz = px(episode.start_position[0], episode.start_position[2])
        yaw = episode.start_yaw
        draw.ellipse([sx - 6, sz - 6, sx + 6, sz + 6], fill=(20, 170, 40), outline=(0, 0, 0))
        draw.line([(sx, sz), (sx - 14 * np.sin(yaw), sz - 14 * np.cos(yaw))], fill=(0, 0, 0), width=2)
        draw.text((sx + 8, sz - 6), "start", fill=(0, 100, 0))
    return image


def frame_strip(frames: list) -> Image.Image:
    """Rows: RGB, depth (bright = near, black = no reading), semantic instances (one colour per id)."""
    rows = []
    for obs in frames:
        depth = obs.depth
        grey = np.where(depth > 0, 255 * (1 - (depth - obs.min_depth) / (obs.max_depth - obs.min_depth)), 0)
        depth_rgb = np.repeat(grey[..., None], 3, axis=2).astype(np.uint8)
        ids = obs.semantic if obs.semantic is not None else np.zeros(depth.shape, dtype=np.int32)
        palette = np.random.default_rng(0).integers(40, 255, size=(int(ids.max()) + 1, 3)).astype(np.uint8)
        palette[0] = 0
        rows.append(np.concatenate([obs.rgb, depth_rgb, palette[ids]], axis=0))
    return Image.fromarray(np.concatenate(rows, axis=1))


def house_world(house_seed: int, config: ProcHouseConfig, floors: int | None = None) -> World:
    return World(scene_id_of(house_seed, floors or floors_of(config, house_seed), config.table_noise), config)


def house_figure(world: World, episode_index: int, config: ProcHouseConfig) -> Image.Image:
    house_seed, scene_id = world.house.seed, world.scene_id
    episodes = sample_episodes(
        world.house, world.navmesh, world.fields, np.random.default_rng([house_seed, 11]), episode_index + 1,
        scene_id, f"house{house_seed}", config.min_geodesic, config.max_geodesic, config.cross_floor_share,
    )
    if len(episodes) <= episode_index:
        raise SgnavError(f"house {house_seed} has only {len(episodes)} valid episodes; choose --episode below that")
    episode = episodes[episode_index]
    env = ProcHouseEnv(config, episodes=[episode], houses={scene_id: world.house})
    obs = env.reset(episode.episode_id)
    agent = OracleAgent(OracleConfig(), env)
    agent.reset(env.episodes()[0], obs)
    observations, path = [obs], [(obs.pose.position, env.level)]
    while not obs.done:
        obs = env.step(agent.act(obs))
        observations.append(obs)
        path.append((obs.pose.position, env.level))
    goals = world.goals.get(episode.object_category, [])
    panels = [draw_floor(world, k, episode, goals, path) for k in range(world.house.num_floors)]
    picks = np.linspace(0, len(observations) - 1, FRAMES_IN_STRIP).round().astype(int)
    strip = frame_strip([observations[i] for i in picks])
    metrics = env.episode_metrics()
    caption = (
        f"house {house_seed} ({world.house.num_floors} floors, {world.house.width:.1f} x {world.house.depth:.1f} m), "
        f"episode {episode_index}: find {episode.object_category}; oracle: success={metrics.success} "
        f"SPL={metrics.spl:.2f} steps={metrics.steps} geodesic={metrics.geodesic_start:.2f} m"
    )
    width = max(sum(p.width for p in panels), strip.width)
    figure = Image.new("RGB", (width, max(p.height for p in panels) + strip.height + 30), (255, 255, 255))
    x = 0
    for panel in panels:
        figure.paste(panel, (x, 0))
        x += panel.width
    ImageDraw.Draw(figure).text((10, max(p.height for p in panels) + 8), caption, fill=(0, 0, 0))
    figure.paste(strip, (0, max(p.height for p in panels) + 30))
    return figure


def run_house_command(args: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="sgnav house", description="Draw a proc_house house and an episode.")
    parser.add_argument("--seed", type=int, default=0, help="house seed")
    parser.add_argument("--episode", type=int, default=0, help="episode index within the house")
    parser.add_argument("--floors", type=int, default=None, help="number of floors (default: as the env draws it)")
    parser.add_argument("--width", type=int, default=320, help="first-person frame width [px]")
    parser.add_argument("--height", type=int, default=240, help="first-person frame height [px]")
    parser.add_argument("--table-noise", type=float, default=ProcHouseConfig.table_noise,
                        help="per-house perturbation of the generator's tables (env.table_noise; 0: none)")
    parser.add_argument("--out", default="runs/house.png", help="output PNG path")
    options = parser.parse_args(args)
    try:
        config = ProcHouseConfig(width=options.width, height=options.height,
                                 max_floors=max(3, options.floors or 1), table_noise=options.table_noise)
    except ValueError as exc:
        raise SgnavError(str(exc)) from None
    if options.floors is not None and not 1 <= options.floors <= config.max_floors:
        raise SgnavError(f"--floors={options.floors}: must be 1 to {config.max_floors}")
    world = house_world(options.seed, config, options.floors)
    figure = house_figure(world, options.episode, config)
    out = Path(options.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.save(out)
    print(f"wrote {out}")
    print(f"prior correlation (this house's room contents vs the agent's commonsense, Pearson r over "
          f"{sum(len(rows) for rows in GENERATOR_TABLES.room_contents.values())} room-object pairs): "
          f"{prior_correlation(world.house.tables):.3f} (the generator's unperturbed tables: "
          f"{prior_correlation(GENERATOR_TABLES):.3f}; env.table_noise={config.table_noise})")
    return 0
