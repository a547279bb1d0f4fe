"""The BEV image of a floor's scene graph."""

from __future__ import annotations

import numpy as np
from PIL import Image

from sgnav.scene_graph.bev import (
    OBJECT,
    OBSERVED_REGION,
    PREDICTED_REGION,
    UNEXPLORED,
    UNKNOWN_CENTRE,
    explored_window,
    render_bev,
    save_bev,
)
from tests.test_scene_graph_serialize import two_floor_graph


def colour_count(pixels: np.ndarray, colour) -> int:
    return int(np.all(pixels == colour, axis=-1).sum())


def test_bev_png_is_written_and_shows_the_graph(tmp_path):
    graph = two_floor_graph()
    grid = graph.grids[0]
    explored = np.zeros(grid.shape, bool)
    explored[:, :150] = True
    occupancy = np.zeros(grid.shape, bool)
    occupancy[:, 99:101] = True
    path = save_bev(tmp_path / "bev" / "floor0.png", graph, 0, explored, occupancy, unknown_centers=[[180, 60]])
    image = Image.open(path)
    assert image.format == "PNG" and image.size == (grid.shape[1] * 2, grid.shape[0] * 2)
    pixels = np.asarray(image.convert("RGB"))
    assert colour_count(pixels, OBJECT) > 7 * 10  # seven object dots on floor 0
    assert colour_count(pixels, OBSERVED_REGION) > 100  # two regions: outlines, links, labels
    assert colour_count(pixels, UNKNOWN_CENTRE) > 10
    assert colour_count(pixels[:, 320:], UNEXPLORED) > 0.5 * pixels[:, 320:, 0].size
    assert colour_count(pixels, PREDICTED_REGION) == 0  # floor 0 has no prediction


def test_bev_draws_predicted_regions_in_their_own_colour():
    graph = two_floor_graph()
    shape = graph.grids[1].shape
    pixels = np.asarray(render_bev(graph, 1, np.ones(shape, bool), np.zeros(shape, bool), scale=1))
    assert colour_count(pixels, PREDICTED_REGION) > 10


def test_explored_window_crops_and_keeps_coordinates_consistent():
    graph = two_floor_graph()
    grid = graph.grids[0]
    explored = np.zeros(grid.shape, bool)
    explored[40:80, 50:130] = True
    window = explored_window(explored, margin=5)
    assert window == (35, 45, 85, 135)
    pixels = np.asarray(render_bev(graph, 0, explored, np.zeros(grid.shape, bool), scale=1, window=window,
                                   object_labels=False))
    assert pixels.shape == (50, 90, 3)
    assert np.allclose(graph.objects[0].center[[0, 2]], [3.0, 3.0])  # the bed: grid (x, y) = (60, 60)
    assert tuple(pixels[60 - 35, 60 - 45]) == OBJECT
    assert explored_window(np.zeros((4, 6), bool)) == (0, 0, 4, 6)
