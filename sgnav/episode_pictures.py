"""Pictures of one episode: a PNG with a panel per floor the agent mapped, and the frames of a video.

The picture, one panel per floor the agent mapped, titled with the env's floor numbers (those of the result row's
``start_floor`` and ``final_floor``, :func:`floor_numbers`), drawn over the agent's own maps at the end: the
explored map (unknown space dark, free light, obstacles grey) and the scene graph (observed regions teal with
their captions, objects green, the regions imagined at the end blue); imagined regions retired once their area
was observed (hollow blue rings, with their caption); the stairs (amber flights with their treads, from the env's
ground truth); the trajectory (orange, start ``S``, end ``E``); the goal objects (red squares) and their view
points (red dots); the frontiers the agent chose (magenta, numbered in the order it chose them). Labels are
placed greedily (:class:`LabelPlacer`): one whose box would overlap a label already drawn moves beside its
point, else is left out, the frontier numbers first and the object names last. Under the panels: the legend
(a swatch per colour), the title lines, and the chosen frontiers with the step each was chosen and its gains
(S_s exploitation, S_g exploration), cut to :data:`FRONTIER_LINES` lines (``... and K more``; the agent's
``decisions.json`` has them all). :func:`picture_layout` tells what was drawn where.

A video frame per recorded step: the first-person RGB frame beside the map of the floor the agent is on as it
was explored by that step (:attr:`sgnav.interfaces.MappedFloor.explored_step`), the trajectory so far, the
agent's heading, the objects detected by then, the frontier being pursued and the goal.

Everything drawn comes in as plain values: the agent's :class:`sgnav.interfaces.EpisodeReport`, the
:class:`Trace` a measure records step by step, and the goal objects, the stairs and the floor numbers from the
env's ground truth (an artifact may show them; the agent never reads them).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from sgnav.interfaces import EpisodeReport, MappedFloor
from sgnav.scene_graph.bev import FREE, OBSTACLE, PREDICTED_REGION, UNEXPLORED, BevFrame, render_map

TRAJECTORY = (255, 140, 0)
GOAL = (220, 30, 30)
FRONTIER = (190, 0, 190)
OBJECT_SEEN = (0, 160, 60)
REGION = (0, 150, 160)
"""observed regions' outlines, links and captions: teal, not the black of :mod:`sgnav.scene_graph.bev`, which
the dark unknown space would swallow."""
STAIRS = (245, 190, 0)
TEXT = (0, 0, 0)
BACKGROUND = (255, 255, 255)
LEGEND: tuple[tuple[str, tuple[int, int, int]], ...] = (
    ("unknown", UNEXPLORED),
    ("free", FREE),
    ("obstacle", OBSTACLE),
    ("region outline", REGION),
    ("stairs", STAIRS),
    ("trajectory (S start, E end)", TRAJECTORY),
    ("goal objects, view points", GOAL),
    ("chosen frontiers (numbered)", FRONTIER),
    ("objects", OBJECT_SEEN),
    ("imagined regions (rings: retired once observed)", PREDICTED_REGION),
)
"""The legend under the panels: (entry, colour), in order."""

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
SWATCH = (14, 10)
"""[pixels] (width, height) of a legend entry's colour swatch."""
FRONTIER_LINES = 6
"""Lines at most of the chosen frontiers' list (its header apart); past them one ``... and K more``."""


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



@dataclass(frozen=True, eq=False)  # identity equality: it holds arrays
class StairMarker:
    """A flight of stairs as the picture marks it: its ends (feet positions [m]: ``bottom`` on the lower floor,
    ``top`` on the upper), its width [m] and the floors it joins in the env's numbering (None: unknown)."""

    bottom: np.ndarray  # (3,)
    top: np.ndarray  # (3,)
    width: float = 1.0
    from_floor: int | None = None
    to_floor: int | None = None


# -- what is drawn where -----------------------------------------------------------------------------------


def floor_of(height: float, floors: Sequence[MappedFloor]) -> int | None:
    """The index of the mapped floor whose base height is nearest ``height`` [m], None when none is within
    :data:`FLOOR_TOLERANCE`."""
    if not floors:
        return None
    nearest = min(floors, key=lambda f: abs(f.base_height - height))
    return nearest.index if abs(nearest.base_height - height) <= FLOOR_TOLERANCE else None


def floor_numbers(
    floors: Sequence[MappedFloor], levels: Sequence[tuple[int, float]] = (), start_floor: int | None = None
) -> dict[int, int]:
    """The env's number of each mapped floor (agent index -> number), as the result row's ``start_floor`` and
    ``final_floor`` count them.

    The agent numbers its floors 0 = the one it started on, then in the order it entered them; the env numbers
    them from the ground floor up. A mapped floor takes the number of the env's level (``levels``: (number, base
    height [m])) whose base is nearest, within :data:`FLOOR_TOLERANCE`; else, with ``start_floor`` known, the
    start floor's number plus how many mapped floors lie between it and this one (a stair joins neighbouring
    floors); else its agent index.
    """
    by_height = sorted(floors, key=lambda f: f.base_height)
    start_rank = next((rank for rank, f in enumerate(by_height) if f.index == 0), None)
    numbers: dict[int, int] = {}
    for rank, floor in enumerate(by_height):
        nearest = min(levels, key=lambda level: abs(level[1] - floor.base_height), default=None)
        if nearest is not None and abs(nearest[1] - floor.base_height) <= FLOOR_TOLERANCE:
            numbers[floor.index] = int(nearest[0])
        elif start_floor is not None and start_rank is not None:
            numbers[floor.index] = start_floor + rank - start_rank
        else:
            numbers[floor.index] = floor.index
    return numbers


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
    stairs: dict[int, list[tuple[StairMarker, str]]] = field(default_factory=dict)  # (flight, its end's label)

    @classmethod
    def of(cls, report: EpisodeReport, trace: Trace, goals: Sequence[GoalObject],
           stairs: Sequence[StairMarker] = ()) -> _FloorLayers:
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
        for stair in stairs:
            lower, upper = floor_of(float(stair.bottom[1]), floors), floor_of(float(stair.top[1]), floors)
            if lower is not None:
                label = "stairs up" + ("" if stair.to_floor is None else f" to floor {stair.to_floor}")
                layers.stairs.setdefault(lower, []).append((stair, label))
            if upper is not None and upper != lower:
                label = "stairs down" + ("" if stair.from_floor is None else f" to floor {stair.from_floor}")
                layers.stairs.setdefault(upper, []).append((stair, label))
        return layers

    def window(self, floor: MappedFloor) -> tuple[int, int, int, int]:
        goal_points = [tuple(float(v) for v in g.center) for g in self.goals[floor.index]]
        stair_points = [tuple(float(v) for v in end) for stair, _ in self.stairs.get(floor.index, [])
                        for end in (stair.bottom, stair.top)]
        return panel_window(floor, [*self.points[floor.index], *goal_points, *stair_points])


# -- labels that do not overlap ----------------------------------------------------------------------------

Box = tuple[float, float, float, float]
"""(left, top, right, bottom) [pixels]."""


def overlaps(a: Box, b: Box) -> bool:
    """Whether two boxes share interior (touching edges do not)."""
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


@dataclass(frozen=True)
class Label:
    """A label as drawn: its text and the box it covers [pixels]."""

    text: str
    box: Box


class LabelPlacer:
    """Greedy label placement on one image: each label goes to the first of the places around its point (right,
    left, above, below, then the corners) whose box lies in the image and overlaps no label placed before (nor a
    ``block``-ed box, e.g. a marker); when none is free it is left out (``skipped``)."""

    def __init__(self, size: tuple[int, int]) -> None:
        self.size = size  # (width, height) [pixels]
        self.placed: list[Label] = []
        self.blocked: list[Box] = []
        self.skipped: list[str] = []

    def block(self, box: Box) -> None:
        self.blocked.append(box)

    def free(self, box: Box) -> bool:
        inside = box[0] >= 0 and box[1] >= 0 and box[2] <= self.size[0] and box[3] <= self.size[1]
        return inside and not any(overlaps(box, other) for other in [*self.blocked, *(p.box for p in self.placed)])

    def place(self, draw: ImageDraw.ImageDraw, at: tuple[float, float], text: str, font: Any,
              fill: tuple[int, int, int], radius: float | tuple[float, float] = 0.0,
              background: bool = False) -> Label | None:
        """Draw ``text`` beside the point ``at`` (a marker of ``radius`` [pixels] there, or of half-extents
        ``(x, y)``) where it is free; the label drawn, or None when it was left out."""
        left, top, right, bottom = font.getbbox(text)
        width, height = right - left, bottom - top
        rx, ry = radius if isinstance(radius, tuple) else (radius, radius)
        x, y, gx, gy = at[0], at[1], rx + 2, max(ry, height / 2) + 3  # above, below: clear of the sides
        corners = [(x + gx, y - height / 2), (x - gx - width, y - height / 2), (x - width / 2, y - gy - height),
                   (x - width / 2, y + gy), (x + gx, y - gy - height), (x - gx - width, y - gy - height),
                   (x + gx, y + gy), (x - gx - width, y + gy)]
        for cx, cy in corners:
            box = (round(cx) - 1, round(cy) - 1, round(cx) + width + 1, round(cy) + height + 1)
            if self.free(box):
                if background:
                    draw.rectangle((box[0], box[1], box[2] - 1, box[3] - 1), fill=BACKGROUND)
                draw.text((box[0] + 1 - left, box[1] + 1 - top), text, fill=fill, font=font)
                label = Label(text, box)
                self.placed.append(label)
                return label
        self.skipped.append(text)
        return None


@dataclass(frozen=True)
class _LabelRequest:
    at: tuple[float, float]
    text: str
    fill: tuple[int, int, int]
    radius: float | tuple[float, float] = 0.0
    background: bool = False


# -- the picture -------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PanelLayout:
    """One floor's panel in the picture: its agent floor index, the env's number, its title, where it lies
    (``box`` [pixels] in the picture, title strip included) and its labels (boxes in picture pixels)."""

    floor: int
    number: int
    title: str
    box: Box
    labels: tuple[Label, ...]
    skipped: tuple[str, ...]


@dataclass(frozen=True)
class PictureLayout:
    """What :func:`draw_episode` drew where: the panels, the legend (entry, colour, swatch box), and the lines of
    text under it with the rows [pixels] of the chosen frontiers' list."""

    panels: tuple[PanelLayout, ...]
    legend: tuple[tuple[str, tuple[int, int, int], Box], ...]
    lines: tuple[str, ...]
    frontier_rows: tuple[int, int]  # (top, bottom) [pixels]


LAYOUT_KEY = "sgnav.layout"


def picture_layout(picture: Image.Image) -> PictureLayout:
    """The layout of a picture :func:`draw_episode` drew."""
    return picture.info[LAYOUT_KEY]


def save_picture(picture: Image.Image, path: Any) -> None:
    """Write the picture as a PNG whose text chunks name its panels (``sgnav.panels``: the titles, ``; ``)."""
    from PIL.PngImagePlugin import PngInfo

    text = PngInfo()
    layout = picture.info.get(LAYOUT_KEY)
    if layout is not None:
        text.add_text("sgnav.panels", "; ".join(p.title for p in layout.panels))
    picture.save(path, format="PNG", pnginfo=text)


def panel_title(floor: MappedFloor, number: int, ends: tuple[int | None, int | None]) -> str:
    """``floor <number> (start, end; y = <height> m)``: the env's number, as the result row counts floors."""
    tags = [tag for tag, end in (("start", ends[0]), ("end", ends[1])) if end == floor.index]
    return f"floor {number} ({', '.join(tags)}{'; ' if tags else ''}y = {floor.base_height:.2f} m)"


def draw_episode(
    report: EpisodeReport,
    trace: Trace,
    goals: Sequence[GoalObject] = (),
    title: Sequence[str] = (),
    scale: int = 2,
    stairs: Sequence[StairMarker] = (),
    numbers: Mapping[int, int] | None = None,
) -> Image.Image:
    """The episode's picture (see the module docstring); ``title``: lines written under the panels; ``stairs``:
    the flights to mark; ``numbers``: the env's number of each mapped floor (:func:`floor_numbers`; the agent's
    indices when None). :func:`picture_layout` of the result tells what was drawn where.

    Raises:
        ValueError: the report has no maps (an agent without maps cannot be pictured).
    """
    if not report.floors:
        raise ValueError("the agent reported no maps (EpisodeReport.floors): nothing to draw the episode on")
    numbers = {f.index: f.index for f in report.floors} | dict(numbers or {})
    layers = _FloorLayers.of(report, trace, goals, stairs)
    font = ImageFont.load_default(size=12)
    drawn = [_floor_panel(report, floor, layers, scale, font, numbers) for floor in report.floors]
    panels = [image for image, _, _ in drawn]
    width = max(sum(p.width for p in panels) + 10 * (len(panels) - 1), MIN_WIDTH)
    top = max(p.height for p in panels) + 8
    legend_rows, legend = _legend_layout(font, width - 12, top)
    unmapped = len(goals) - sum(len(v) for v in layers.goals.values())
    notes = [f"{unmapped} goal object(s) on floors the agent never mapped"] if unmapped else []
    if trace.positions():
        notes += [f"the episode {when} between floors (on a stair): no {mark} drawn"
                  for when, mark, end in (("started", "S", layers.ends[0]), ("ended", "E", layers.ends[1]))
                  if end is None]
    text = wrapped([*title, *notes], font, width - 12)
    frontiers = _frontier_lines(layers, numbers, font, width - 12)
    text_top = top + legend_rows * LINE + 4
    frontier_top = text_top + LINE * len(text)
    height = frontier_top + LINE * len(frontiers) + 8
    picture = Image.new("RGB", (width, height), BACKGROUND)
    left, layouts = 0, []
    for floor, (panel, title_text, placer) in zip(report.floors, drawn):
        picture.paste(panel, (left, 0))
        labels = tuple(Label(p.text, (p.box[0] + left, p.box[1] + HEADER, p.box[2] + left, p.box[3] + HEADER))
                       for p in placer.placed)
        layouts.append(PanelLayout(floor.index, numbers[floor.index], title_text,
                                   (left, 0, left + panel.width, panel.height), labels, tuple(placer.skipped)))
        left += panel.width + 10
    draw = ImageDraw.Draw(picture)
    for entry, colour, box in legend:
        draw.rectangle(box, fill=colour, outline=(150, 150, 150))
        draw.text((box[2] + 4, box[1] - 2), entry, fill=TEXT, font=font)
    for number, line in enumerate([*text, *frontiers]):
        draw.text((6, text_top + LINE * number), line, fill=TEXT, font=font)
    picture.info[LAYOUT_KEY] = PictureLayout(tuple(layouts), tuple(legend), (*text, *frontiers),
                                             (frontier_top, frontier_top + LINE * len(frontiers)))
    return picture


def _legend_layout(font: Any, width: float, top: int) -> tuple[int, list[tuple[str, tuple[int, int, int], Box]]]:
    """The legend's rows and its entries with their swatch boxes, packed left to right into ``width``."""
    entries: list[tuple[str, tuple[int, int, int], Box]] = []
    x, row = 6.0, 0
    for entry, colour in LEGEND:
        length = SWATCH[0] + 4 + font.getlength(entry)
        if x > 6 and x + length > width:
            x, row = 6.0, row + 1
        y = top + LINE * row + (LINE - SWATCH[1]) / 2
        entries.append((entry, colour, (x, y, x + SWATCH[0] - 1, y + SWATCH[1] - 1)))
        x += length + 16
    return row + 1, entries


def _floor_panel(report: EpisodeReport, floor: MappedFloor, layers: _FloorLayers, scale: int, font: Any,
                 numbers: Mapping[int, int]) -> tuple[Image.Image, str, LabelPlacer]:
    window = layers.window(floor)
    image = render_map(floor.explored, floor.occupancy, window, scale)
    frame = BevFrame(floor.grid, window, scale)
    draw = ImageDraw.Draw(image)
    requests: list[list[_LabelRequest]] = [[] for _ in range(5)]  # placed in this order: most needed first
    graph = report.scene_graph
    if graph is not None and floor.index in graph.grids:
        requests[2] += _draw_graph(draw, graph, floor.index, frame)
    for stair, label in layers.stairs.get(floor.index, []):
        requests[1].append(_draw_stair(draw, stair, frame, label))
    for retired in layers.retired.get(floor.index, []):
        x, y = frame.to_pixel(retired["center"][0], retired["center"][2])
        r = 3 * scale
        draw.ellipse((x - r, y - r, x + r, y + r), outline=PREDICTED_REGION, width=max(1, scale // 2))
        requests[3].append(_LabelRequest((x, y), next(iter(retired["caption"]), "?"), PREDICTED_REGION, r))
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
    for frontier in layers.frontiers.get(floor.index, []):
        x, y = (frontier.cell[1] - window[1] + 0.5) * scale, (frontier.cell[0] - window[0] + 0.5) * scale
        r = 2 * scale
        draw.ellipse((x - r, y - r, x + r, y + r), outline=FRONTIER, width=max(1, scale // 2))
        requests[0].append(_LabelRequest((x, y), str(frontier.number), FRONTIER, r))
    placer = LabelPlacer(image.size)
    if points and layers.ends[0] == floor.index:
        placer.block(_end_marker(draw, points[0], "S", font))
    if points and layers.ends[1] == floor.index:
        placer.block(_end_marker(draw, points[-1], "E", font))
    for request in (r for group in requests for r in group):
        placer.place(draw, request.at, request.text, font, request.fill, request.radius, request.background)
    panel = Image.new("RGB", (image.width, image.height + HEADER), BACKGROUND)
    panel.paste(image, (0, HEADER))
    title = panel_title(floor, numbers[floor.index], layers.ends)
    ImageDraw.Draw(panel).text((4, 3), title, fill=TEXT, font=font)
    return panel, title, placer


def _draw_graph(draw: ImageDraw.ImageDraw, graph: Any, floor: int, frame: BevFrame) -> list[_LabelRequest]:
    """The scene graph's regions (observed teal, imagined blue: outline, links, centre) and objects (green dots);
    their captions and names as label requests, the regions' first."""
    scale, (row0, col0) = frame.scale, frame.window[:2]
    regions, names = [], []
    observed = [(r, [graph.objects[i].center for i in r.object_ids if i in graph.objects], REGION)
                for r in graph.regions_on(floor)]
    imagined = [(r, [o.center for o in r.objects], PREDICTED_REGION) for r in graph.predicted.get(floor, [])]
    for region, members, colour in [*observed, *imagined]:
        if len(region.grid_bbox):
            corners = [((float(x) - col0) * scale, (float(y) - row0) * scale) for x, y in region.grid_bbox]
            draw.polygon(corners, outline=colour, width=max(1, scale // 2))
        centre = frame.to_pixel(region.center[0], region.center[2])
        for member in members:
            draw.line((*centre, *frame.to_pixel(member[0], member[2])), fill=colour, width=1)
        dot = 2 * scale
        draw.ellipse((centre[0] - dot, centre[1] - dot, centre[0] + dot, centre[1] + dot), fill=colour)
        regions.append(_LabelRequest(centre, f"R{region.region_id} {region.label}", colour, dot, True))
    radius = 1.5 * scale
    for node in graph.objects.values():
        if node.floor != floor:
            continue
        x, y = frame.to_pixel(node.center[0], node.center[2])
        draw.ellipse((x - radius, y - radius, x + radius, y + radius), fill=OBJECT_SEEN)
        names.append(_LabelRequest((x, y), node.category, OBJECT_SEEN, radius))
    return regions + names


def _draw_stair(draw: ImageDraw.ImageDraw, stair: StairMarker, frame: BevFrame, label: str) -> _LabelRequest:
    """The flight as an amber band from its bottom to its top with a line per tread; its label's request."""
    bottom = np.array(frame.to_pixel(float(stair.bottom[0]), float(stair.bottom[2])))
    top = np.array(frame.to_pixel(float(stair.top[0]), float(stair.top[2])))
    length = float(np.hypot(*(top - bottom)))
    along = (top - bottom) / length if length > 0 else np.array([1.0, 0.0])
    across = np.array([-along[1], along[0]]) * stair.width / frame.grid.resolution * frame.scale / 2
    corners = [bottom - across, bottom + across, top + across, top - across]
    draw.polygon([tuple(c) for c in corners], fill=STAIRS, outline=TEXT)
    treads = max(2, round(length / (0.3 / frame.grid.resolution * frame.scale)))
    for k in range(1, treads):
        centre = bottom + (top - bottom) * k / treads
        draw.line((*(centre - across), *(centre + across)), fill=TEXT, width=1)
    xs, ys = [float(c[0]) for c in corners], [float(c[1]) for c in corners]
    centre = ((min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2)
    return _LabelRequest(centre, label, TEXT, ((max(xs) - min(xs)) / 2, (max(ys) - min(ys)) / 2), True)


def _end_marker(draw: ImageDraw.ImageDraw, at: tuple[float, float], text: str, font: Any) -> Box:
    x, y = at
    draw.ellipse((x - 6, y - 6, x + 6, y + 6), fill=BACKGROUND, outline=TRAJECTORY, width=2)
    draw.text((x - 3, y - 7), text, fill=TEXT, font=font)
    return x - 7, y - 7, x + 7, y + 7


def _gain(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def packed(entries: Sequence[str], font: Any, width: float, separator: str = "   ") -> list[str]:
    """``entries`` joined into as few lines as fit in ``width`` [pixels] (an entry is never split)."""
    return [line for line, _ in _packed_counts(entries, font, width, separator)]


def _packed_counts(entries: Sequence[str], font: Any, width: float, separator: str) -> list[tuple[str, int]]:
    """:func:`packed`'s lines with the number of entries on each."""
    lines: list[tuple[str, int]] = []
    for entry in entries:
        joined = f"{lines[-1][0]}{separator}{entry}" if lines else entry
        if lines and font.getlength(joined) <= width:
            lines[-1] = (joined, lines[-1][1] + 1)
        else:
            lines.append((entry, 1))
    return lines


def wrapped(lines: Sequence[str], font: Any, width: float) -> list[str]:
    """Each line broken at spaces to fit ``width`` [pixels]."""
    return [part for line in lines for part in packed(line.split(" "), font, width, separator=" ")]


def _frontier_lines(layers: _FloorLayers, numbers: Mapping[int, int], font: Any, width: float,
                    limit: int = FRONTIER_LINES) -> list[str]:
    """The chosen frontiers' list: its header, then at most ``limit`` lines (the last ``... and K more`` when
    they do not all fit)."""
    frontiers = sorted((f for index in layers.frontiers for f in layers.frontiers[index]), key=lambda f: f.number)
    if not frontiers:
        return ["no frontier chosen"]
    entries = [f"{f.number}: step {f.step}, floor {numbers.get(f.floor, f.floor)}, "
               f"S_s {_gain(f.exploitation_gain)}, S_g {_gain(f.exploration_gain)}" for f in frontiers]
    header = "frontiers chosen (number: step it was chosen, floor, exploitation gain S_s, exploration gain S_g):"
    lines = _packed_counts(entries, font, width, "   ")
    if len(lines) > limit:
        shown = sum(count for _, count in lines[: limit - 1])
        lines = [*lines[: limit - 1], (f"... and {len(entries) - shown} more (decisions.json has every decision)", 0)]
    return wrapped([header], font, width) + [line for line, _ in lines]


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
