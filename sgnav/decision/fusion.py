"""Fusion rules: which frontier, from its exploitation gain ``S_s``, exploration gain ``S_g`` and distance ``d``.

- ``fallback_choice`` (the paper's threshold fusion, lambda = 0.3): ``global`` (the appendix and the authors'
  code): if the best ``S_s`` over all frontiers exceeds lambda, take the argmax of ``S_s``, else the argmax of
  ``S_g``; ``per_frontier`` (the main text's equation): the argmax over ``k`` of ``S_s(k)`` where it exceeds
  lambda and ``S_g(k)`` elsewhere.
- ``weighted_utility``: ``w_s S_s + w_g S_g + w_d (1 - d / d_max)``.
- ``best_index``: the argmax of a utility, ties to the nearest frontier.
- ``keep_pursued``: the frontier already pursued stays chosen unless another beats it by ``margin`` (no
  oscillation between two frontiers of nearly equal worth).

Gains are in [0, 1], distances in metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from sgnav.interfaces import FrontierCandidate

FallbackMode = Literal["global", "per_frontier"]
Basis = Literal["exploitation", "exploration"]


def best_index(utility: np.ndarray, distance: np.ndarray) -> int:
    """The argmax of ``utility``; among equal utilities the nearest (smallest ``distance`` [m])."""
    best = np.flatnonzero(utility >= utility.max() - 1e-12)
    return int(best[np.argmin(distance[best])])


def fallback_choice(
    exploitation: np.ndarray, exploration: np.ndarray, distance: np.ndarray, threshold: float, mode: FallbackMode
) -> tuple[np.ndarray, Basis]:
    """The utility the fallback ranks frontiers by, and whether it is the exploitation or exploration branch.

    ``per_frontier`` mixes the two gains in one ranking; its basis is that of the best frontier.
    """
    if mode == "global":
        if exploitation.max() > threshold:
            return exploitation, "exploitation"
        return exploration, "exploration"
    utility = np.where(exploitation > threshold, exploitation, exploration)
    chosen = best_index(utility, distance)
    return utility, "exploitation" if exploitation[chosen] > threshold else "exploration"


def weighted_utility(
    exploitation: np.ndarray, exploration: np.ndarray, distance: np.ndarray, w_s: float, w_g: float, w_d: float,
    d_max: float,
) -> np.ndarray:
    """``w_s S_s + w_g S_g + w_d (1 - d / d_max)``, the distance term clipped at 0 beyond ``d_max`` [m]."""
    closeness = np.clip(1.0 - distance / d_max, 0.0, 1.0)
    return w_s * exploitation + w_g * exploration + w_d * closeness


def keep_pursued(utility: np.ndarray, distance: np.ndarray, pursued: np.ndarray, margin: float) -> int:
    """:func:`best_index`, unless a pursued frontier's utility is within ``margin`` of the best: that one."""
    best = best_index(utility, distance)
    if margin > 0 and pursued.any():
        current = int(np.flatnonzero(pursued)[0])
        if utility[current] >= utility[best] - margin:
            return current
    return best


def candidate_arrays(candidates: Sequence[FrontierCandidate]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(exploitation, exploration, distance, pursued) of the candidates; gains not computed read as 0."""
    exploitation = np.array([c.exploitation_gain or 0.0 for c in candidates], dtype=np.float64)
    exploration = np.array([c.exploration_gain or 0.0 for c in candidates], dtype=np.float64)
    distance = np.array([c.distance for c in candidates], dtype=np.float64)
    pursued = np.array([c.pursued for c in candidates], dtype=bool)
    return exploitation, exploration, distance, pursued
