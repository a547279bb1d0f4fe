"""Is the agent getting anywhere? Stuck detection, and the agent's own diagnosis of a failed episode.

- :class:`StuckMonitor`: the agent is stuck when its displacement over the last ``window`` steps is below
  ``distance``; each detection is one stuck spell (the window restarts after it).
- :func:`diagnose_failure`: the agent's best guess of why the episode fails, should the env judge it so
  (one of :data:`FAILURE_REASONS`); the ``failure_diagnosis`` measure corrects it with the env's verdict.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from sgnav import portable

FAILURE_REASONS = (
    "target_never_seen",
    "false_positive_stop",
    "stuck",
    "stair_failure",
    "step_budget",
    "explored_all",
)
"""The agent's diagnoses: stopped at an accepted goal object that was not one (``false_positive_stop``), no
goal-category node ever accepted (``target_never_seen``), candidates seen but nothing reachable left to
explore on any floor (``explored_all``), the budget ran out on the stairs or a stair attempt failed
(``stair_failure``), the agent had stopped moving at the end (``stuck``), the budget ran out while still
exploring or approaching (``step_budget``; the row's ``stuck_events`` counts its stuck spells)."""


@dataclass
class StuckConfig:
    """``agent.stuck``: the agent is stuck when it moved less than ``distance`` [m] over ``window`` [steps]."""

    window: int = 40
    distance: float = 0.3

    def __post_init__(self) -> None:
        if self.window < 1:
            raise ValueError(f"stuck.window={self.window} must be >= 1 [steps]")
        if self.distance < 0:
            raise ValueError(f"stuck.distance={self.distance} must be >= 0 [m]")


class StuckMonitor:
    """Positions of the last ``window`` steps, and the count of stuck spells."""

    def __init__(self, config: StuckConfig) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        self.positions: deque[tuple[float, float, float]] = deque(maxlen=self.config.window)
        self.spells = 0

    def record(self, position: tuple[float, float, float]) -> None:
        self.positions.append(position)

    def is_stuck(self) -> bool:
        """The last ``window`` positions span less than ``distance`` [m]."""
        if len(self.positions) < self.config.window:
            return False
        first, last = np.array(self.positions[0]), np.array(self.positions[-1])
        return float(portable.norm(last - first)) < self.config.distance

    def check(self) -> bool:
        """After a planned action: a stuck spell starts now (counted; the window restarts), or not."""
        if not self.is_stuck():
            return False
        self.spells += 1
        self.positions.clear()
        return True


def diagnose_failure(
    stop_reason: str, target_seen: bool, stair_failures: int, climbing: bool, stuck_now: bool
) -> str:
    """The agent's diagnosis (see :data:`FAILURE_REASONS`).

    Args:
        stop_reason: why the agent stopped (``target``, ``explored_all``), empty when it did not.
        target_seen: a goal-category node was ever a candidate.
        stair_failures: failed stair attempts.
        climbing: a stair attempt was in its climbing stage at the end.
        stuck_now: the agent was stuck at the end (earlier spells it got out of are not the cause).
    """
    if stop_reason == "target":
        return "false_positive_stop"
    if stop_reason == "explored_all":
        if not target_seen:
            return "stair_failure" if stair_failures else "target_never_seen"
        return "explored_all"
    if stair_failures or climbing:
        return "stair_failure"
    if stuck_now:
        return "stuck"
    return "step_budget" if target_seen else "target_never_seen"
