"""Fusion ``nearest``: the vanilla baseline's greedy choice, the frontier with the smallest geodesic distance.

This is row a) of the paper's module ablation (geometric only, no gains); the gain-based fallback fusion of
the full method registers next to it under another name.
"""

from __future__ import annotations

from dataclasses import dataclass

from sgnav import ComponentSpec, hookimpl
from sgnav.frontiers import Frontier


@dataclass
class NearestFusionConfig:
    """``nearest`` has no parameters."""


class NearestFusion:
    def choose(self, frontiers: list[Frontier]) -> Frontier | None:
        """The frontier with the smallest geodesic distance [m], None when there is none."""
        return min(frontiers, key=lambda f: f.distance, default=None)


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
