"""Predictor ``none``: imagines nothing, so exploration relies on observed space only.

The VLM predictor of the full method registers next to it under another name.
"""

from __future__ import annotations

from dataclasses import dataclass

from sgnav import ComponentSpec, hookimpl
from sgnav.interfaces import PredictedRegion, PredictionRequest
from sgnav.types import EpisodeInfo


@dataclass
class NoPredictorConfig:
    """``none`` has no parameters."""


class NoPrediction:
    def reset(self, episode: EpisodeInfo) -> None:
        """Nothing to forget."""

    def predict(self, request: PredictionRequest) -> list[PredictedRegion]:
        return []


def build(config: NoPredictorConfig, ctx) -> NoPrediction:
    return NoPrediction()


@hookimpl
def sgnav_register_components():
    return [
        ComponentSpec(
            kind="predictor",
            name="none",
            factory=build,
            schema=NoPredictorConfig,
            description="no imagination: predicts nothing",
        )
    ]
