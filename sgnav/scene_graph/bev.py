"""Bird's-eye-view image of a floor's scene graph over its explored map: the image the predictor's VLM receives.

Drawn as in the paper's figure: unexplored space dark, explored free space light, obstacles grey; objects green;
observed regions black (footprint rectangle, links to members, ``R<id> <top caption>``); predicted regions blue;
unknown-region centres red (``U<i>``, numbered as in the prompt).

Coordinates: grid coordinates ``(x, y)`` [cells] (those of :mod:`sgnav.scene_graph.serialize`) land on pixel
``((x - col0) * scale, (y - row0) * scale)``, where ``(row0, col0)`` is the corner of the drawn ``window``
(the whole grid by default; :func:`explored_window` crops to what was explored, so the VLM is not shown a mostly
dark map).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from sgnav.grid import GridSpec
from sgnav.mapping import bounding_window
from sgnav.scene_graph.graph import HierarchicalSceneGraph
from sgnav.scene_graph.nodes import RegionNode
from sgnav.scene_graph.serialize import grid_coordinates

UNEXPLORED = (25, 25, 30)
FREE = (232, 232, 228)
OBSTACLE = (120, 120, 120)
OBJECT = (0, 160, 60)
OBSERVED_REGION = (0, 0, 0)
PREDICTED_REGION = (30, 90, 230)
UNKNOWN_CENTRE = (220, 30, 30)
MAP_COLOURS = np.array([UNEXPLORED, FREE, OBSTACLE], dtype=np.uint8)  # by explored + (explored and obstacle)


def render_bev(
    graph: HierarchicalSceneGraph,
    floor: int,
    explored: np.ndarray,
    occupancy: np.ndarray,
    unknown_centers: Sequence[Sequence[float]] = (),
    scale: int = 2,
    object_labels: bool = True,
    window: tuple[int, int, int, int] | None = None,
) -> Image.Image:
    """The BEV image of ``floor`` (RGB).

    Args:
        graph: the scene graph (its grid for ``floor`` must match the maps).
        explored, occupancy: (rows, cols) bool maps of the floor.
        unknown_centers: centres of unknown regions as grid coordinates ``[x, y]`` [cells].
        scale: pixels per cell.
        object_labels: write each object's category next to it.
        window: ``(row0, col0, row1, col1)`` [cells], the part of the grid drawn (end exclusive).
    """
    grid = graph.grids[floor]
    if explored.shape != grid.shape or occupancy.shape != grid.shape:
        raise ValueError(f"maps of shape {explored.shape}/{occupancy.shape} do not match the floor grid {grid.shape}")
    row0, col0, row1, col1 = window or (0, 0, *grid.shape)
    image = render_map(explored, occupancy, (row0, col0, row1, col1), scale)
    draw = ImageDraw.Draw(image)
    font = ImageFont.load_default(size=max(10, 6 * scale))

    def to_pixel(x: float, y: float) -> tuple[float, float]:
        return (x - col0) * scale, (y - row0) * scale

    def pixel(position: np.ndarray) -> tuple[float, float]:
        coordinates = grid_coordinates(grid, position[0], position[2])
        assert coordinates is not None  # the floor's grid is known when its BEV is drawn
        return to_pixel(*coordinates)

    for region in graph.regions_on(floor):
        members = [pixel(graph.objects[i].center) for i in region.object_ids if i in graph.objects]
        _draw_region(draw, font, region, pixel(region.center), members, scale, to_pixel, OBSERVED_REGION)
    for region in graph.predicted.get(floor, []):
        members = [pixel(obj.center) for obj in region.objects]
        _draw_region(draw, font, region, pixel(region.center), members, scale, to_pixel, PREDICTED_REGION)
    radius = 1.5 * scale
    for node in graph.objects.values():
        if node.floor != floor:
            continue
        x, y = pixel(node.center)
        draw.ellipse((x - radius, y - radius, x + radius, y + radius), fill=OBJECT)
        if object_labels:
            draw.text((x + radius + 1, y - radius), node.category, fill=OBJECT, font=font)
    for index, (cx, cy) in enumerate(unknown_centers):
        x, y = to_pixel(cx, cy)
        arm = 3 * scale
        draw.line((x - arm, y - arm, x + arm, y + arm), fill=UNKNOWN_CENTRE, width=max(1, scale))
        draw.line((x - arm, y + arm, x + arm, y - arm), fill=UNKNOWN_CENTRE, width=max(1, scale))
        draw.text((x + arm + 1, y - arm), f"U{index}", fill=UNKNOWN_CENTRE, font=font)
    return image


def render_map(
    explored: np.ndarray, occupancy: np.ndarray, window: tuple[int, int, int, int], scale: int
) -> Image.Image:
    """The map layer alone: unexplored dark, explored free light, obstacles grey; ``window`` ``(row0, col0,
    row1, col1)`` [cells] drawn at ``scale`` pixels per cell."""
    row0, col0, row1, col1 = window
    explored, occupancy = explored[row0:row1, col0:col1], occupancy[row0:row1, col0:col1]
    image = Image.fromarray(explored.astype(np.uint8) + (explored & occupancy))  # 0, 1, 2: MAP_COLOURS' rows
    image.putpalette(MAP_COLOURS.tobytes())
    return image.resize((image.width * scale, image.height * scale), Image.Resampling.NEAREST).convert("RGB")


@dataclass(frozen=True)
class BevFrame:
    """Where a BEV image shows the floor: the grid, the drawn ``window`` ``(row0, col0, row1, col1)`` [cells]
    and ``scale`` [pixels per cell]. Converts world points to image pixels and back, so a prompt can speak in
    the image's coordinates."""

    grid: GridSpec
    window: tuple[int, int, int, int]
    scale: int

    def to_pixel(self, x: float, z: float) -> tuple[float, float]:
        """World (x, z) [m] -> image (x, y) [pixels]."""
        gx, gy = (x - self.grid.origin_x) / self.grid.resolution, (z - self.grid.origin_z) / self.grid.resolution
        return (gx - self.window[1]) * self.scale, (gy - self.window[0]) * self.scale

    def to_world(self, px: float, py: float) -> tuple[float, float]:
        """Image (x, y) [pixels] -> world (x, z) [m]."""
        gx, gy = px / self.scale + self.window[1], py / self.scale + self.window[0]
        return self.grid.origin_x + gx * self.grid.resolution, self.grid.origin_z + gy * self.grid.resolution


def explored_window(explored: np.ndarray, margin: int = 20) -> tuple[int, int, int, int]:
    """``(row0, col0, row1, col1)`` [cells] around the explored cells plus ``margin``; the whole grid if none."""
    rows, cols = bounding_window(explored, margin)
    return int(rows.start), int(cols.start), int(rows.stop), int(cols.stop)


def save_bev(path: str | Path, *args, **kwargs) -> Path:
    """:func:`render_bev` written as a PNG to ``path`` (parent folders created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    render_bev(*args, **kwargs).save(path, format="PNG")
    return path


def _draw_region(draw, font, region: RegionNode, centre, members, scale: int, to_pixel, colour) -> None:
    if len(region.grid_bbox):
        corners = [to_pixel(float(x), float(y)) for x, y in region.grid_bbox]
        draw.polygon(corners, outline=colour, width=max(1, scale // 2))
    for member in members:
        draw.line((*centre, *member), fill=colour, width=1)
    radius = 2 * scale
    draw.ellipse((centre[0] - radius, centre[1] - radius, centre[0] + radius, centre[1] + radius), fill=colour)
    label = f"R{region.region_id} {region.label}"
    left, top, right, bottom = draw.textbbox((centre[0] + radius + 2, centre[1]), label, font=font)
    draw.rectangle((left - 1, top - 1, right + 1, bottom + 1), fill=(255, 255, 255))
    draw.text((centre[0] + radius + 2, centre[1]), label, fill=colour, font=font)
