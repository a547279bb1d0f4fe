"""The hierarchical scene graph (floors -> regions -> objects): grouping, captions, serialisation, BEV, quality.

Entry point: :class:`~sgnav.scene_graph.graph.HierarchicalSceneGraph`; see :mod:`sgnav.scene_graph.graph` for
the update rates and how an agent calls it.
"""

from sgnav.scene_graph.graph import GraphChanges, HierarchicalSceneGraph, SceneGraphConfig
from sgnav.scene_graph.nodes import FloorNode, PredictedObject, RegionNode

__all__ = ["FloorNode", "GraphChanges", "HierarchicalSceneGraph", "PredictedObject", "RegionNode", "SceneGraphConfig"]
