"""The spin policy: a full circle of turns at the start of an episode and on arrival on a new floor."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sgnav.decision.situation import NavGoal, Situation
from sgnav.types import Action, EpisodeInfo


@dataclass
class SpinConfig:
    """``agent.spin``: ``enabled`` turns a full circle (360 / the env's turn angle turns) at the start and on
    arrival on a new floor, so the first decisions see all around."""

    enabled: bool = True


class SpinPolicy:
    """Turns left until a circle is complete (see :class:`SpinConfig`)."""

    name: str = "spin"
    timing_module: str | None = None

    def __init__(self, config: SpinConfig, turns_per_circle: int) -> None:
        self.config = config
        self.turns_per_circle = turns_per_circle
        self.turns_left = 0

    def reset(self, episode: EpisodeInfo) -> None:
        self.restart()

    def restart(self) -> None:
        """Spin a full circle again from the next goal on (arrival on a new floor)."""
        self.turns_left = self.turns_per_circle if self.config.enabled else 0

    def propose(self, situation: Situation) -> NavGoal | None:
        return NavGoal(self.name, action=Action.TURN_LEFT) if self.turns_left > 0 else None

    def on_unreachable(self, goal: NavGoal, situation: Situation) -> None:
        """A turn is always possible."""

    def on_progress(self, goal: NavGoal, situation: Situation) -> None:
        self.turns_left -= 1

    def columns(self) -> dict[str, Any]:
        return {}
