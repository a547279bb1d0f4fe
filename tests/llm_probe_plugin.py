"""A test agent that asks the configured ``score`` component once per episode, then walks the toy corridor.

Load with ``SGNAV_PLUGINS=tests.plugins.toy,tests.llm_probe_plugin`` and run ``agent=llm_probe score=llm``: every
episode makes a real model call through the LLM layer, so a whole CLI job exercises keys, cache and accounting.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sgnav import ComponentSpec, hookimpl
from sgnav.interfaces import EpisodeReport, NodeView
from tests.plugins.toy import ToyWalker, ToyWalkerConfig


def label_node(label: str) -> NodeView:
    return NodeView("object", label, {label: 1.0}, np.zeros(3), 1.0)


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
        labels = [*self.labels, f"{episode.episode_id} shelf"]
        self.scores = self.scorer.score([label_node(label) for label in labels], episode.goal_category)

    def episode_report(self):
        return EpisodeReport("", {"max_score": max(self.scores)})


@hookimpl
def sgnav_register_components():
    return [ComponentSpec(kind="agent", name="llm_probe", factory=LLMProbe, schema=LLMProbeConfig)]
