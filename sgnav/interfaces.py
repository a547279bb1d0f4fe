"""The protocols components implement. A component is any object with these methods (duck typing)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from sgnav.grid import GridSpec
from sgnav.types import Action, Detection, EpisodeInfo, EpisodeMetrics, ObjectNode, Observation, Pose

if TYPE_CHECKING:
    from sgnav.association import ObjectMap
    from sgnav.frontiers import Frontier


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
        """Extra result columns for the episode, e.g. ``{"failure_reason": ...}``; plain JSON values.

        An agent may also define ``save_episode_artifacts(directory: Path)``: the runner calls it after the
        first ``artifact_episodes`` episodes of a job, and the tracker logs what it writes."""


@runtime_checkable
class Tracker(Protocol):
    """Experiment tracking (kind ``tracking``)."""

    def start(self, job: Any, config: dict[str, Any], tags: dict[str, str]) -> None:
        """A job starts (or resumes): ``job`` is a :class:`sgnav.runner.JobInfo`, ``config`` the resolved config
        (secrets not yet redacted: redacting is the tracker's duty), ``tags`` component names and providers."""

    def log_episode(self, row: dict[str, Any], index: int) -> None:
        """An episode ended; ``index`` is its position in the job's episode list."""

    def finish(self, summary: dict[str, float], rows: list[dict[str, Any]], status: str) -> None:
        """The job ended with ``status`` FINISHED, FAILED or KILLED; ``rows`` are all its episodes so far."""


@runtime_checkable
class Detector(Protocol):
    """2D detections in a frame (kind ``detector``)."""

    def reset(self, episode: EpisodeInfo) -> None:
        """Start an episode (reseed noise, drop per-episode state)."""

    def detect(self, observation: Observation) -> list[Detection]: ...


@runtime_checkable
class Planner(Protocol):
    """Geodesic distances and the next action toward a goal cell on a traversable map (kind ``planner``).

    ``traversable`` is a (rows, cols) bool map of the floor's grid; cells are (row, col). ``map_key`` is any
    hashable that changes whenever ``traversable`` does, so a planner can reuse its distance field.
    """

    def reset(self) -> None: ...

    def distance_field(
        self, traversable: np.ndarray, source: tuple[int, int], resolution: float, map_key: Any = None
    ) -> np.ndarray:
        """Geodesic distance [m] from ``source`` to every cell (``resolution`` [m/cell]); ``inf`` unreachable."""

    def act(
        self,
        traversable: np.ndarray,
        grid: GridSpec,
        pose: Pose,
        goal: tuple[int, int],
        collided: bool = False,
        map_key: Any = None,
    ) -> Action | None:
        """The next move toward ``goal`` (never STOP); None when the goal is unreachable."""


@runtime_checkable
class Fusion(Protocol):
    """Chooses the frontier to explore next (kind ``fusion``)."""

    def choose(self, frontiers: list[Frontier]) -> Frontier | None: ...


@runtime_checkable
class Verifier(Protocol):
    """Accepts or rejects a detected goal object (kind ``verifier``)."""

    def verify(self, node: ObjectNode, objects: ObjectMap, observation: Observation) -> bool: ...


@runtime_checkable
class Predictor(Protocol):
    """Imagines regions/objects in unknown space near frontiers (kind ``predictor``).

    ``predict`` may return the last finished prediction and start a new one in the background; what it
    returns is never merged into the observed graph or the maps.
    """

    def reset(self, episode: EpisodeInfo) -> None: ...

    def predict(self, frontiers: list[Frontier], goal_category: str, step: int) -> list[Any]: ...


@runtime_checkable
class Captioner(Protocol):
    """Room-type caption of a region (kind ``captioner``).

    ``uses_frames`` tells the scene graph whether to keep RGB frames for the captioner (see
    :class:`sgnav.scene_graph.frames.FrameStore`); label-only captioners set it ``False``.
    """

    uses_frames: bool

    def caption(self, labels: Sequence[str], frames: Sequence[np.ndarray]) -> dict[str, float]:
        """The top-K answers among the 16 region types and ``"unknown"`` -> score, best first.

        ``labels``: the member objects' categories (repeated labels repeat); ``frames``: the region's top RGB
        frames (H, W, 3) uint8, empty for label-only captioners. Scores are the captioner's probabilities over
        all 17 answers, so they sum to at most 1.
        """


@runtime_checkable
class Score(Protocol):
    """Semantic relevance ``u_s`` of scene-graph nodes to the goal category (kind ``score``)."""

    def score(self, labels: list[str], target: str) -> list[float]:
        """One value in [0, 1] per label (an object category or a region caption): how strongly the label
        suggests that ``target`` is near; the same order as ``labels``."""
