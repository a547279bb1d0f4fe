"""Score functions ``u_s(node, target)``: the semantic relevance of a scene-graph node to the goal category.

- ``none``: no semantic information, every node scores 0 (the purely geometric ablation).
- ``llm``: the paper's LLM score function. The labels of the nodes (objects' categories, regions' top-2
  captions) not scored yet in this run go to the language model in one batched request with a JSON answer
  (several when there are more than ``labels_per_request``, so that the answer fits ``llm.max_tokens``); each
  (label, target) is remembered for the rest of the run. A node scores the caption-weighted mean of its labels'
  scores (:mod:`sgnav.scoring`). On any fault the declared fallback is "no semantic information": the unscored
  labels get 0 (counted by kind).

  Of the objects in an answer, the first that scores every asked label (spelled as asked) is taken, else the
  first that scores any; an empty score object is no answer. A label given twice (in two spellings, e.g.
  ``Bed`` and ``bed``) with different scores stays unscored: which one did the model mean?
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from sgnav import ComponentSpec, hookimpl
from sgnav.interfaces import NodeView
from sgnav.llm import Fault, LLMClient, LLMConfig
from sgnav.scoring import labels_of, score_nodes

SYSTEM_PROMPT = "You are the commonsense of a household robot that searches homes for objects."

USER_PROMPT = """The robot is looking for a {target}. It has seen these objects and rooms: {labels}.
For each of them, rate how likely the robot is to find the {target} near it (in the same room or next to it),
from 0.0 (very unlikely) to 1.0 (almost certain).
Answer with one JSON object and nothing else, using every item above exactly once, spelled as given:
{{"scores": {{"<item>": <number from 0 to 1>, ...}}}}"""

ANSWER_SCHEMA = {
    "type": "object",
    "required": ["scores"],
    "properties": {
        "scores": {
            "type": "object",
            "minProperties": 1,
            "additionalProperties": {"type": "number", "minimum": 0, "maximum": 1},
        }
    },
}


def complete_answer_schema(labels: list[str]) -> dict[str, Any]:
    """What an answer that scores every one of ``labels``, spelled as asked, satisfies (beside the schema)."""
    return {"properties": {"scores": {"required": labels}}}


@dataclass
class NoScoreConfig:
    """``score=none`` has no parameters."""


class NoScore:
    """Every node is equally (ir)relevant: the fusion falls back to the geometric gain."""

    uses_crops = False

    def score(self, nodes: Sequence[NodeView], target: str) -> list[float]:
        return [0.0] * len(nodes)


@dataclass
class LLMScoreConfig:
    """``score=llm``: ``llm`` is the language model asked for relevance (a preset of ``conf/llm/``).

    ``labels_per_request`` bounds one request's answer to roughly 10 tokens per label [labels].
    """

    llm: LLMConfig = field(default_factory=LLMConfig)
    labels_per_request: int = 40

    def __post_init__(self) -> None:
        if self.labels_per_request < 1:
            raise ValueError(f"labels_per_request={self.labels_per_request} must be >= 1")


class LLMScore:
    """Relevance from a language model, one batched request per set of new labels."""

    uses_crops = False

    def __init__(self, client: LLMClient, labels_per_request: int) -> None:
        self._client = client
        self._labels_per_request = labels_per_request
        self._known: dict[tuple[str, str], float] = {}  # (label, target) -> u_s, for the whole run

    def score(self, nodes: Sequence[NodeView], target: str) -> list[float]:
        labels = labels_of(nodes)
        new_labels = sorted({label for label in labels if (label, target) not in self._known})
        for start in range(0, len(new_labels), self._labels_per_request):
            self._known.update(self.ask_relevance(new_labels[start : start + self._labels_per_request], target))
        return score_nodes(nodes, {label: self._known.get((label, target), 0.0) for label in labels})

    def ask_relevance(self, labels: list[str], target: str) -> dict[tuple[str, str], float]:
        """The model's u_s of each label; labels it left out (or all, on a fault) are missing from the result."""
        prompt = USER_PROMPT.format(target=spoken(target), labels=json.dumps(labels, ensure_ascii=False))
        messages = [{"role": "system", "content": SYSTEM_PROMPT}, {"role": "user", "content": prompt}]
        with self._client.judging():  # the call's record carries a partial answer's parse_error
            answer = self._client.ask_json(messages, ANSWER_SCHEMA, prefer=complete_answer_schema(labels))
            if isinstance(answer, Fault):
                return {}  # the fallback: no semantic information this time, asked again next time
            by_key: dict[str, set[float]] = {}
            for key, value in answer["scores"].items():
                by_key.setdefault(normalise(key), set()).add(float(value))
            relevance = {
                (label, target): next(iter(by_key[normalise(label)]))
                for label in labels
                if len(by_key.get(normalise(label), ())) == 1
            }
            if len(relevance) < len(labels):
                self._client.record_fault(Fault("parse_error", f"{len(labels) - len(relevance)} labels unanswered"))
            return relevance


def spoken(category: str) -> str:
    """``tv_monitor`` -> ``tv monitor``: how a language model expects the word."""
    return category.replace("_", " ")


def normalise(label: str) -> str:
    return " ".join(spoken(label).lower().split())


def build_none(config: NoScoreConfig, ctx) -> NoScore:
    return NoScore()


def build_llm(config: LLMScoreConfig, ctx) -> LLMScore:
    return LLMScore(LLMClient(config.llm, ctx, purpose="score"), config.labels_per_request)


@hookimpl
def sgnav_register_components():
    return [
        ComponentSpec(
            kind="score",
            name="none",
            factory=build_none,
            schema=NoScoreConfig,
            description="no semantic information: every node scores 0 (geometric ablation)",
        ),
        ComponentSpec(
            kind="score",
            name="llm",
            factory=build_llm,
            schema=LLMScoreConfig,
            requires=("litellm",),
            install_hint="pip install 'sgnav[llm]'",
            description="LLM relevance of each node to the target, batched and cached (paper's LLM score)",
        ),
    ]
