"""Fusion plugins: choose the frontier to explore from its gains (rules in :mod:`sgnav.decision.fusion`).

- ``nearest``: the vanilla baseline's greedy choice, the smallest geodesic distance (ablation row a).
- ``fallback``: the paper's threshold fusion (lambda = 0.3), ``mode: global`` (the appendix, the authors'
  code; default) or ``per_frontier`` (the main text's equation).
- ``exploit``: the argmax of the exploitation gain alone (ablation rows b, c).
- ``explore``: the argmax of the exploration gain alone.
- ``weighted``: ``w_s S_s + w_g S_g + w_d (1 - d / d_max)``.

The gain-based fusions keep the frontier already pursued unless another beats it by ``keep_margin`` (0: never
keep). Each counts its decisions per episode by what decided them (``n_fusion_exploitation``,
``n_fusion_exploration``, ...), so a run shows the share of decisions each gain took.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from sgnav import ComponentSpec, hookimpl
from sgnav.decision.fusion import (
    FallbackMode,
    candidate_arrays,
    fallback_choice,
    keep_pursued,
    weighted_utility,
)
from sgnav.interfaces import FrontierCandidate

BOTH_GAINS = frozenset({"exploitation", "exploration"})


@dataclass
class NearestFusionConfig:
    """``nearest`` has no parameters."""


class NearestFusion:
    uses_gains: frozenset[str] = frozenset()

    def choose(self, candidates: Sequence[FrontierCandidate]) -> int | None:
        """The candidate with the smallest geodesic distance [m] (the first of equals), None when there is none."""
        return min(range(len(candidates)), key=lambda i: candidates[i].distance, default=None)


def check_margin(keep_margin: float) -> None:
    if keep_margin < 0:
        raise ValueError(f"keep_margin={keep_margin} must be >= 0 (0: never keep the pursued frontier)")


class GainFusion(ABC):
    """A fusion that ranks candidates by a utility of their gains and counts what decided each choice."""

    uses_gains: frozenset[str] = BOTH_GAINS

    def __init__(self, keep_margin: float, telemetry: Any) -> None:
        self.keep_margin = keep_margin
        self.telemetry = telemetry

    @abstractmethod
    def utility(self, exploitation: np.ndarray, exploration: np.ndarray, distance: np.ndarray) -> tuple[np.ndarray, str]:
        """The utility ranking the candidates, and what decided it (``exploitation``, ``exploration``, ...)."""

    def choose(self, candidates: Sequence[FrontierCandidate]) -> int | None:
        if not candidates:
            return None
        exploitation, exploration, distance, pursued = candidate_arrays(candidates)
        utility, basis = self.utility(exploitation, exploration, distance)
        self.telemetry.count(f"fusion_{basis}")
        return keep_pursued(utility, distance, pursued, self.keep_margin)


@dataclass
class FallbackFusionConfig:
    """``threshold``: lambda; ``mode``: ``global`` or ``per_frontier``; ``keep_margin``: see the module."""

    threshold: float = 0.3
    mode: Literal["global", "per_frontier"] = "global"
    keep_margin: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.threshold <= 1.0:
            raise ValueError(f"threshold={self.threshold} must be in [0, 1] (gains are in [0, 1])")
        check_margin(self.keep_margin)


class FallbackFusion(GainFusion):
    def __init__(self, config: FallbackFusionConfig, telemetry: Any) -> None:
        super().__init__(config.keep_margin, telemetry)
        self.threshold = config.threshold
        self.mode: FallbackMode = config.mode

    def utility(self, exploitation, exploration, distance):
        return fallback_choice(exploitation, exploration, distance, self.threshold, self.mode)


@dataclass
class SingleGainFusionConfig:
    """``keep_margin``: see the module docstring."""

    keep_margin: float = 0.0

    def __post_init__(self) -> None:
        check_margin(self.keep_margin)


class ExploitFusion(GainFusion):
    uses_gains = frozenset({"exploitation"})

    def utility(self, exploitation, exploration, distance):
        return exploitation, "exploitation"


class ExploreFusion(GainFusion):
    uses_gains = frozenset({"exploration"})

    def utility(self, exploitation, exploration, distance):
        return exploration, "exploration"


@dataclass
class WeightedFusionConfig:
    """Weights of the exploitation gain, exploration gain and closeness ``1 - d / d_max`` (``d_max`` [m])."""

    w_s: float = 0.5
    w_g: float = 0.3
    w_d: float = 0.2
    d_max: float = 20.0
    keep_margin: float = 0.0

    def __post_init__(self) -> None:
        if min(self.w_s, self.w_g, self.w_d) < 0 or self.w_s + self.w_g + self.w_d == 0:
            raise ValueError(f"weights w_s={self.w_s}, w_g={self.w_g}, w_d={self.w_d} must be >= 0, not all 0")
        if self.d_max <= 0:
            raise ValueError(f"d_max={self.d_max} must be > 0 [m]")
        check_margin(self.keep_margin)


class WeightedFusion(GainFusion):
    def __init__(self, config: WeightedFusionConfig, telemetry: Any) -> None:
        super().__init__(config.keep_margin, telemetry)
        self.config = config
        self.uses_gains = frozenset(
            gain for gain, weight in (("exploitation", config.w_s), ("exploration", config.w_g)) if weight > 0
        )

    def utility(self, exploitation, exploration, distance):
        c = self.config
        return weighted_utility(exploitation, exploration, distance, c.w_s, c.w_g, c.w_d, c.d_max), "weighted"


@hookimpl
def sgnav_register_components():
    return [
        ComponentSpec("fusion", "nearest", lambda c, ctx: NearestFusion(), NearestFusionConfig,
                      description="greedy nearest frontier by geodesic distance (paper ablation a, vanilla baseline)"),
        ComponentSpec("fusion", "fallback", lambda c, ctx: FallbackFusion(c, ctx.telemetry), FallbackFusionConfig,
                      description="threshold fusion: exploitation argmax above lambda, else exploration (paper)"),
        ComponentSpec("fusion", "exploit", lambda c, ctx: ExploitFusion(c.keep_margin, ctx.telemetry),
                      SingleGainFusionConfig, description="argmax of the exploitation gain (ablation rows b, c)"),
        ComponentSpec("fusion", "explore", lambda c, ctx: ExploreFusion(c.keep_margin, ctx.telemetry),
                      SingleGainFusionConfig, description="argmax of the exploration gain"),
        ComponentSpec("fusion", "weighted", lambda c, ctx: WeightedFusion(c, ctx.telemetry), WeightedFusionConfig,
                      description="weighted sum of the gains and closeness"),
    ]
