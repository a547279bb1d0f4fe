"""The switch between the agent's compiled fast paths and the plain references kept beside them.

Every fast path (:mod:`sgnav.morphology`, :func:`sgnav.portable.rotate`, :func:`sgnav.mapping.depth_points`,
:func:`sgnav.stair_discovery.between_known`, the FMM planner's compiled fast marcher
:func:`sgnav_plugins.fmm_planner.fmm_distance` against scikit-fmm, :func:`sgnav.association.depth_percentiles`
against ``np.percentile``, :func:`sgnav.mapping.mark_view_fan` and :func:`sgnav.mapping.bounding_window`,
:func:`sgnav.frontiers.detect_frontiers` (one compiled pass for frontier cells, clusters and waypoints), the
prediction round's BEV image left undrawn for a predictor that does not read it, :func:`sgnav.association.voxel_sample`
(a compiled pass with a hash set), :func:`sgnav.decision.exploitation.graph_views` and
:func:`sgnav.decision.exploitation.exploitation_gains` (all frontiers at once), the exploration gain's
:func:`sgnav.decision.exploration.normalised_gain`, stair discovery's raster steps
(:func:`sgnav.traversability.gradient_map`, :func:`sgnav.traversability.fill_small_gaps`,
:func:`sgnav.stair_discovery.connected_components`, :func:`sgnav.stair_discovery.near_floor`) and the camera's
blind radius (:func:`sgnav.stairs.camera_blind_radius`), the floor map's update in one compiled call
(:func:`sgnav.mapping.update_floor_map`, :func:`sgnav.mapping.mark_footprint`, the cached
:func:`sgnav.mapping.camera_rotation`) and its navigable map (:meth:`sgnav.mapping.FloorMap.navigable`)) gives the
same bits as its reference (``tests/test_fast_paths.py``, ``tests/test_fast_paths_decision.py``,
``tests/test_fast_paths_stairs.py``, ``tests/test_fast_paths_mapping.py``); the references stay for those tests, for
``benchmarks/bench_agent_rows.py``, which times both in one process, and for ``benchmarks/compare_outcomes.py``,
which runs the same episodes both ways:

    with fast_paths.references():
        ...  # every fast path runs its plain reference
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

ENABLED = True
"""False: the fast paths call their references (see :func:`references`)."""


@contextmanager
def references() -> Iterator[None]:
    """Run the plain references instead of the fast paths inside the block."""
    global ENABLED
    previous, ENABLED = ENABLED, False
    try:
        yield
    finally:
        ENABLED = previous
