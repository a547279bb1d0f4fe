"""Predictors: imagine the unknown regions beyond the frontiers (paper, "Symbolic world imagination").

- ``none``: imagines nothing (module ablation rows a, b).
- ``cooccurrence``: offline and deterministic: each unknown region's room type from the observed rooms next to
  it and which room types usually neighbour which, and the objects such a room typically holds, all from the
  agent's own commonsense (:mod:`sgnav.imagination.commonsense_prior`); the default imagination.
- ``vlm``: the paper's VLM predictor: the BEV image with the unknown-region centres and the paper's prompt
  (:mod:`sgnav.imagination.prompt`) through the model layer; ``include_image: false`` sends the text alone (an
  ablation the paper does not have); ``room_choices: code`` the released code's six types; up to ``tries``
  attempts per round, a failed round imagines nothing (counted by fault kind); a round called off at its
  episode's end (the ``abandoned`` fault) tries no more.
- ``learned``: a small model trained on train houses (``sgnav imagination-data``, ``sgnav imagination-train``;
  :mod:`sgnav_plugins.learned_imagination`): each unknown region's room type and objects from its observed
  neighbourhood, the floor's rooms and its geometry; the package ships a checkpoint, so it runs without training.
- ``oracle``: the true room types and objects of the unknown regions from the env's ground truth (the upper
  bound; only oracle components read the ground truth).

Room choices, hints and objects come from the agent's commonsense, never from the simulator's tables.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from sgnav import ComponentSpec, hookimpl
from sgnav.commonsense import ROOM_NEIGHBOURS, prior_names, priors_named
from sgnav.errors import ConfigError
from sgnav.imagination.commonsense_prior import imagine_region
from sgnav.imagination.prompt import (
    CODE_ROOM_CHOICES,
    prediction_prompt,
    prediction_schema,
    read_prediction,
)
from sgnav.interfaces import PredictedRegion, PredictionRequest
from sgnav.llm import Fault, LLMClient, LLMConfig
from sgnav.scene_graph.nodes import PredictedObject
from sgnav.scoring import cooccurrence_relevance
from sgnav.types import REGION_TYPES, EpisodeInfo
from sgnav_plugins.learned_imagination.predictor import LearnedPredictorConfig
from sgnav_plugins.learned_imagination.priors import register as register_learned_priors

register_learned_priors()


@dataclass
class NoPredictorConfig:
    """``none`` has no parameters."""


class NoPrediction:
    imagines = False
    slow = False
    uses_bev_image = False  # the scheduler draws no BEV image for it

    def reset(self, episode: EpisodeInfo) -> None:
        """Nothing to forget."""

    def predict(self, request: PredictionRequest) -> list[PredictedRegion]:
        return []


RoomChoices = Literal["paper", "code"]


def room_choices(choice: RoomChoices) -> tuple[str, ...]:
    """The paper's 16 region types, or the released code's six (``unknown`` is always added)."""
    return tuple(REGION_TYPES) if choice == "paper" else CODE_ROOM_CHOICES


# -- cooccurrence -------------------------------------------------------------------------------------------


@dataclass
class CooccurrencePredictorConfig:
    """``room_choices``: the room types it may imagine (``paper``: the 16; ``code``: six). ``priors``: whose
    commonsense tables (:func:`sgnav.commonsense.priors_named`): ``general`` (hand-written, the default) or
    ``learned`` (estimated from train houses, ``sgnav imagination-priors``)."""

    room_choices: RoomChoices = "paper"
    priors: str = "general"

    def __post_init__(self) -> None:
        if self.priors not in prior_names():
            raise ValueError(f"priors={self.priors!r} is not registered; choose one of: {', '.join(prior_names())}")


class CooccurrencePredictor:
    imagines = True
    slow = False
    uses_bev_image = False  # the scheduler draws no BEV image for it

    def __init__(self, config: CooccurrencePredictorConfig) -> None:
        self.choices = room_choices(config.room_choices)
        self.priors = priors_named(config.priors)
        self.relevance = cooccurrence_relevance if config.priors == "general" else self.priors.relevance

    def reset(self, episode: EpisodeInfo) -> None:
        """Stateless."""

    def predict(self, request: PredictionRequest) -> list[PredictedRegion]:
        p = self.priors
        return [
            imagine_region(region, request.floor, request.target, p.room_neighbours, p.room_prior, p.room_objects,
                           self.choices, relevance=self.relevance)
            for region in request.unknown_regions
        ]


# -- vlm ----------------------------------------------------------------------------------------------------

SYSTEM_PROMPT = "You are the spatial commonsense of a household robot that explores homes to find objects."


@dataclass
class VlmPredictorConfig:
    """The ``vlm`` predictor (see the module docstring).

    Attributes:
        llm: the model asked (a preset of ``conf/llm/``).
        include_image: send the BEV image with the prompt.
        room_choices: ``paper`` (16 types) or ``code`` (six).
        hints: ``plain`` layout hints (paper) or with ``percentages`` (the code).
        tries: attempts per round before it imagines nothing.
    """

    llm: LLMConfig = field(default_factory=LLMConfig)
    include_image: bool = True
    room_choices: RoomChoices = "paper"
    hints: Literal["plain", "percentages"] = "plain"
    tries: int = 3

    def __post_init__(self) -> None:
        if self.tries < 1:
            raise ValueError(f"tries={self.tries} must be >= 1")


class VlmPredictor:
    imagines = True
    slow = True

    def __init__(self, config: VlmPredictorConfig, client: LLMClient) -> None:
        self.config = config
        self.client = client
        self.choices = room_choices(config.room_choices)

    def reset(self, episode: EpisodeInfo) -> None:
        """Stateless: answers are cached by the model layer."""

    def messages(self, request: PredictionRequest) -> list[dict[str, Any]]:
        prompt = prediction_prompt(request.target, request.unknown_regions, request.frame, ROOM_NEIGHBOURS,
                                   self.choices, self.config.hints)
        return [{"role": "system", "content": SYSTEM_PROMPT}, {"role": "user", "content": prompt}]

    def predict(self, request: PredictionRequest) -> list[PredictedRegion]:
        images = [request.bev_image] if self.config.include_image and request.bev_image is not None else []
        messages = self.messages(request)
        for _ in range(self.config.tries):
            with self.client.judging():  # the call's record carries an unusable answer's parse_error
                answer = self.client.ask_json(messages, prediction_schema(request.unknown_regions), images=images)
                if isinstance(answer, Fault):
                    if answer.kind in ("budget_exhausted", "abandoned"):  # no later try would be answered
                        return []
                    continue
                regions = read_prediction(answer, request.unknown_regions, request.frame, request.floor, self.choices)
                if regions:
                    return regions
                self.client.record_fault(Fault("parse_error", "the answer names no unknown region with a room choice"))
        return []


def build_vlm(config: VlmPredictorConfig, ctx: Any) -> VlmPredictor:
    return VlmPredictor(config, LLMClient(config.llm, ctx, purpose="predictor"))


# -- oracle -------------------------------------------------------------------------------------------------


@dataclass
class OraclePredictorConfig:
    """``objects``: the true objects of each unknown region listed (goal-category ones first)."""

    objects: int = 3

    def __post_init__(self) -> None:
        if self.objects < 0:
            raise ValueError(f"objects={self.objects} must be >= 0")


class OraclePredictor:
    """The true room at each unknown region's centre and its objects (an upper bound on imagination)."""

    imagines = True
    slow = False
    uses_bev_image = False  # the scheduler draws no BEV image for it

    def __init__(self, config: OraclePredictorConfig, env: Any) -> None:
        self.config = config
        self.env = env

    def reset(self, episode: EpisodeInfo) -> None:
        """The truth is read at every round."""

    def predict(self, request: PredictionRequest) -> list[PredictedRegion]:
        truth = self.env.ground_truth()
        out = []
        for region in request.unknown_regions:
            room = truth.room_at(region.center)
            if room is None:
                continue
            inside = [o for o in truth.objects if o.room_id == room.room_id]
            inside.sort(key=lambda o: (o.category != request.target, o.object_id))
            objects = tuple(PredictedObject(o.category, np.asarray(o.center, dtype=np.float64), 1.0,
                                            cooccurrence_relevance(o.category, request.target))
                            for o in inside[: self.config.objects])
            out.append(PredictedRegion(f"pred_{region.region_id}", request.floor, {room.type: 1.0},
                                       np.array(region.center, dtype=np.float64), "ground truth", objects))
        return out


def build_oracle(config: OraclePredictorConfig, ctx: Any) -> OraclePredictor:
    if ctx.env is None or not hasattr(ctx.env, "ground_truth"):
        raise ConfigError("predictor=oracle needs an env with ground truth (rooms and objects), e.g. env=proc_house")
    return OraclePredictor(config, ctx.env)


def build_learned(config: LearnedPredictorConfig, ctx: Any) -> Any:
    from sgnav_plugins.learned_imagination.predictor import build_learned as build  # imports torch

    return build(config, ctx)


@hookimpl
def sgnav_register_components():
    return [
        ComponentSpec("predictor", "none", lambda c, ctx: NoPrediction(), NoPredictorConfig,
                      description="no imagination: predicts nothing"),
        ComponentSpec("predictor", "cooccurrence", lambda c, ctx: CooccurrencePredictor(c),
                      CooccurrencePredictorConfig,
                      description="offline imagination from the agent's room adjacency and object commonsense"),
        ComponentSpec("predictor", "vlm", build_vlm, VlmPredictorConfig, requires=("litellm",),
                      install_hint="pip install 'sgnav[llm]'",
                      description="VLM imagination with the BEV image and the paper's prompt (paper)"),
        ComponentSpec("predictor", "learned", build_learned, LearnedPredictorConfig, requires=("torch",),
                      install_hint="pip install 'sgnav[learned]'",
                      description="imagination by a small model trained on train houses (ships a checkpoint)"),
        ComponentSpec("predictor", "oracle", build_oracle, OraclePredictorConfig,
                      description="the true rooms and objects of the unknown regions (upper bound; reads ground truth)"),
    ]


@hookimpl
def sgnav_register_commands():
    from sgnav.commands import Command

    def run_data(args: list[str]) -> int:
        from sgnav_plugins.learned_imagination.dataset import run_data_command

        return run_data_command(args)

    def run_train(args: list[str]) -> int:
        from sgnav_plugins.learned_imagination.model import run_train_command

        return run_train_command(args)

    def run_priors(args: list[str]) -> int:
        from sgnav_plugins.learned_imagination.priors import run_priors_command

        return run_priors_command(args)

    def run_layout(args: list[str]) -> int:
        from sgnav_plugins.learned_imagination.layout_reference import run_layout_command

        return run_layout_command(args)

    return [
        Command("imagination-data", "write imagination examples (prediction rounds + true rooms) of train houses",
                run_data),
        Command("imagination-train", "train predictor=learned on imagination examples (CPU, tracked in MLflow)",
                run_train),
        Command("imagination-priors", "estimate priors=learned (room objects, adjacency, floors) from train houses",
                run_priors),
        Command("imagination-layout", "how often a room's type follows from the house's layout alone (torch)",
                run_layout),
    ]
