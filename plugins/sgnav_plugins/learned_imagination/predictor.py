"""``predictor=learned``: each unknown region's room type and objects from a model trained on train houses.

Per round: the request as a record (:func:`.features.request_record`), the per-region features, the model's
room-type distribution (the caption: its top two, renormalised to sum to 1, as the paper's predictor answers)
and object probabilities (the ``objects`` most likely, each with its probability as confidence and its
correlation with the target). It reads the request only: what it imagines goes to the world model's predictions,
never to the observed graph or the maps. Fast (a few milliseconds a round), so it runs in the step.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sgnav.interfaces import PredictedRegion, PredictionRequest
from sgnav.scene_graph.nodes import PredictedObject
from sgnav.scoring import cooccurrence_relevance
from sgnav.types import REGION_TYPES, EpisodeInfo

from .features import OBJECT_LABELS, record_features, request_record


@dataclass
class LearnedPredictorConfig:
    """``predictor=learned``.

    Attributes:
        checkpoint: the model file (``sgnav imagination-train --out``); empty: the checkpoint shipped in the
            package (``sgnav_plugins/data/imagination_learned.pt``).
        objects: objects imagined per region, most likely first.
        min_object_confidence: objects less likely than this are left out.
    """

    checkpoint: str = ""
    objects: int = 3
    min_object_confidence: float = 0.05

    def __post_init__(self) -> None:
        if self.objects < 0:
            raise ValueError(f"objects={self.objects} must be >= 0")
        if not 0.0 <= self.min_object_confidence <= 1.0:
            raise ValueError(f"min_object_confidence={self.min_object_confidence} must be in [0, 1]")


class LearnedPredictor:
    imagines = True
    slow = False

    def __init__(self, config: LearnedPredictorConfig, loaded: Any) -> None:
        self.config = config
        self.loaded = loaded

    def reset(self, episode: EpisodeInfo) -> None:
        """Stateless."""

    def predict(self, request: PredictionRequest) -> list[PredictedRegion]:
        if not request.unknown_regions:
            return []
        record = request_record(request)
        rooms, objects = self.loaded.predict(record_features(record))
        out = []
        for region, room_p, object_p in zip(request.unknown_regions, rooms, objects):
            order = sorted(range(len(REGION_TYPES)), key=lambda i: (-room_p[i], i))[:2]
            total = float(sum(room_p[i] for i in order))
            caption = {REGION_TYPES[i]: float(room_p[i]) / total for i in order}
            center = np.array(region.center, dtype=np.float64)
            ranked = sorted(range(len(OBJECT_LABELS)), key=lambda j: (-object_p[j], j))
            imagined = tuple(
                PredictedObject(OBJECT_LABELS[j], center, float(object_p[j]),
                                cooccurrence_relevance(OBJECT_LABELS[j], request.target))
                for j in ranked[: self.config.objects] if object_p[j] >= self.config.min_object_confidence
            )
            best = REGION_TYPES[order[0]]
            names = ", ".join(next(iter(n.caption), "unknown") for n in region.nearby) or "nothing observed"
            out.append(PredictedRegion(f"pred_{region.region_id}", request.floor, caption, center,
                                       f"learned from train houses: a {best} next to {names}", imagined))
        return out


def agent_map_resolution(ctx: Any) -> float | None:
    """The agent's map cell size [m] (``agent.mapping.resolution``), None where the config has none."""
    mapping = ((getattr(ctx, "config", None) or {}).get("agent") or {}).get("mapping") or {}
    value = mapping.get("resolution") if isinstance(mapping, dict) else None
    return float(value) if isinstance(value, int | float) else None


def build_learned(config: LearnedPredictorConfig, ctx: Any) -> LearnedPredictor:
    from .model import SHIPPED_CHECKPOINT, load_checkpoint

    path = Path(config.checkpoint) if config.checkpoint else SHIPPED_CHECKPOINT
    return LearnedPredictor(config, load_checkpoint(path, agent_map_resolution(ctx)))
