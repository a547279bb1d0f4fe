"""Typed component configs: every mistake names the key and what is allowed."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import pytest

from sgnav.errors import ConfigError
from sgnav.schema import validate_config


@dataclass
class Inner:
    radius: float = 1.0  # [m]


@dataclass
class Outer:
    steps: int = 3
    mode: Literal["fast", "exact"] = "fast"
    threshold: float | None = None
    labels: list[str] = field(default_factory=list)
    weights: dict[str, float] = field(default_factory=dict)
    inner: Inner = field(default_factory=Inner)
    enabled: bool = True

    def __post_init__(self):
        if self.steps < 1:
            raise ValueError(f"steps={self.steps} must be >= 1")


def test_valid_values_become_a_typed_instance():
    config = validate_config(
        Outer, {"steps": 5, "threshold": 1, "labels": ["a"], "weights": {"x": 2}, "inner": {"radius": 2}}, "fusion"
    )
    assert config == Outer(steps=5, threshold=1.0, labels=["a"], weights={"x": 2.0}, inner=Inner(2.0))
    assert isinstance(config.threshold, float)


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"stepz": 1}, "unknown key 'fusion.stepz'; valid keys for fusion: enabled, inner, labels, mode, steps"),
        ({"steps": "3"}, "fusion.steps='3' has the wrong type: expected int, got str"),
        ({"steps": True}, "fusion.steps=True has the wrong type: expected int"),
        ({"enabled": 1}, "fusion.enabled=1 has the wrong type: expected bool"),
        ({"mode": "slow"}, "fusion.mode='slow' is not allowed; choose one of: fast, exact"),
        ({"labels": "abc"}, "fusion.labels='abc' must be a list of str"),
        ({"labels": [1]}, "fusion.labels[0]=1 has the wrong type: expected str"),
        ({"inner": {"radius": "x"}}, "fusion.inner.radius='x' has the wrong type: expected float"),
        ({"inner": {"r": 1}}, "unknown key 'fusion.inner.r'; valid keys for fusion.inner: radius"),
        ({"steps": 0}, "fusion: steps=0 must be >= 1"),
        ({"threshold": "high"}, "fusion.threshold='high' has the wrong type: expected float"),
    ],
)
def test_mistakes_are_named(values, message):
    with pytest.raises(ConfigError) as err:
        validate_config(Outer, values, "fusion")
    assert message in str(err.value)
    assert "\n" not in str(err.value)
