"""Object association: 2D detections lifted to 3D with depth and fused into object nodes.

Steps of :meth:`ObjectMap.update` for every detection of a frame:

1. ``lift_mask``: the mask's pixels with valid depth -> world points; depth outliers (a mask spilling onto
   the wall behind the object) are cut at the 10th-90th depth percentile plus a margin.
2. ``match_node``: the existing node of the same category and floor whose axis-aligned box, grown by
   ``match_margin``, overlaps the new points' box, or whose centre lies within ``match_distance``; the
   nearest such node wins. One chair seen from several poses stays one node.
3. ``merge_into_node`` / ``new_node``: the node keeps a voxel sample of its points (``voxel`` cells, at most
   ``max_points``), from which centre and extent are recomputed; confidence accumulates; the step index
   and its confidence go to ``frames`` / ``frame_scores`` (region captioning picks images from them), the
   agent's position (in ``VIEWPOINT_BIN`` bins) to ``viewpoints`` (a verifier's "seen from several poses").

:class:`ObjectMap` exposes ``nodes`` (id -> :class:`sgnav.types.ObjectNode`) and ``version``, which
increments whenever a node is added or changed, so consumers (the scene graph) update only on change.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

from sgnav import fast_paths, portable
from sgnav.interfaces import EvidenceFrame
from sgnav.mapping import depth_points
from sgnav.types import GOAL_CATEGORIES, Detection, ObjectNode, Observation

VIEWPOINT_BIN = 0.5
"""[m] agent positions closer than this count as one viewpoint of an object."""


def viewpoint_of(obs: Observation) -> tuple[int, int]:
    """The agent's top-down position in ``VIEWPOINT_BIN`` bins."""
    x, _, z = obs.pose.position
    return int(np.floor(x / VIEWPOINT_BIN)), int(np.floor(z / VIEWPOINT_BIN))


@dataclass
class AssociationConfig:
    """Parameters of lifting and association.

    Attributes:
        min_points: detections with fewer valid depth pixels are ignored [points].
        max_lift_points: pixels of a mask sampled for lifting [points].
        depth_margin: kept depth range beyond the mask's 10th-90th percentile [m].
        match_margin: boxes grown by this much before the overlap test [m].
        match_distance: centres closer than this match regardless of overlap [m].
        voxel: voxel size of a node's stored points [m].
        max_points: most points a node keeps [points].
        crops_per_node: image crops of its detections a node keeps, most confident first (for image-based
            scores such as CLIP-V; 0 keeps none; the agent raises it when its score uses crops).
        crop_size: side of a kept crop [pixels].
        evidence_frames: whole frames with the detection's box a goal-category node keeps, most confident
            first (for a verifier that looks at them; 0 keeps none).
        evidence_categories: the categories whose nodes keep evidence frames (the goal categories).
    """

    min_points: int = 20
    max_lift_points: int = 800
    depth_margin: float = 0.3
    match_margin: float = 0.1
    match_distance: float = 0.5
    voxel: float = 0.05
    max_points: int = 3000
    crops_per_node: int = 0
    crop_size: int = 64
    evidence_frames: int = 0
    evidence_categories: list[str] = field(default_factory=lambda: list(GOAL_CATEGORIES))

    def __post_init__(self) -> None:
        for name in ("crops_per_node", "evidence_frames"):
            if getattr(self, name) < 0:
                raise ValueError(f"association.{name}={getattr(self, name)} must be >= 0")
        if self.crop_size < 8:
            raise ValueError(f"association.crop_size={self.crop_size} must be >= 8 [pixels]")
        for name in ("min_points", "max_lift_points", "max_points"):
            if getattr(self, name) < 1:
                raise ValueError(f"association.{name}={getattr(self, name)} must be >= 1")
        for name in ("depth_margin", "match_margin", "match_distance", "voxel"):
            if getattr(self, name) < 0 or (name == "voxel" and self.voxel == 0):
                raise ValueError(f"association.{name}={getattr(self, name)} must be > 0 [m]")


def lift_mask(
    mask: np.ndarray, obs: Observation, config: AssociationConfig, has_depth: np.ndarray | None = None
) -> np.ndarray | None:
    """World points (N, 3) of a detection mask [m], or None when too few pixels have depth (``has_depth``: the
    frame's ``obs.depth > 0`` when the caller has it, for all of a frame's detections)."""
    rows, cols = np.nonzero(mask & (obs.depth > 0 if has_depth is None else has_depth))
    if rows.size < config.min_points:
        return None
    if rows.size > config.max_lift_points:
        pick = np.linspace(0, rows.size - 1, config.max_lift_points).astype(np.int64)
        rows, cols = rows[pick], cols[pick]
    depth = obs.depth[rows, cols]
    low, high = depth_percentiles(depth)
    keep = (depth >= low - config.depth_margin) & (depth <= high + config.depth_margin)
    return depth_points(obs.depth, obs.intrinsics, rows[keep], cols[keep], obs.pose)[2]


def depth_percentiles(depth: np.ndarray) -> tuple[np.float64, np.float64]:
    """``np.percentile(depth, [10, 90])`` (its default linear method), compiled for a float32 vector: the same
    order statistics and numpy's interpolation step for step (:func:`depth_percentiles_reference`). numpy
    float64 scalars, as numpy gives them: compared with the float32 depths they promote them to float64 (a
    Python float would be rounded to float32 instead)."""
    if not fast_paths.ENABLED or depth.dtype != np.float32 or depth.ndim != 1 or depth.size == 0:
        return depth_percentiles_reference(depth)
    low, high = _percentiles_kernel(np.ascontiguousarray(depth), 0.1, 0.9)
    return np.float64(low), np.float64(high)


def depth_percentiles_reference(depth: np.ndarray) -> tuple[np.float64, np.float64]:
    low, high = np.percentile(depth, [10, 90])
    return low, high


@numba.njit(cache=True)
def _quantile_linear(ordered: np.ndarray, q: float) -> float:
    """numpy's ``_quantile`` (method ``linear``) of a sorted float32 vector without NaN: virtual index
    ``(n - 1) q``, its neighbours (both the last value above the end; the index there counts as -1 for gamma)
    and ``_lerp``'s two formulas (float32 difference, float64 weights)."""
    n = ordered.shape[0]
    virtual = (n - 1) * q
    previous = np.floor(virtual)
    if virtual >= n - 1:
        i0, i1, previous = n - 1, n - 1, -1.0
    elif virtual < 0:
        i0, i1, previous = 0, 0, 0.0
    else:
        i0 = int(previous)
        i1 = i0 + 1
    gamma = virtual - previous
    a, b = ordered[i0], ordered[i1]
    diff = b - a  # float32, as numpy subtracts the two float32 values
    if gamma >= 0.5:
        return np.float64(b) - np.float64(diff) * (1 - gamma)
    return np.float64(a) + np.float64(diff) * gamma


@numba.njit(cache=True)
def _percentiles_kernel(values: np.ndarray, q_low: float, q_high: float) -> tuple[float, float]:
    ordered = np.sort(values)
    if np.isnan(ordered[-1]):  # numpy: NaN for every quantile
        return np.nan, np.nan
    return _quantile_linear(ordered, q_low), _quantile_linear(ordered, q_high)


def voxel_sample(points: np.ndarray, voxel: float, max_points: int) -> np.ndarray:
    """One point per occupied voxel of size ``voxel`` [m] (the first one), at most ``max_points``.

    Compiled for (N, 3) float32 or float64 points: the voxel keys in the points' own precision as numpy
    divides them, the first point of each voxel by a hash set in one pass (:func:`voxel_sample_reference`
    sorts with ``np.unique``); the reference where a scaled coordinate is not finite or too large for an int64
    key.
    """
    if (
        fast_paths.ENABLED and points.ndim == 2 and points.shape[0] > 0 and points.shape[1] == 3
        and points.dtype in (np.float32, np.float64)
    ):
        points = np.ascontiguousarray(points)
        first = _first_of_each_voxel(points, points.dtype.type(voxel))
        if first is not None:
            return _at_most(points[first], max_points)
    return voxel_sample_reference(points, voxel, max_points)


def voxel_sample_reference(points: np.ndarray, voxel: float, max_points: int) -> np.ndarray:
    """:func:`voxel_sample` with numpy's ``unique``."""
    keys = np.floor(points / voxel).astype(np.int64)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]  # one integer per voxel: a 1D unique
    _, first = np.unique(flat, return_index=True)
    return _at_most(points[np.sort(first)], max_points)


def _at_most(sample: np.ndarray, max_points: int) -> np.ndarray:
    """``sample``, or ``max_points`` of its points evenly spread over it."""
    if len(sample) > max_points:
        sample = sample[np.linspace(0, len(sample) - 1, max_points).astype(np.int64)]
    return sample


_LARGEST_KEY = 2.0**62
"""[voxels] a scaled coordinate at or beyond this has no exact int64 key: the kernel leaves it to numpy."""


@numba.njit(cache=True)
def _first_of_each_voxel(points: np.ndarray, voxel: float) -> np.ndarray | None:
    """Indices (ascending) of the first point of each occupied voxel, or None when a coordinate divided by
    ``voxel`` (in the points' dtype, as numpy divides) is not finite or lies beyond :data:`_LARGEST_KEY`.

    The voxels are the reference's integers (its wraparound too), looked up in an open-addressing hash set
    in point order: one pass, no sort.
    """
    n = points.shape[0]
    keys = np.empty((n, 3), np.int64)
    for i in range(n):
        for j in range(3):
            scaled = np.floor(points[i, j] / voxel)
            if not abs(scaled) < _LARGEST_KEY:  # NaN too
                return None
            keys[i, j] = np.int64(scaled)
    low0, low1, low2 = keys[:, 0].min(), keys[:, 1].min(), keys[:, 2].min()
    span1, span2 = keys[:, 1].max() - low1 + 1, keys[:, 2].max() - low2 + 1
    bits = 1
    while (1 << bits) < 2 * n:
        bits += 1
    mask = (1 << bits) - 1
    slots = np.empty(1 << bits, np.int64)
    taken = np.zeros(1 << bits, np.bool_)
    first = np.empty(n, np.int64)
    count = 0
    for i in range(n):
        flat = ((keys[i, 0] - low0) * span1 + (keys[i, 1] - low1)) * span2 + (keys[i, 2] - low2)
        slot = np.int64((np.uint64(flat) * np.uint64(0x9E3779B97F4A7C15)) >> np.uint64(64 - bits))
        while taken[slot] and slots[slot] != flat:
            slot = (slot + 1) & mask
        if not taken[slot]:
            taken[slot], slots[slot] = True, flat
            first[count] = i
            count += 1
    return first[:count].copy()


def mask_box(mask: np.ndarray) -> tuple[int, int, int, int]:
    """The bounding box ``(row0, col0, row1, col1)`` of a mask's pixels [pixels], end exclusive."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    return int(rows[0]), int(cols[0]), int(rows[-1]) + 1, int(cols[-1]) + 1


def crop_image(rgb: np.ndarray, box: tuple[int, int, int, int], size: int) -> np.ndarray:
    """The square crop around ``box`` (its longer side, a tenth more), resized to ``size`` x ``size``."""
    from PIL import Image

    r0, c0, r1, c1 = box
    half = int(np.ceil(max(r1 - r0, c1 - c0) * 0.55))
    cr, cc = (r0 + r1) // 2, (c0 + c1) // 2
    rows = slice(max(cr - half, 0), min(cr + half, rgb.shape[0]))
    cols = slice(max(cc - half, 0), min(cc + half, rgb.shape[1]))
    patch = np.ascontiguousarray(rgb[rows, cols])
    return np.asarray(Image.fromarray(patch).resize((size, size), Image.Resampling.BILINEAR))


def keep_best(kept: list, item, confidence: float, limit: int) -> None:
    """Insert ``(confidence, item)`` into ``kept`` (most confident first), keeping at most ``limit``."""
    kept.append((confidence, item))
    kept.sort(key=lambda pair: -pair[0])
    del kept[limit:]


def boxes_overlap(min_a: np.ndarray, max_a: np.ndarray, min_b: np.ndarray, max_b: np.ndarray, margin: float) -> bool:
    return bool(np.all(min_a - margin <= max_b) and np.all(min_b - margin <= max_a))


class ObjectMap:
    """The object level of the scene graph.

    Attributes:
        nodes: node id -> :class:`ObjectNode` (ids are never reused within an episode).
        points: node id -> (N, 3) voxel sample of the node's world points [m].
        version: increments whenever a node is added or changed.
    """

    def __init__(self, config: AssociationConfig | None = None):
        self.config = config or AssociationConfig()
        self.nodes: dict[int, ObjectNode] = {}
        self.points: dict[int, np.ndarray] = {}
        self._crops: dict[int, list[tuple[float, np.ndarray]]] = {}
        self._frames: dict[int, list[tuple[float, EvidenceFrame]]] = {}
        self.version = 0
        self._next_id = 0

    def crops_of(self, node_id: int) -> tuple[np.ndarray, ...]:
        """The node's kept image crops, most confident first (empty unless ``crops_per_node`` > 0)."""
        return tuple(crop for _, crop in self._crops.get(node_id, []))

    def evidence_of(self, node_id: int) -> tuple[EvidenceFrame, ...]:
        """The node's kept evidence frames, most confident first (empty unless ``evidence_frames`` > 0)."""
        return tuple(frame for _, frame in self._frames.get(node_id, []))

    def keep_images(self, node: ObjectNode, detection: Detection, obs: Observation) -> None:
        """Keep the detection's crop and, for goal categories, its frame, when the config asks for them."""
        config = self.config
        if not (config.crops_per_node or config.evidence_frames) or not detection.mask.any():
            return
        box = mask_box(detection.mask)
        confidence = float(detection.confidence)
        if config.crops_per_node:
            crops = self._crops.setdefault(node.node_id, [])
            keep_best(crops, crop_image(obs.rgb, box, config.crop_size), confidence, config.crops_per_node)
        if config.evidence_frames and node.category in config.evidence_categories:
            frames = self._frames.setdefault(node.node_id, [])
            frame = EvidenceFrame(obs.step, obs.rgb.copy(), box, confidence)
            keep_best(frames, frame, confidence, config.evidence_frames)

    def nodes_of(self, category: str, floor: int | None = None) -> list[ObjectNode]:
        """Nodes of ``category`` (on ``floor`` when given)."""
        return [n for n in self.nodes.values() if n.category == category and (floor is None or n.floor == floor)]

    def match_node(self, category: str, floor: int, points: np.ndarray) -> ObjectNode | None:
        """The nearest same-category node on ``floor`` that overlaps or is close to ``points``."""
        low, high, centre = points.min(axis=0), points.max(axis=0), points.mean(axis=0)
        best, best_distance = None, np.inf
        for node in self.nodes_of(category, floor):
            distance = float(portable.norm(node.center - centre))
            overlaps = boxes_overlap(low, high, node.extent_min, node.extent_max, self.config.match_margin)
            if (overlaps or distance < self.config.match_distance) and distance < best_distance:
                best, best_distance = node, distance
        return best

    def new_node(self, detection: Detection, points: np.ndarray, obs: Observation, floor: int) -> ObjectNode:
        return self.add_node(detection.category, points, detection.confidence, obs.step, floor, viewpoint_of(obs))

    def add_node(
        self,
        category: str,
        points: np.ndarray,
        confidence: float,
        step: int,
        floor: int,
        viewpoint: tuple[int, int] = (0, 0),
    ) -> ObjectNode:
        """A new node from its first points (N, 3) [m] and detection ``confidence``, seen at ``step`` (the caller
        bumps ``version`` once for all its changes)."""
        sample = voxel_sample(points, self.config.voxel, self.config.max_points)
        node = ObjectNode(
            node_id=self._next_id,
            category=category,
            center=sample.mean(axis=0).astype(np.float64),
            extent_min=sample.min(axis=0).astype(np.float64),
            extent_max=sample.max(axis=0).astype(np.float64),
            confidence=float(confidence),
            num_detections=1,
            frames=[step],
            frame_scores={step: float(confidence)},
            floor=floor,
            viewpoints={viewpoint},
        )
        self._next_id += 1
        self.nodes[node.node_id] = node
        self.points[node.node_id] = sample
        return node

    def merge_into_node(self, node: ObjectNode, detection: Detection, points: np.ndarray, obs: Observation) -> None:
        step = obs.step
        sample = voxel_sample(
            np.concatenate([self.points[node.node_id], points]), self.config.voxel, self.config.max_points
        )
        self.points[node.node_id] = sample
        node.center = sample.mean(axis=0).astype(np.float64)
        node.extent_min = sample.min(axis=0).astype(np.float64)
        node.extent_max = sample.max(axis=0).astype(np.float64)
        node.confidence += float(detection.confidence)
        node.num_detections += 1
        if step not in node.frame_scores:
            node.frames.append(step)
        node.frame_scores[step] = max(node.frame_scores.get(step, 0.0), float(detection.confidence))
        node.viewpoints.add(viewpoint_of(obs))

    def update(self, detections: list[Detection], obs: Observation, floor: int) -> list[int]:
        """Associate a frame's detections; return the ids of the nodes added or changed."""
        changed = []
        has_depth = obs.depth > 0 if detections else None
        for detection in detections:
            points = lift_mask(detection.mask, obs, self.config, has_depth)
            if points is None:
                continue
            node = self.match_node(detection.category, floor, points)
            if node is None:
                node = self.new_node(detection, points, obs, floor)
            else:
                self.merge_into_node(node, detection, points, obs)
            self.keep_images(node, detection, obs)
            changed.append(node.node_id)
        if changed:
            self.version += 1
        return changed
