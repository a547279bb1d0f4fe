"""Fusion ``nearest``: the vanilla baseline's greedy choice, the frontier with the smallest geodesic distance.

This is row a) of the paper's module ablation (geometric only, no gains); the gain-based fallback fusion of
the full method registers next to it under another name.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from sgnav import ComponentSpec, hookimpl
from sgnav.interfaces import FrontierCandidate


@dataclass
class NearestFusionConfig:
    """``nearest`` has no parameters."""


class NearestFusion:
    uses_gains: frozenset[str] = frozenset()

    def choose(self, candidates: Sequence[FrontierCandidate]) -> int | None:
        """The candidate with the smallest geodesic distance [m] (the first of equals), None when there is none."""
        return min(range(len(candidates)), key=lambda i: candidates[i].distance, default=None)


def build(config: NearestFusionConfig, ctx) -> NearestFusion:
    return NearestFusion()


@hookimpl
def sgnav_register_components():
    return [
        ComponentSpec(
            kind="fusion",
            name="nearest",
            factory=build,
            schema=NearestFusionConfig,
            description="greedy nearest frontier by geodesic distance (paper ablation a, vanilla baseline)",
        )
    ]
