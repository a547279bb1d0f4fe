"""A third-party measure as a test plugin: how the agent turned. Load with SGNAV_PLUGINS=tests.plugins.measure_probe.

``turn_probe`` adds two columns: ``probe_spin_turns`` (the TURN_LEFT actions before the first other action:
the initial spin) and ``probe_turn_deg`` (the distinct yaw changes of single turns [deg]), and the summary
``probe_mean_spin_turns``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sgnav import ComponentSpec, hookimpl
from sgnav.interfaces import EpisodeOutcome
from sgnav.types import Action, EpisodeInfo, Observation


@dataclass
class TurnProbeConfig:
    decimals: int = 1  # rounding of the turn angles [deg]


class TurnProbe:
    def __init__(self, config: TurnProbeConfig) -> None:
        self.config = config

    def reset(self, episode: EpisodeInfo) -> None:
        self.actions: list[Action] = []
        self.turns: set[float] = set()
        self.yaw: float | None = None

    def update(self, action: Action, observation: Observation) -> None:
        yaw = observation.pose.yaw
        if action in (Action.TURN_LEFT, Action.TURN_RIGHT) and self.yaw is not None:
            change = math.degrees((yaw - self.yaw + math.pi) % (2 * math.pi) - math.pi)
            self.turns.add(round(abs(change), self.config.decimals))
        self.actions.append(action)
        self.yaw = yaw

    def metrics(self, outcome: EpisodeOutcome) -> dict[str, Any]:
        spin = next((i for i, a in enumerate(self.actions) if a != Action.TURN_LEFT), len(self.actions))
        return {"probe_spin_turns": spin, "probe_turn_deg": sorted(self.turns)}

    def summary(self, rows: Sequence[dict[str, Any]]) -> dict[str, float]:
        return {"probe_mean_spin_turns": sum(r["probe_spin_turns"] for r in rows) / len(rows)}


class ColumnThief(TurnProbe):
    """Writes a column another measure owns (``spl``): a configuration mistake."""

    def metrics(self, outcome: EpisodeOutcome) -> dict[str, Any]:
        return {"spl": 1.0}


@hookimpl
def sgnav_register_components():
    return [
        ComponentSpec(kind="measure", name="turn_probe", factory=lambda c, ctx: TurnProbe(c), schema=TurnProbeConfig,
                      description="test measure: the initial spin's turns and the turn angle"),
        ComponentSpec(kind="measure", name="column_thief", factory=lambda c, ctx: ColumnThief(c),
                      schema=TurnProbeConfig, description="test measure writing another measure's column"),
    ]
