"""Pictures of one episode: a PNG with a panel per floor the agent mapped, and the frames of a video.

The picture, one panel per floor (the agent's floor indices), drawn over the agent's own maps at the end:
the explored map (unexplored dark, free light, obstacles grey) and the scene graph (observed regions black with
their captions, objects green, the regions imagined at the end blue: the BEV of :mod:`sgnav.scene_graph.bev`);
imagined regions retired once their area was observed (hollow blue rings, with their caption); the trajectory
(orange, start ``S``, end ``E``); the goal objects (red squares) and their view points (red dots); the frontiers
the agent chose (magenta, numbered in the order it chose them). Under the panels: the title lines, and one line
per chosen frontier with the step it was chosen and its gains (S_s exploitation, S_g exploration).

A video frame per recorded step: the first-person RGB frame beside the map of the floor the agent is on as it
was explored by that step (:attr:`sgnav.interfaces.MappedFloor.explored_step`), the trajectory so far, the
agent's heading, the objects detected by then, the frontier being pursued and the goal.

Everything drawn comes in as plain values: the agent's :class:`sgnav.interfaces.EpisodeReport`, the
:class:`Trace` a measure records step by step, and the goal objects from the env's ground truth (an artifact may
show the goal; the agent never reads it).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from sgnav.interfaces import EpisodeReport, MappedFloor
from sgnav.scene_graph.bev import PREDICTED_REGION, BevFrame, render_bev, render_map

TRAJECTORY = (255, 140, 0)
GOAL = (220, 30, 30)
FRONTIER = (190, 0, 190)
OBJECT_SEEN = (0, 160, 60)
TEXT = (0, 0, 0)
BACKGROUND = (255, 255, 255)

FLOOR_TOLERANCE = 1.0
"""[m] a point belongs to the mapped floor whose base height is nearest, if within this."""
WINDOW_MARGIN = 20
"""[cells] around what a panel shows (explored cells, trajectory, goals)."""
SAME_FRONTIER = 0.5
"""[m] a chosen waypoint this close to the previous choice on its floor is the same frontier pursued."""
HEADER = 18
"""[pixels] of a panel's title strip."""
LINE = 14
"""[pixels] per legend line."""
MIN_WIDTH = 640
"""[pixels] of a picture, so that its legend has room."""


@dataclass(frozen=True, eq=False)  # identity equality: it holds an array
class TraceStep:
    """What a measure saw after one step: the agent's pose, the action that led there and the RGB frame."""

    step: int
    position: tuple[float, float, float]  # world [m]
    yaw: float  # [rad]
    action: str
    rgb: np.ndarray | None = None  # (H, W, 3) uint8


@dataclass
class Trace:
    """The episode as recorded step by step; ``start`` is the feet position before the first step, when known."""

    start: tuple[float, float, float] | None = None
    steps: list[TraceStep] = field(default_factory=list)

    def positions(self) -> list[tuple[float, float, float]]:
        return ([self.start] if self.start is not None else []) + [s.position for s in self.steps]


@dataclass(frozen=True, eq=False)  # identity equality: it holds arrays
class GoalObject:
    """A goal object as the picture marks it: its centre and the view points a STOP must be near [m]."""

    center: np.ndarray  # (3,)
    view_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (K, 3) feet positions

    @property
    def floor_height(self) -> float:
        """[m] the feet height it is reached from (its view points'), else its centre's height."""
        return float(np.median(self.view_points[:, 1])) if len(self.view_points) else float(self.center[1])


@dataclass(frozen=True)
class ChosenFrontier:
    """A frontier the agent chose and went for: its number in order, the step, floor, waypoint cell and gains."""

    number: int
    step: int
    floor: int
    cell: tuple[int, int]
    exploitation_gain: float | None
    exploration_gain: float | None


# -- what is drawn where -----------------------------------------------------------------------------------


def floor_of(height: float, floors: Sequence[MappedFloor]) -> int | None:
    """The index of the mapped floor whose base height is nearest ``height`` [m], None when none is within
    :data:`FLOOR_TOLERANCE`."""
    if not floors:
        return None
    nearest = min(floors, key=lambda f: abs(f.base_height - height))
    return nearest.index if abs(nearest.base_height - height) <= FLOOR_TOLERANCE else None


def chosen_frontiers(decisions: Sequence[dict[str, Any]], resolution: float) -> list[ChosenFrontier]:
    """The frontiers the agent went for, in order: a decision's choice starts a new one unless its waypoint lies
    within :data:`SAME_FRONTIER` of the previous choice on that floor (the waypoint drifts as the map grows)."""
    same_cells = SAME_FRONTIER / resolution
    chosen: list[ChosenFrontier] = []
    last: dict[int, tuple[int, int]] = {}
    for decision in decisions:
        if decision.get("chosen") is None:
            continue
        candidate = decision["candidates"][decision["chosen"]]
        floor, cell = int(decision["floor"]), (int(candidate["cell"][0]), int(candidate["cell"][1]))
        previous = last.get(floor)
        last[floor] = cell
        if previous is not None and np.hypot(cell[0] - previous[0], cell[1] - previous[1]) <= same_cells:
            continue
        chosen.append(ChosenFrontier(len(chosen) + 1, int(decision["step"]), floor, cell,
                                     candidate.get("exploitation_gain"), candidate.get("exploration_gain")))
    return chosen


def pursued_at(decisions: Sequence[dict[str, Any]], step: int) -> tuple[int, tuple[int, int]] | None:
    """(floor, waypoint cell) of the latest choice made at or before ``step`` (decisions are in step order)."""
    pursued = None
    for decision in decisions:
        if decision["step"] > step:
            break
        if decision.get("chosen") is not None:
            cell = decision["candidates"][decision["chosen"]]["cell"]
            pursued = (int(decision["floor"]), (int(cell[0]), int(cell[1])))
    return pursued


def panel_window(floor: MappedFloor, points: Sequence[Sequence[float]]) -> tuple[int, int, int, int]:
    """``(row0, col0, row1, col1)`` [cells] around the floor's explored cells and the world ``points`` (x, y, z)
    [m] drawn on it, plus :data:`WINDOW_MARGIN`, within the grid."""
    rows, cols = np.nonzero(floor.explored)
    if len(points):
        xyz = np.asarray(points, dtype=float)
        point_rows, point_cols = floor.grid.world_to_cell(xyz[:, 0], xyz[:, 2])
        rows, cols = np.concatenate([rows, point_rows]), np.concatenate([cols, point_cols])
    if len(rows) == 0:
        return 0, 0, *floor.grid.shape
    shape = floor.grid.shape
    return (
        int(np.clip(rows.min() - WINDOW_MARGIN, 0, shape[0] - 1)),
        int(np.clip(cols.min() - WINDOW_MARGIN, 0, shape[1] - 1)),
        int(np.clip(rows.max() + WINDOW_MARGIN + 1, 1, shape[0])),
        int(np.clip(cols.max() + WINDOW_MARGIN + 1, 1, shape[1])),
    )


@dataclass
class _FloorLayers:
    """What each floor's panel shows, sorted by floor from the episode's values."""

    points: dict[int, list[tuple[float, float, float]]]  # trajectory
    goals: dict[int, list[GoalObject]]
    frontiers: dict[int, list[ChosenFrontier]]
    retired: dict[int, list[dict[str, Any]]]
    ends: tuple[int | None, int | None] = (None, None)  # the floors of the episode's first and last positions

    @classmethod
    def of(cls, report: EpisodeReport, trace: Trace, goals: Sequence[GoalObject]) -> _FloorLayers:
        floors = report.floors
        layers = cls({f.index: [] for f in floors}, {f.index: [] for f in floors}, {f.index: [] for f in floors},
                     {f.index: [] for f in floors})
        positions = trace.positions()
        for position in positions:
            index = floor_of(position[1], floors)
            if index is not None:
                layers.points[index].append(position)
        if positions:
            layers.ends = floor_of(positions[0][1], floors), floor_of(positions[-1][1], floors)
        for goal in goals:
            index = floor_of(goal.floor_height, floors)
            if index is not None:
                layers.goals[index].append(goal)
        resolution = floors[0].grid.resolution if floors else 1.0
        for frontier in chosen_frontiers(report.decisions, resolution):
            layers.frontiers.setdefault(frontier.floor, []).append(frontier)
        for retired in report.retired_predictions:
            layers.retired.setdefault(int(retired["floor"]), []).append(retired)
        return layers

    def window(self, floor: MappedFloor) -> tuple[int, int, int, int]:
        goal_points = [tuple(float(v) for v in g.center) for g in self.goals[floor.index]]
        return panel_window(floor, [*self.points[floor.index], *goal_points])


# -- the picture -------------------------------------------------------------------------------------------


def draw_episode(
    report: EpisodeReport,
    trace: Trace,
    goals: Sequence[GoalObject] = (),
    title: Sequence[str] = (),
    scale: int = 2,
) -> Image.Image:
    """The episode's picture (see the module docstring); ``title``: lines written under the panels.

    Raises:
        ValueError: the report has no maps (an agent without maps cannot be pictured).
    """
    if not report.floors:
        raise ValueError("the agent reported no maps (EpisodeReport.floors): nothing to draw the episode on")
    layers = _FloorLayers.of(report, trace, goals)
    font = ImageFont.load_default(size=12)
    panels = [_floor_panel(report, floor, layers, scale, font) for floor in report.floors]
    width = max(sum(p.width for p in panels) + 10 * (len(panels) - 1), MIN_WIDTH)
    unmapped = len(goals) - sum(len(v) for v in layers.goals.values())
    notes = [f"{unmapped} goal object(s) on floors the agent never mapped"] if unmapped else []
    legend = wrapped([*title, *notes], font, width - 12) + _frontier_lines(layers, font, width - 12)
    height = max(p.height for p in panels) + 8 + LINE * len(legend) + 8
    picture = Image.new("RGB", (width, height), BACKGROUND)
    left = 0
    for panel in panels:
        picture.paste(panel, (left, 0))
        left += panel.width + 10
    draw = ImageDraw.Draw(picture)
    top = max(p.height for p in panels) + 8
    for number, line in enumerate(legend):
        draw.text((6, top + LINE * number), line, fill=TEXT, font=font)
    return picture


def _floor_panel(report: EpisodeReport, floor: MappedFloor, layers: _FloorLayers, scale: int, font: Any) -> Image.Image:
    window = layers.window(floor)
    graph = report.scene_graph
    if graph is not None and floor.index in graph.grids:
        image = render_bev(graph, floor.index, floor.explored, floor.occupancy, scale=scale, window=window)
    else:
        image = render_map(floor.explored, floor.occupancy, window, scale)
    frame = BevFrame(floor.grid, window, scale)
    draw = ImageDraw.Draw(image)
    for retired in layers.retired.get(floor.index, []):
        x, y = frame.to_pixel(retired["center"][0], retired["center"][2])
        r = 3 * scale
        draw.ellipse((x - r, y - r, x + r, y + r), outline=PREDICTED_REGION, width=max(1, scale // 2))
        draw.text((x + r + 1, y - r), next(iter(retired["caption"]), "?"), fill=PREDICTED_REGION, font=font)
    for goal in layers.goals[floor.index]:
        for vx, _, vz in goal.view_points:
            x, y = frame.to_pixel(vx, vz)
            draw.point((x, y), fill=GOAL)
        x, y = frame.to_pixel(goal.center[0], goal.center[2])
        half = 2.5 * scale
        draw.rectangle((x - half, y - half, x + half, y + half), fill=GOAL)
    points = [frame.to_pixel(p[0], p[2]) for p in layers.points[floor.index]]
    if len(points) > 1:
        draw.line(points, fill=TRAJECTORY, width=max(1, scale))
    if points and layers.ends[0] == floor.index:
        _label(draw, points[0], "S", font)
    if points and layers.ends[1] == floor.index:
        _label(draw, points[-1], "E", font)
    for frontier in layers.frontiers.get(floor.index, []):
        x, y = (frontier.cell[1] - window[1] + 0.5) * scale, (frontier.cell[0] - window[0] + 0.5) * scale
        r = 2 * scale
        draw.ellipse((x - r, y - r, x + r, y + r), outline=FRONTIER, width=max(1, scale // 2))
        draw.text((x + r + 1, y - r - 2), str(frontier.number), fill=FRONTIER, font=font)
    panel = Image.new("RGB", (image.width, image.height + HEADER), BACKGROUND)
    panel.paste(image, (0, HEADER))
    ImageDraw.Draw(panel).text((4, 3), f"floor {floor.index} (y = {floor.base_height:.2f} m)", fill=TEXT, font=font)
    return panel


def _label(draw: ImageDraw.ImageDraw, at: tuple[float, float], text: str, font: Any) -> None:
    x, y = at
    draw.ellipse((x - 6, y - 6, x + 6, y + 6), fill=BACKGROUND, outline=TRAJECTORY, width=2)
    draw.text((x - 3, y - 7), text, fill=TEXT, font=font)


def _gain(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def packed(entries: Sequence[str], font: Any, width: float, separator: str = "   ") -> list[str]:
    """``entries`` joined into as few lines as fit in ``width`` [pixels] (an entry is never split)."""
    lines: list[str] = []
    for entry in entries:
        joined = f"{lines[-1]}{separator}{entry}" if lines else entry
        if lines and font.getlength(joined) <= width:
            lines[-1] = joined
        else:
            lines.append(entry)
    return lines


def wrapped(lines: Sequence[str], font: Any, width: float) -> list[str]:
    """Each line broken at spaces to fit ``width`` [pixels]."""
    return [part for line in lines for part in packed(line.split(" "), font, width, separator=" ")]


def _frontier_lines(layers: _FloorLayers, font: Any, width: float) -> list[str]:
    frontiers = sorted((f for index in layers.frontiers for f in layers.frontiers[index]), key=lambda f: f.number)
    if not frontiers:
        return ["no frontier chosen"]
    entries = [f"{f.number}: step {f.step}, floor {f.floor}, S_s {_gain(f.exploitation_gain)}, "
               f"S_g {_gain(f.exploration_gain)}" for f in frontiers]
    header = "frontiers chosen (number: step it was chosen, floor, exploitation gain S_s, exploration gain S_g):"
    return wrapped([header], font, width) + packed(entries, font, width)


# -- the video ---------------------------------------------------------------------------------------------


@dataclass
class _VideoFloor:
    """One floor's map panel of the video, prepared once: its window of the maps, the zoom that fits the panel,
    and the pixels of what is drawn on it."""

    floor: MappedFloor
    window: tuple[int, int, int, int]
    size: tuple[int, int]  # (width, height) [pixels]
    objects: list[tuple[int, float, float]] = field(default_factory=list)  # (first step seen, x, y)
    goals: list[tuple[float, float]] = field(default_factory=list)

    @classmethod
    def of(cls, floor: MappedFloor, layers: _FloorLayers, height: int, objects: Sequence[Any]) -> _VideoFloor:
        window = layers.window(floor)
        rows, cols = window[2] - window[0], window[3] - window[1]
        zoom = min(height / rows, 2 * height / cols)  # at most twice as wide as high
        video = cls(floor, window, (max(1, round(cols * zoom)), max(1, round(rows * zoom))))
        video.objects = [(min(o.frames), *video.pixel(o.center[0], o.center[2])) for o in objects
                         if o.floor == floor.index and o.frames]
        video.goals = [video.pixel(g.center[0], g.center[2]) for g in layers.goals[floor.index]]
        return video

    def pixel(self, x: float, z: float) -> tuple[float, float]:
        """World (x, z) [m] -> panel pixel."""
        px, py = BevFrame(self.floor.grid, self.window, 1).to_pixel(x, z)
        zoom = self.size[1] / (self.window[2] - self.window[0])
        return px * zoom, py * zoom

    def map_at(self, step: int) -> Image.Image:
        """The map as explored by ``step``."""
        row0, col0, row1, col1 = self.window
        stamps = self.floor.explored_step[row0:row1, col0:col1]
        explored = (stamps >= 0) & (stamps <= step)
        occupancy = self.floor.occupancy[row0:row1, col0:col1] & explored
        image = render_map(explored, occupancy, (0, 0, *explored.shape), 1)
        return image.resize(self.size, Image.Resampling.NEAREST)


def video_frames(
    report: EpisodeReport, trace: Trace, goals: Sequence[GoalObject] = (), height: int = 240, stride: int = 1
) -> Iterator[np.ndarray]:
    """One (height, width, 3) uint8 frame per ``stride`` recorded steps with an RGB frame (see the module
    docstring); every frame has the same size. Empty when the report has no maps or the trace no frames."""
    steps = [s for s in trace.steps[::stride] if s.rgb is not None]
    if not report.floors or not steps:
        return
    layers = _FloorLayers.of(report, trace, goals)
    objects = list(report.scene_graph.objects.values()) if report.scene_graph is not None else []
    panels = {f.index: _VideoFloor.of(f, layers, height, objects) for f in report.floors}
    pixels = []  # (floor, panel pixel) of every recorded position, in order
    for position in trace.positions():
        floor = floor_of(position[1], report.floors)
        pixels.append((floor, panels[floor].pixel(position[0], position[2]) if floor is not None else (0.0, 0.0)))
    offset = len(pixels) - len(trace.steps)  # the start, when known, comes first
    pursuits = _pursuits(report.decisions, [s.step for s in steps])
    first = steps[0].rgb
    assert first is not None
    camera_width = round(first.shape[1] * height / first.shape[0])
    width = camera_width + max(v.size[0] for v in panels.values())
    font = ImageFont.load_default(size=12)
    index_of = {id(s): i for i, s in enumerate(trace.steps)}
    for step, pursued in zip(steps, pursuits):
        canvas = Image.new("RGB", (width, height), BACKGROUND)
        assert step.rgb is not None
        canvas.paste(Image.fromarray(step.rgb).resize((camera_width, height), Image.Resampling.BILINEAR), (0, 0))
        draw = ImageDraw.Draw(canvas)
        caption = f"step {step.step}: {step.action}"
        draw.rectangle((0, 0, font.getlength(caption) + 8, LINE + 4), fill=TEXT)
        draw.text((4, 2), caption, fill=BACKGROUND, font=font)
        floor = floor_of(step.position[1], report.floors)
        if floor is not None:
            path = [p for f, p in pixels[: offset + index_of[id(step)] + 1] if f == floor]
            pursued_here = pursued[1] if pursued is not None and pursued[0] == floor else None
            canvas.paste(_video_map(panels[floor], step, path, pursued_here), (camera_width, 0))
        yield np.asarray(canvas)


def _pursuits(decisions: Sequence[dict[str, Any]], steps: Sequence[int]) -> list[tuple[int, tuple[int, int]] | None]:
    """:func:`pursued_at` for each of the ascending ``steps``, in one pass over the decisions."""
    pursued, result, next_decision = None, [], 0
    for step in steps:
        while next_decision < len(decisions) and decisions[next_decision]["step"] <= step:
            decision = decisions[next_decision]
            if decision.get("chosen") is not None:
                cell = decision["candidates"][decision["chosen"]]["cell"]
                pursued = (int(decision["floor"]), (int(cell[0]), int(cell[1])))
            next_decision += 1
        result.append(pursued)
    return result


def _video_map(
    panel: _VideoFloor, step: TraceStep, path: Sequence[tuple[float, float]], pursued: tuple[int, int] | None
) -> Image.Image:
    image = panel.map_at(step.step)
    draw = ImageDraw.Draw(image)
    for seen, x, y in panel.objects:
        if seen <= step.step:
            draw.ellipse((x - 2, y - 2, x + 2, y + 2), fill=OBJECT_SEEN)
    for x, y in panel.goals:
        draw.rectangle((x - 4, y - 4, x + 4, y + 4), fill=GOAL)
    if pursued is not None:
        world_x, world_z = panel.floor.grid.cell_to_world(*pursued)
        x, y = panel.pixel(float(world_x), float(world_z))
        draw.ellipse((x - 5, y - 5, x + 5, y + 5), outline=FRONTIER, width=2)
    if len(path) > 1:
        draw.line(list(path), fill=TRAJECTORY, width=2)
    x, y = panel.pixel(step.position[0], step.position[2])
    # yaw 0 faces -z (habitat): the heading points up the map at yaw 0
    draw.line((x, y, x - 9 * np.sin(step.yaw), y - 9 * np.cos(step.yaw)), fill=TEXT, width=2)
    draw.ellipse((x - 4, y - 4, x + 4, y + 4), fill=TRAJECTORY, outline=TEXT)
    return image


def write_video(path: Any, frames: Iterable[np.ndarray], fps: float) -> int:
    """Write ``frames`` as a looping animated GIF; returns the number of frames written (none: no file).

    Each frame gets its own 256-colour palette from Pillow's fast octree quantizer: the median cut that GIF
    writers use by default (imageio's included) took 17 ms a frame here, the octree 2.6 ms, and its files are
    half the size (``benchmarks/bench_pictures.py``)."""
    quantized = [Image.fromarray(frame).quantize(256, method=Image.Quantize.FASTOCTREE) for frame in frames]
    if quantized:
        quantized[0].save(path, format="GIF", save_all=True, append_images=quantized[1:],
                          duration=round(1000.0 / fps), loop=0)
    return len(quantized)
