"""The protocols components implement. A component is any object with these methods (duck typing)."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from sgnav.types import Action, EpisodeInfo, EpisodeMetrics, Observation


@runtime_checkable
class Env(Protocol):
    """Episodes, observations and the task's verdict (kind ``env``)."""

    def episodes(self) -> list[EpisodeInfo]:
        """All episodes of the configured split, in a fixed order."""

    def reset(self, episode_id: str) -> Observation:
        """Start the episode and return the first observation."""

    def step(self, action: Action) -> Observation:
        """Apply one action. After STOP or the step budget the observation has ``done=True``."""

    def episode_metrics(self) -> EpisodeMetrics:
        """The verdict on the current episode (valid once ``done``, or at any time for the current pose)."""

    def ground_truth(self) -> Any:
        """Exact scene facts for oracle plugins and metrics only; the agent's own logic never calls this."""


@runtime_checkable
class Agent(Protocol):
    """Maps observations to actions (kind ``agent``)."""

    def reset(self, episode: EpisodeInfo, observation: Observation) -> None: ...

    def act(self, observation: Observation) -> Action: ...

    def episode_summary(self) -> dict[str, Any]:
        """Extra result columns for the episode, e.g. ``{"failure_reason": ...}``; plain JSON values."""


@runtime_checkable
class Tracker(Protocol):
    """Experiment tracking (kind ``tracking``)."""

    def start(self, run_dir: str, resolved_config: dict[str, Any], tags: dict[str, str]) -> None: ...

    def log_episode(self, row: dict[str, Any], index: int) -> None: ...

    def finish(self, summary: dict[str, float], rows: list[dict[str, Any]], status: str) -> None: ...
