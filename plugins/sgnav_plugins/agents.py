"""Agent ``sgnav``: frontier exploration, goal detection and association, 2.5D FMM planning across floors.

Its components (detector, planner, fusion, verifier, predictor) are the configured ones of their kinds, so
``fusion=nearest verifier=none predictor=none`` is the paper's vanilla baseline (see ``sgnav.agent``).
"""

from __future__ import annotations

from sgnav import ComponentSpec, hookimpl
from sgnav.agent import SgnavAgent, SgnavAgentConfig


def build(config: SgnavAgentConfig, ctx) -> SgnavAgent:
    return SgnavAgent(config, ctx)


@hookimpl
def sgnav_register_components():
    return [
        ComponentSpec(
            kind="agent",
            name="sgnav",
            factory=build,
            schema=SgnavAgentConfig,
            description="frontier exploration + object association + 2.5D FMM planning across floors",
        )
    ]
