"""The ground-truth scene graph of module ablation row f): regions are the true rooms that hold the agent's
object nodes, captioned with their true room type (confidence 1).

An oracle: it reads the env's ground truth (``room_at(position)`` returning a room with ``room_id`` and
``type``), so only the ``ground_truth_graph`` option of the agent builds it. The agent still maps, detects and
walks; objects in no room (on a stair, in a doorway) stay lone objects.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from sgnav.grid import GridSpec
from sgnav.scene_graph.graph import HierarchicalSceneGraph, SceneGraphConfig
from sgnav.types import UNKNOWN_REGION, ObjectNode


class GroundTruthSceneGraph(HierarchicalSceneGraph):
    """A :class:`HierarchicalSceneGraph` grouped and captioned by the ground truth (see the module docstring).

    Args:
        truth: returns the env's ground truth of the current episode.
        config: the graph's parameters; every room holding an object is a region (``min_region_objects`` 1).
    """

    def __init__(self, truth: Callable[[], Any], config: SceneGraphConfig | None = None) -> None:
        super().__init__(None, replace(config or SceneGraphConfig(), min_region_objects=1))
        self.truth = truth

    def _clusters(self, floor: int, nodes: list[ObjectNode], grid: GridSpec) -> list[np.ndarray]:
        truth = self.truth()
        by_room: dict[Any, list[int]] = {}
        for index, node in enumerate(nodes):
            room = truth.room_at(node.center)
            by_room.setdefault(room.room_id if room is not None else ("alone", index), []).append(index)
        return [np.array(members) for members in by_room.values()]

    def _caption(self, group: list[ObjectNode], labels: list[str], frame_steps: list[int]) -> dict[str, float]:
        room = self.truth().room_at(np.mean([node.center for node in group], axis=0))
        return {room.type if room is not None else UNKNOWN_REGION: 1.0}
