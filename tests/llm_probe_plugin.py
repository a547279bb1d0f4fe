"""A test agent that asks the configured ``score`` component once per episode, then walks the toy corridor.

Load with ``SGNAV_PLUGINS=tests.plugins.toy,tests.llm_probe_plugin`` and run ``agent=llm_probe score=llm``: every
episode makes a real model call through the LLM layer, so a whole CLI job exercises keys, cache and accounting.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from sgnav import ComponentSpec, hookimpl
from tests.plugins.toy import ToyWalker, ToyWalkerConfig


@dataclass
class LLMProbeConfig:
    labels: list[str] = field(default_factory=lambda: ["bedroom", "sink"])


class LLMProbe(ToyWalker):
    def __init__(self, config: LLMProbeConfig, ctx):
        super().__init__(ToyWalkerConfig(), ctx)
        self.labels = config.labels
        self.scorer = ctx.build("score")
        self.scores: list[float] = []

    def reset(self, episode, observation):
        super().reset(episode, observation)
        # An episode-specific label, so that every episode sends a request of its own.
        self.scores = self.scorer.score([*self.labels, f"{episode.episode_id} shelf"], episode.goal_category)

    def episode_summary(self):
        return {"failure_reason": "", "max_score": max(self.scores)}


@hookimpl
def sgnav_register_components():
    return [ComponentSpec(kind="agent", name="llm_probe", factory=LLMProbe, schema=LLMProbeConfig)]
