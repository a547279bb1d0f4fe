"""A bounded store of RGB frames for frame-based captioners (CLIP): the region's top frames by member confidence.

The paper scores each image by the detection confidence of the region's objects seen in it and captions the
top three. Keeping every frame of an episode is not affordable (500 x 640 x 480 x 3 bytes), so the store keeps
downscaled copies and, once over ``max_frames``, keeps first each region's top frames, then each lone object's,
then the frames with the highest summed confidence.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from PIL import Image

from sgnav.types import ObjectNode


def frame_scores_of(members: Iterable[ObjectNode]) -> dict[int, float]:
    """Step -> summed detection confidence of ``members`` in that frame."""
    summed: dict[int, float] = {}
    for node in members:
        for step, score in node.frame_scores.items():
            summed[step] = summed.get(step, 0.0) + score
    return summed


class FrameStore:
    """Frames by step, at most ``max_frames``, each downscaled so its short side is ``frame_size`` [pixels]."""

    def __init__(self, max_frames: int, frame_size: int) -> None:
        self.max_frames = max_frames
        self.frame_size = frame_size
        self._frames: dict[int, np.ndarray] = {}

    def __len__(self) -> int:
        return len(self._frames)

    def __contains__(self, step: int) -> bool:
        return step in self._frames

    def add(self, step: int, rgb: np.ndarray) -> None:
        height, width = rgb.shape[:2]
        factor = self.frame_size / min(height, width)
        if factor < 1.0:
            size = (max(1, round(width * factor)), max(1, round(height * factor)))
            rgb = np.asarray(Image.fromarray(rgb).resize(size, Image.Resampling.BILINEAR))
        self._frames[step] = np.ascontiguousarray(rgb, dtype=np.uint8)

    def top_frames(self, members: Sequence[ObjectNode], k: int) -> list[int]:
        """Steps of the ``k`` stored frames with the highest summed member confidence (ties: later first)."""
        summed = frame_scores_of(members)
        stored = [step for step in summed if step in self._frames]
        return sorted(stored, key=lambda step: (-summed[step], -step))[:k]

    def frames(self, steps: Iterable[int]) -> list[np.ndarray]:
        return [self._frames[step] for step in steps if step in self._frames]

    def prune(self, groups: Sequence[Sequence[ObjectNode]], k: int) -> None:
        """Evict down to ``max_frames``: each group's top-``k`` first, then by confidence summed over all groups."""
        if len(self._frames) <= self.max_frames:
            return
        keep: dict[int, None] = {}  # insertion-ordered set
        for group in groups:
            keep.update(dict.fromkeys(self.top_frames(group, k)))
        summed = frame_scores_of(node for group in groups for node in group)
        rest = sorted(self._frames, key=lambda step: (-summed.get(step, 0.0), -step))
        keep.update(dict.fromkeys(rest))
        kept = set(list(keep)[: self.max_frames])
        self._frames = {step: frame for step, frame in self._frames.items() if step in kept}
