"""Detector ``sim_semantic``: the simulator's instance image turned into detections through a noise model.

It stands in for Grounded-SAM. Per visible instance (pixel area ``a``, median depth ``d``):

- miss: ``p_miss = miss_base + miss_per_metre * max(0, d - miss_distance) + miss_small * exp(-a / small_area)``
  (capped at 0.95); instances below ``min_area`` pixels are never detected;
- confidence: ``1 - p_miss`` plus Gaussian noise (``confidence_noise``), clipped to [0.05, 1], so far and small
  detections are both rarer and less confident;
- label confusion: with probability ``confusion_rate`` the label becomes one of ``confusions[label]``
  (chair <-> sofa, ...), at ``confusion_confidence`` times the confidence;
- false positives, the paper's largest error source: (i) *look-alikes*: each non-goal instance is, with
  probability ``lookalike_rate`` and decided once per scene and instance, detected as a goal category every
  time it is seen (a cabinet that looks like a tv); (ii) *spurious* detections: with probability
  ``spurious_rate`` per frame, a random image patch labelled as a random goal category.

``noise: "off"`` returns ground truth: every visible instance with at least ``min_area`` pixels, its true
category, confidence 1.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from sgnav import ComponentSpec, hookimpl, portable
from sgnav.types import GOAL_CATEGORIES, Detection, EpisodeInfo, Observation


def default_confusions() -> dict[str, list[str]]:
    return {"chair": ["sofa"], "sofa": ["chair", "bed"], "bed": ["sofa"], "tv_monitor": [], "plant": [], "toilet": []}


@dataclass
class SimSemanticConfig:
    """Noise model of ``sim_semantic`` (see the module docstring for the formulas).

    Attributes:
        noise: ``"on"`` applies the model, ``"off"`` (or false) gives ground-truth detections.
        min_area: smallest detectable mask [pixels].
        miss_base: miss probability of a near, large instance.
        miss_distance: distance from which misses grow [m].
        miss_per_metre: growth of the miss probability per metre beyond ``miss_distance``.
        miss_small: extra miss probability of a tiny mask, decaying with area.
        small_area: area scale of that decay [pixels].
        confidence_noise: standard deviation of the confidence noise.
        confusion_rate: probability that a detection takes a confusable label.
        confusion_confidence: confidence factor of a confused label.
        confusions: label -> labels it can be confused with.
        lookalike_rate: share of non-goal instances consistently detected as a goal category.
        lookalike_confidence: mean confidence of look-alike detections.
        spurious_rate: probability per frame of a spurious detection.
        spurious_confidence: mean confidence of spurious detections.
        ignore_categories: instance categories never reported (structure, not objects).
        goal_categories: the categories false positives are drawn from.
    """

    noise: Literal["on", "off"] | bool = "on"
    min_area: int = 30
    miss_base: float = 0.05
    miss_distance: float = 1.5
    miss_per_metre: float = 0.08
    miss_small: float = 0.6
    small_area: float = 300.0
    confidence_noise: float = 0.1
    confusion_rate: float = 0.05
    confusion_confidence: float = 0.8
    confusions: dict[str, list[str]] = field(default_factory=default_confusions)
    lookalike_rate: float = 0.04
    lookalike_confidence: float = 0.55
    spurious_rate: float = 0.01
    spurious_confidence: float = 0.4
    ignore_categories: list[str] = field(default_factory=lambda: ["wall", "floor", "ceiling", "door", "window"])
    goal_categories: list[str] = field(default_factory=lambda: list(GOAL_CATEGORIES))

    def __post_init__(self) -> None:
        if isinstance(self.noise, bool):
            self.noise = "on" if self.noise else "off"
        for name in (
            "miss_base",
            "miss_per_metre",
            "miss_small",
            "confusion_rate",
            "confusion_confidence",
            "lookalike_rate",
            "lookalike_confidence",
            "spurious_rate",
            "spurious_confidence",
        ):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"detector.{name}={value} must be in [0, 1]")
        if self.min_area < 1:
            raise ValueError(f"detector.min_area={self.min_area} must be >= 1 [pixels]")
        if self.small_area <= 0:
            raise ValueError(f"detector.small_area={self.small_area} must be > 0 [pixels]")
        if not self.goal_categories:
            raise ValueError("detector.goal_categories must name at least one category")


def miss_probability(area: float, distance: float, config: SimSemanticConfig) -> float:
    """Probability [0, 0.95] that an instance of ``area`` pixels at ``distance`` m goes undetected."""
    p = (
        config.miss_base
        + config.miss_per_metre * max(0.0, distance - config.miss_distance)
        + config.miss_small * float(portable.exp(-area / config.small_area))
    )
    return min(p, 0.95)


def lookalike_category(seed: int, scene_id: str, instance: int, config: SimSemanticConfig) -> str | None:
    """The goal category a non-goal instance is consistently mistaken for, or None (fixed per scene)."""
    rng = np.random.default_rng([seed, zlib.crc32(scene_id.encode()), instance])
    if rng.random() >= config.lookalike_rate:
        return None
    return str(rng.choice(config.goal_categories))


def visible_instances(obs: Observation, min_area: int) -> list[tuple[int, str, np.ndarray]]:
    """(instance id, category, mask) of every instance with at least ``min_area`` pixels in the frame."""
    semantic = obs.semantic
    if semantic is None:
        return []
    counts = np.bincount(semantic.ravel())
    ids = np.flatnonzero(counts >= min_area)
    return [
        (int(i), obs.semantic_categories[int(i)], np.asarray(semantic == i))
        for i in ids
        if i != 0 and int(i) in obs.semantic_categories
    ]


def spurious_mask(obs: Observation, rng: np.random.Generator) -> np.ndarray | None:
    """A random rectangular patch with depth, 5-15% of the image side, or None when the frame has no depth."""
    h, w = obs.depth.shape
    ph, pw = (int(rng.integers(max(2, s // 20), max(3, s // 7))) for s in (h, w))
    r, c = int(rng.integers(0, h - ph)), int(rng.integers(0, w - pw))
    mask = np.zeros((h, w), bool)
    mask[r : r + ph, c : c + pw] = obs.depth[r : r + ph, c : c + pw] > 0
    return mask if mask.any() else None


class SimSemanticDetector:
    """The ``sim_semantic`` detector (see the module docstring)."""

    def __init__(self, config: SimSemanticConfig, seed: int):
        self.config = config
        self.seed = seed
        self.scene_id = ""
        self.rng = np.random.default_rng(seed)

    def reset(self, episode: EpisodeInfo) -> None:
        self.scene_id = episode.scene_id
        self.rng = np.random.default_rng([self.seed, zlib.crc32(episode.episode_id.encode())])

    def detect(self, obs: Observation) -> list[Detection]:
        if obs.semantic is None:
            raise ValueError("detector sim_semantic needs an env that renders semantic instance images")
        instances = [
            (i, category, mask)
            for i, category, mask in visible_instances(obs, self.config.min_area)
            if category not in self.config.ignore_categories
        ]
        if self.config.noise == "off":
            return [Detection(mask, category, 1.0, instance_hint=i) for i, category, mask in instances]
        detections = [d for d in (self.noisy_detection(i, c, m, obs) for i, c, m in instances) if d is not None]
        if self.rng.random() < self.config.spurious_rate:
            mask = spurious_mask(obs, self.rng)
            if mask is not None:
                category = str(self.rng.choice(self.config.goal_categories))
                detections.append(Detection(mask, category, self.noisy_confidence(self.config.spurious_confidence)))
        return detections

    def noisy_confidence(self, mean: float) -> float:
        return float(np.clip(mean + self.rng.normal(0.0, self.config.confidence_noise), 0.05, 1.0))

    def noisy_detection(self, instance: int, category: str, mask: np.ndarray, obs: Observation) -> Detection | None:
        depth = obs.depth[mask]
        depth = depth[depth > 0]
        if depth.size == 0:
            return None
        p_miss = miss_probability(float(mask.sum()), float(np.median(depth)), self.config)
        if self.rng.random() < p_miss:
            return None
        confidence = self.noisy_confidence(1.0 - p_miss)
        if category not in self.config.goal_categories:
            lookalike = lookalike_category(self.seed, self.scene_id, instance, self.config)
            if lookalike is not None:
                return Detection(mask, lookalike, self.noisy_confidence(self.config.lookalike_confidence), instance)
        alternatives = self.config.confusions.get(category, [])
        if alternatives and self.rng.random() < self.config.confusion_rate:
            confused = str(self.rng.choice(alternatives))
            return Detection(mask, confused, confidence * self.config.confusion_confidence, instance)
        return Detection(mask, category, confidence, instance)


def build(config: SimSemanticConfig, ctx) -> SimSemanticDetector:
    return SimSemanticDetector(config, ctx.seed)


@hookimpl
def sgnav_register_components():
    return [
        ComponentSpec(
            kind="detector",
            name="sim_semantic",
            factory=build,
            schema=SimSemanticConfig,
            description="simulator instance masks through a noise model (misses, confusions, false positives)",
        )
    ]
