"""Goal verifiers: is a detected goal-category object really the target?

- ``none``: every candidate is accepted as it is (no verification; the baseline).
- ``confidence``: evidence over views, offline: accepted once the object was detected in more than
  ``min_detections - 1`` frames (the authors' code: more than 2), from at least ``min_views`` places, with a
  mean detection confidence of at least ``min_mean_confidence``; rejected when it was seen often
  (``reject_after`` detections) and stayed below that confidence (a look-alike); undecided otherwise.
- ``vlm``: a vision-language model through the model layer, on the candidate's best frame with its box drawn.
  ``context: scene_graph`` (the paper's context-aware verifier) adds the caption of the region holding it and
  the objects near it to the question; ``context: none`` is the released code's image-only question. Only a
  candidate with at least ``min_detections`` detections is asked (before that: undecided). The answer is a
  yes or a no read by :func:`sgnav.llm.parse_yes_no` (a JSON answer, or a first word, that nothing around it
  contradicts, quotes or hedges); a failed call or an answer that is not unambiguously yes or no is
  ``undecided`` (the fault is counted as ``parse_error``) and the candidate is asked again on new evidence.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from sgnav import ComponentSpec, hookimpl
from sgnav.interfaces import EvidenceFrame, Verdict, VerificationRequest
from sgnav.llm import Fault, LLMClient, LLMConfig, ParseFailure, parse_yes_no


@dataclass
class NoVerifierConfig:
    """``none`` has no parameters."""


class AcceptAll:
    uses_frames = False

    def verify(self, request: VerificationRequest) -> Verdict:
        return Verdict("accepted", "no verification")


# -- confidence -------------------------------------------------------------------------------------------


@dataclass
class ConfidenceVerifierConfig:
    """Thresholds of the ``confidence`` verifier (see the module docstring)."""

    min_detections: int = 3
    min_views: int = 2
    min_mean_confidence: float = 0.6
    reject_after: int = 6

    def __post_init__(self) -> None:
        if self.min_detections < 1 or self.min_views < 1:
            raise ValueError(f"min_detections={self.min_detections} and min_views={self.min_views} must be >= 1")
        if not 0.0 <= self.min_mean_confidence <= 1.0:
            raise ValueError(f"min_mean_confidence={self.min_mean_confidence} must be in [0, 1]")
        if self.reject_after < self.min_detections:
            raise ValueError(f"reject_after={self.reject_after} must be >= min_detections={self.min_detections}")


class ConfidenceVerifier:
    uses_frames = False

    def __init__(self, config: ConfidenceVerifierConfig) -> None:
        self.config = config

    def verify(self, request: VerificationRequest) -> Verdict:
        c = self.config
        confident = request.mean_confidence >= c.min_mean_confidence
        if request.num_detections >= c.reject_after and not confident:
            return Verdict("rejected", f"mean confidence {request.mean_confidence:.2f} over "
                                       f"{request.num_detections} detections")
        if request.num_detections >= c.min_detections and request.views >= c.min_views and confident:
            return Verdict("accepted", f"{request.num_detections} detections from {request.views} views")
        return Verdict("undecided", f"{request.num_detections} detections from {request.views} views so far")


# -- vlm ----------------------------------------------------------------------------------------------------

SYSTEM_PROMPT = "You check the object detections of a household robot that searches homes for objects."

QUESTION = """The red box in the image marks an object the robot's detector believes is a {target}.{context}
Is the object inside the red box really a {target}?
Answer with one JSON object and nothing else: {{"answer": "yes" or "no", "reason": "<at most 15 words>"}}"""

BOX_COLOUR = (255, 0, 0)


@dataclass
class VlmVerifierConfig:
    """``llm``: the model asked (a preset of ``conf/llm/``); ``context``: ``scene_graph`` or ``none``;
    ``min_detections``: detections before the model is asked; ``image_width``: the frame is scaled to this
    width before the box is drawn [pixels]."""

    llm: LLMConfig = field(default_factory=LLMConfig)
    context: Literal["scene_graph", "none"] = "scene_graph"
    min_detections: int = 3
    image_width: int = 480

    def __post_init__(self) -> None:
        if self.min_detections < 1:
            raise ValueError(f"min_detections={self.min_detections} must be >= 1")
        if self.image_width < 64:
            raise ValueError(f"image_width={self.image_width} must be >= 64 [pixels]")


def spoken(category: str) -> str:
    return category.replace("_", " ")


def framed(frame: EvidenceFrame, width: int) -> np.ndarray:
    """The frame scaled to ``width`` pixels with the detection's box drawn in red."""
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame.rgb)
    scale = width / image.width
    image = image.resize((width, max(1, round(image.height * scale))), Image.Resampling.BILINEAR)
    r0, c0, r1, c1 = frame.box
    ImageDraw.Draw(image).rectangle([c0 * scale, r0 * scale, c1 * scale - 1, r1 * scale - 1], outline=BOX_COLOUR,
                                    width=max(2, round(2 * scale)))
    return np.asarray(image)


def context_sentence(request: VerificationRequest) -> str:
    """What the scene graph knows around the candidate, as one or two sentences (empty when nothing)."""
    parts = []
    if request.region_caption:
        rooms = " or ".join(f"a {room} ({p:.0%})" for room, p in list(request.region_caption.items())[:2])
        parts.append(f" It stands in what the robot believes is {rooms}.")
    if request.nearby_objects:
        names = ", ".join(spoken(label) for label in dict.fromkeys(request.nearby_objects[:8]))
        parts.append(f" Objects near it: {names}.")
    return "".join(parts)


class VlmVerifier:
    uses_frames = True

    def __init__(self, config: VlmVerifierConfig, client: LLMClient) -> None:
        self.config = config
        self.client = client

    def verify(self, request: VerificationRequest) -> Verdict:
        if request.num_detections < self.config.min_detections or not request.frames:
            return Verdict("undecided", f"{request.num_detections} detections so far")
        context = context_sentence(request) if self.config.context == "scene_graph" else ""
        question = QUESTION.format(target=spoken(request.target), context=context)
        messages = [{"role": "system", "content": SYSTEM_PROMPT}, {"role": "user", "content": question}]
        with self.client.judging():  # the call's record carries an unreadable answer's parse_error
            answer = self.client.chat(messages, images=[framed(request.frames[0], self.config.image_width)],
                                      json_answer=True)
            if isinstance(answer, Fault):
                return Verdict("undecided", f"model call failed: {answer.kind}")
            decision = parse_yes_no(answer.text)  # the one yes/no rule (see its docstring)
            if isinstance(decision, ParseFailure):
                self.client.record_fault(Fault("parse_error", f"not a clear yes or no: {decision.reason}"))
                return Verdict("undecided", "unreadable answer")
        return Verdict("accepted" if decision else "rejected", "the model says " + ("yes" if decision else "no"))


@hookimpl
def sgnav_register_components():
    return [
        ComponentSpec("verifier", "none", lambda c, ctx: AcceptAll(), NoVerifierConfig,
                      description="accept every detected goal object (no verification)"),
        ComponentSpec("verifier", "confidence", lambda c, ctx: ConfidenceVerifier(c), ConfidenceVerifierConfig,
                      description="evidence over views: detections, mean confidence, places seen from (offline)"),
        ComponentSpec("verifier", "vlm", lambda c, ctx: VlmVerifier(c, LLMClient(c.llm, ctx, purpose="verifier")),
                      VlmVerifierConfig, requires=("litellm",), install_hint="pip install 'sgnav[llm]'",
                      description="VLM on the best frame with the box; with the region and nearby objects (paper)"),
    ]
