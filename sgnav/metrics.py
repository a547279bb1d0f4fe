"""Episode metrics with the habitat-lab definitions.

SPL (Anderson et al. 2018, habitat-lab ``SPL``): ``S * d0 / max(d0, P)``; SoftSPL (habitat-lab ``SoftSPL``):
``max(0, 1 - dT / d0) * d0 / max(d0, P)``; ``d0`` the geodesic distance from the start to the nearest goal view
point [m], ``dT`` the same at the end [m], ``P`` the path length actually walked [m].
"""

from __future__ import annotations


def spl(success: bool, geodesic_start: float, path_length: float) -> float:
    """Success weighted by path length, ``S * d0 / max(d0, P)`` (habitat-lab ``SPL``); ``d0``, ``P`` [m]."""
    if not success:
        return 0.0
    return float(geodesic_start / max(geodesic_start, path_length, 1e-9))


def soft_spl(distance_to_goal: float, geodesic_start: float, path_length: float) -> float:
    """Progress weighted by path length, ``max(0, 1 - dT / d0) * d0 / max(d0, P)`` (habitat-lab ``SoftSPL``) [m]."""
    if geodesic_start <= 0:
        return 1.0 if distance_to_goal <= 0 else 0.0
    progress = max(0.0, 1.0 - distance_to_goal / geodesic_start)
    return float(progress * geodesic_start / max(geodesic_start, path_length))
