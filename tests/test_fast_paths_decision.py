"""The fast paths of association, the scene graph's views and the frontier gains agree bit for bit with the
references kept beside them (``sgnav.fast_paths``):

- :func:`sgnav.association.voxel_sample` (compiled) against numpy's ``unique``, on random clouds, voxel
  boundaries and edge cases, and the object map replayed over the detections of real episodes;
- :func:`sgnav.decision.exploitation.graph_views` against :func:`~sgnav.decision.exploitation.graph_views_reference`
  and :func:`~sgnav.decision.exploitation.exploitation_gains` (all frontiers at once) against
  :func:`~sgnav.decision.exploitation.exploitation_gains_per_frontier`, on random graphs and at every decision of
  real episodes (rows e and f of the module table);
- :func:`sgnav.decision.exploration.normalised_gain` (Python floats, cached discounts) against its numpy form,
  on random counts and at every decision of the real episodes.
"""

from __future__ import annotations

import copy
import tempfile
from pathlib import Path

import numpy as np
import pytest

from sgnav import fast_paths
from sgnav.association import ObjectMap, voxel_sample, voxel_sample_reference
from sgnav.decision import exploitation, exploration, frontier
from sgnav.decision.exploitation import (
    ExploitationConfig,
    GraphViews,
    exploitation_gains,
    exploitation_gains_per_frontier,
    graph_views_reference,
)
from sgnav.frontiers import Frontier
from sgnav.interfaces import NodeView

EPISODE_STEPS = 120
"""Steps of each real episode the replays record (every detection, every frontier decision)."""


def _same_array(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


# -- real episodes ----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module", params=[[], ["experiment=gt_graph"]], ids=["row_e", "row_f"])
def recorded_episode(request):
    """The first :data:`EPISODE_STEPS` steps of a val episode of a row: every frame's detections (copied) and,
    at every exploitation gain, the views and gains of the fast paths and of the references."""
    from sgnav.context import BuildContext
    from sgnav.registry import default_registry
    from tests.test_core_configs import compose_config

    frames, decisions, explorations = [], [], []
    original_update, original_gains = ObjectMap.update, frontier.exploitation_gains

    def record_update(self, detections, obs, floor):
        frames.append((copy.deepcopy(detections), copy.deepcopy(obs), floor))
        return original_update(self, detections, obs, floor)

    def record_views(world, floor, agent_xz, floor_views):
        fast = exploitation.graph_views(world, floor, agent_xz, floor_views)
        decisions.append({"views": fast, "reference_views": graph_views_reference(world, floor, agent_xz, floor_views)})
        return fast

    def record_gains(frontiers, views, scores, config):
        gains = original_gains(frontiers, views, scores, config)
        decisions[-1].setdefault("gains", []).append(
            (gains, exploitation_gains_per_frontier(frontiers, views, scores, config)))
        return gains

    def record_exploration(occupied, unknown, paths, **parameters):
        gains = exploration.exploration_gains(occupied, unknown, paths, **parameters)
        with fast_paths.references():
            explorations.append((gains, exploration.exploration_gains(occupied, unknown, paths, **parameters)))
        return gains

    config = compose_config(["tracking=none", "env.num_houses=1", *request.param])
    mp = pytest.MonkeyPatch()
    mp.setattr(ObjectMap, "update", record_update)
    mp.setattr(frontier, "graph_views", record_views)
    mp.setattr(frontier, "exploitation_gains", record_gains)
    mp.setattr(frontier, "exploration_gains", record_exploration)
    try:
        with tempfile.TemporaryDirectory() as run_dir:
            ctx = BuildContext(default_registry(), config, Path(run_dir))
            ctx.env = ctx.build("env")
            agent = ctx.build("agent")
            info = ctx.env.episodes()[1]
            obs = ctx.env.reset(info.episode_id)
            agent.reset(info, obs)
            while not obs.done and obs.step < EPISODE_STEPS:
                obs = ctx.env.step(agent.act(obs))
    finally:
        mp.undo()
    return frames, decisions, explorations


def _node_state(objects: ObjectMap) -> list[tuple]:
    return [
        (n.node_id, n.category, n.center.tobytes(), n.extent_min.tobytes(), n.extent_max.tobytes(), n.confidence,
         n.num_detections, n.frames, n.frame_scores, n.floor, n.viewpoints, objects.points[n.node_id].dtype,
         objects.points[n.node_id].tobytes())
        for n in objects.nodes.values()
    ]


def test_association_of_real_episodes_is_the_reference_s(recorded_episode):
    frames, _, _ = recorded_episode
    assert sum(len(detections) for detections, _, _ in frames) > 50
    fast, reference = ObjectMap(), ObjectMap()
    for detections, obs, floor in frames:
        changed = fast.update(detections, obs, floor)
        with fast_paths.references():
            assert reference.update(detections, obs, floor) == changed
        assert _node_state(fast) == _node_state(reference)
    assert fast.version == reference.version and len(fast.nodes) > 5


def _view_state(view: NodeView) -> tuple:
    return (view.kind, view.node_id, view.labels, np.asarray(view.position).dtype, np.asarray(view.position).tobytes(),
            view.confidence, view.floor, view.predicted, len(view.crops), view.distance, type(view.distance))


def _assert_same_views(fast: GraphViews, reference: GraphViews) -> None:
    assert [_view_state(v) for v in fast.views] == [_view_state(v) for v in reference.views]
    assert _same_array(fast.region_of, reference.region_of) and fast.stair_floors == reference.stair_floors
    assert _same_array(fast.xz, reference.xz) and _same_array(fast.predicted, reference.predicted)
    assert fast.kinds.tolist() == reference.kinds.tolist()


def test_graph_views_and_exploitation_gains_of_real_episodes_are_the_reference_s(recorded_episode):
    _, decisions, _ = recorded_episode
    assert len(decisions) > 20 and any(len(d["views"].views) > 10 for d in decisions)
    for decision in decisions:
        _assert_same_views(decision["views"], decision["reference_views"])
        for gains, reference in decision.get("gains", []):
            assert [type(g) for g in gains] == [float] * len(gains)
            assert np.array_equal(np.array(gains).view(np.uint64), np.array(reference).view(np.uint64))


# -- voxel samples ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_voxel_sample_is_numpy_s_on_random_clouds(dtype):
    rng = np.random.default_rng(0)
    for n in (1, 2, 7, 300, 3800):
        for spread in (0.01, 0.3, 4.0, 40.0):
            points = (rng.standard_normal((n, 3)) * spread + rng.uniform(-20, 20, 3)).astype(dtype)
            points[rng.random(n) < 0.2] = points[0]  # repeated points, ties of the first occurrence
            for voxel, max_points in ((0.05, 3000), (0.05, 10), (0.2, 1), (1e-3, 3000)):
                fast = voxel_sample(points, voxel, max_points)
                assert _same_array(fast, voxel_sample_reference(points, voxel, max_points)), (n, spread, voxel)


def test_voxel_sample_keys_in_float32_as_numpy_divides():
    """Coordinates on voxel boundaries: float32 division by the voxel size rounds as numpy's (not float64's)."""
    values = np.arange(-400, 400, dtype=np.float32) * np.float32(0.05)
    points = np.stack([values, np.nextafter(values, np.float32(np.inf)), np.nextafter(values, -np.inf)], axis=1)
    for voxel in (0.05, 0.1, 0.03):
        assert _same_array(voxel_sample(points, voxel, 3000), voxel_sample_reference(points, voxel, 3000))


def test_voxel_sample_leaves_non_finite_and_odd_points_to_the_reference():
    points = np.array([[0.0, 1.0, 2.0], [np.nan, 0.0, 0.0], [0.01, 1.0, 2.0]], np.float32)
    with np.errstate(invalid="ignore"):
        assert _same_array(voxel_sample(points, 0.05, 10), voxel_sample_reference(points, 0.05, 10))
        huge = np.array([[1e30, 0.0, 0.0], [0.0, 0.0, 0.0]])
        assert _same_array(voxel_sample(huge, 0.05, 10), voxel_sample_reference(huge, 0.05, 10))
    integers = np.array([[0, 1, 2], [0, 1, 2], [5, 5, 5]])
    assert _same_array(voxel_sample(integers, 0.05, 10), voxel_sample_reference(integers, 0.05, 10))


# -- exploitation gains -----------------------------------------------------------------------------------------


def _random_graph(rng: np.random.Generator, nodes: int) -> GraphViews:
    kinds = rng.choice(["object", "region", "floor"], nodes, p=[0.6, 0.3, 0.1])
    views = [NodeView(str(k), i, {"bed": 1.0}, np.array([*rng.uniform(0, 12, 1).round(1), 0.0,
                                                          *rng.uniform(0, 12, 1).round(1)]),
                      1.0, predicted=bool(rng.random() < 0.3)) for i, k in enumerate(kinds)]
    regions = [i for i, k in enumerate(kinds) if k == "region"]
    region_of = [int(rng.choice(regions)) if k == "object" and regions and rng.random() < 0.5 else -1 for k in kinds]
    stairs = [(float(rng.uniform(0, 12)), float(rng.uniform(0, 12)), i) for i, k in enumerate(kinds) if k == "floor"]
    return GraphViews.of(views, region_of, stairs)


def _frontier_at(x: float, z: float) -> Frontier:
    return Frontier(cell=(0, 0), position=(x, 0.0, z), size=10, distance=1.0, cells=np.zeros((10, 2), int))


@pytest.mark.parametrize("combine", ["max", "mean"])
def test_exploitation_gains_are_the_per_frontier_ones_on_random_graphs(combine):
    rng = np.random.default_rng(2)
    for trial in range(300):
        graph = _random_graph(rng, int(rng.integers(0, 50)))
        scores = rng.choice([0.0, 0.25, 0.5, 1.0], len(graph.views)) if trial % 2 else rng.random(len(graph.views))
        frontiers = [_frontier_at(*rng.uniform(0, 12, 2).round(1)) for _ in range(int(rng.integers(0, 9)))]
        levels = [["object"], ["region", "floor"], ["object", "region", "floor"]][trial % 3]
        config = ExploitationConfig(combine=combine, levels=levels)  # type: ignore[arg-type]
        fast = exploitation_gains(frontiers, graph, scores, config)
        reference = exploitation_gains_per_frontier(frontiers, graph, scores, config)
        assert [type(g) for g in fast] == [float] * len(frontiers)
        assert np.array_equal(np.array(fast).view(np.uint64), np.array(reference).view(np.uint64))


def test_exploitation_gains_with_a_nan_or_a_negative_zero_score_are_the_per_frontier_ones():
    graph = GraphViews.of([NodeView("object", i, {"bed": 1.0}, np.array([1.0, 0.0, 1.0]), 1.0) for i in range(3)],
                          [-1, -1, -1], [])
    frontiers = [_frontier_at(1.0, 1.5), _frontier_at(9.0, 9.0)]
    for scores in (np.array([0.0, -0.0, 0.0]), np.array([-0.0, 0.0, 0.0]), np.array([0.5, np.nan, 0.2])):
        fast = exploitation_gains(frontiers, graph, scores, ExploitationConfig())
        reference = exploitation_gains_per_frontier(frontiers, graph, scores, ExploitationConfig())
        assert np.array_equal(np.array(fast).view(np.uint64), np.array(reference).view(np.uint64))


# -- exploration gains ------------------------------------------------------------------------------------------


def test_exploration_gains_of_real_episodes_are_the_reference_s(recorded_episode):
    _, _, explorations = recorded_episode
    assert len(explorations) > 20
    for fast, reference in explorations:
        assert _same_array(fast, reference)


def test_normalised_gain_is_its_numpy_form_on_random_counts():
    rng = np.random.default_rng(3)
    for _ in range(500):
        n = int(rng.integers(1, 13))
        counts = rng.integers(0, 30_000, n) * (rng.random(n) < 0.8)
        ray_length, gamma = int(rng.integers(1, 120)), float(rng.choice([0.95, 1.0, rng.uniform(0.01, 1.0)]))
        for normaliser in ("paper", "code"):
            fast = exploration.normalised_gain(counts, ray_length, gamma, normaliser)
            with fast_paths.references():
                reference = exploration.normalised_gain(counts, ray_length, gamma, normaliser)
            assert type(fast) is type(reference) is float
            assert np.float64(fast).tobytes() == np.float64(reference).tobytes()
