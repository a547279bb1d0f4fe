"""The contracts components implement, one per kind (:data:`CONTRACTS`), and the values that cross them.

A component is any object with its contract's methods (duck typing); building a component checks that it
conforms (:func:`sgnav.conformance.check_conformance`): every method is there and accepts the arguments the
core passes, so a wrong signature fails at build time with one line that names the method, not in the middle
of an episode.

The decision layer's values are plain, typed and read-only for the component that receives them:

- :class:`NodeView`: what a ``score`` sees of a scene-graph node (object, region or floor; observed or
  predicted): its label distribution, position, confidence and optional image crops.
- :class:`FrontierCandidate`: what a ``fusion`` chooses among: the frontier, its two gains, its path length.
- :class:`VerificationRequest` / :class:`Verdict`: what a ``verifier`` is asked and answers.
- :class:`PredictionRequest` / :class:`PredictedRegion`: what a ``predictor`` is given and imagines.
- :class:`EpisodeOutcome`: what a ``measure`` reads when an episode ends (with the agent's
  :class:`EpisodeReport` and its :class:`MappedFloor` maps).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, Protocol, runtime_checkable

import numpy as np

from sgnav.grid import GridSpec
from sgnav.types import Action, Detection, EpisodeInfo, EpisodeMetrics, Observation, Pose, TaskSpec

if TYPE_CHECKING:
    from sgnav.frontiers import Frontier
    from sgnav.scene_graph.nodes import PredictedObject
    from sgnav.telemetry import Telemetry

NodeKind = Literal["object", "region", "floor"]


# -- values ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)  # identity equality: it holds arrays
class NodeView:
    """A scene-graph node as a score function sees it.

    Attributes:
        kind: ``object``, ``region`` or ``floor``.
        node_id: the node's id (object node id, region id, predicted region id such as ``"pred_0"``, floor index).
        labels: label -> probability, best first: an object's category (``{"bed": 1.0}``), a region's caption
            distribution (top-K room types), a floor's expected room types.
        position: (3,) world [m] (a region's centre, a floor's centroid of what is known of it).
        confidence: [0, 1]: an object's mean detection confidence, a region's caption or prediction confidence.
        floor: floor index.
        predicted: imagined by a predictor (never observed).
        crops: RGB crops (H, W, 3) uint8 of the node in the frames it was seen in, best first (may be empty).
        distance: top-down distance from the agent [m], when known.
    """

    kind: NodeKind
    node_id: int | str
    labels: dict[str, float]
    position: np.ndarray
    confidence: float
    floor: int = 0
    predicted: bool = False
    crops: tuple[np.ndarray, ...] = ()
    distance: float | None = None

    @property
    def label(self) -> str:
        """The most likely label."""
        return next(iter(self.labels), "unknown")


@dataclass(frozen=True)
class FrontierCandidate:
    """One frontier a fusion may choose.

    Attributes:
        frontier: the frontier (its waypoint cell, world position, size, floor).
        distance: geodesic path length from the agent to the waypoint [m].
        exploitation_gain: semantic gain S_s in [0, 1]; ``None`` when the fusion does not use it (not computed).
        exploration_gain: geometric gain S_g in [0, 1]; ``None`` when the fusion does not use it.
        pursued: this is (near) the frontier the agent is already heading for.
    """

    frontier: Frontier
    distance: float
    exploitation_gain: float | None = None
    exploration_gain: float | None = None
    pursued: bool = False


@dataclass(frozen=True, eq=False)  # identity equality: it holds arrays
class EvidenceFrame:
    """A frame an object was detected in: the RGB image, the detection's box and its confidence.

    ``box`` is ``(row0, col0, row1, col1)`` [pixels], end exclusive.
    """

    step: int
    rgb: np.ndarray
    box: tuple[int, int, int, int]
    confidence: float


@dataclass(frozen=True)
class VerificationRequest:
    """What a verifier is asked: is ``node`` really a ``target``?

    Attributes:
        node: the candidate goal object.
        target: the goal category.
        num_detections: frames the object was detected in.
        mean_confidence: its mean detection confidence [0, 1].
        views: distinct agent poses it was detected from (a look-alike seen from one pose is weaker evidence).
        frames: its best frames with the box, best first (may be empty when frames are not kept).
        region_caption: the caption distribution of the region holding it (empty when it is in none).
        nearby_objects: labels of the other objects in its region or within a few metres, nearest first.
        step: the episode step.
    """

    node: NodeView
    target: str
    num_detections: int
    mean_confidence: float
    views: int
    frames: tuple[EvidenceFrame, ...] = ()
    region_caption: dict[str, float] = field(default_factory=dict)
    nearby_objects: tuple[str, ...] = ()
    step: int = 0


VerdictDecision = Literal["accepted", "rejected", "undecided"]


@dataclass(frozen=True)
class Verdict:
    """A verifier's answer: ``accepted`` (go there and STOP), ``rejected`` (not until new evidence), or
    ``undecided`` (not now: e.g. too little evidence, or the model call failed), with a one-line reason."""

    decision: VerdictDecision
    reason: str = ""

    @property
    def accepted(self) -> bool:
        return self.decision == "accepted"


@dataclass(frozen=True, eq=False)  # identity equality: it holds arrays
class PredictedRegion:
    """A region a predictor imagines in unknown space (never merged into the observed graph or the maps).

    Attributes:
        region_id: the predictor's id, e.g. ``"pred_0"``.
        floor: floor index.
        caption: room type -> confidence, best first (the paper: top-2, summing to 1).
        center: (3,) world [m].
        reasoning: the predictor's short reason (the paper: at most 20 words).
        objects: typical objects it would hold, with confidence and correlation with the target.
    """

    region_id: str
    floor: int
    caption: dict[str, float]
    center: np.ndarray
    reasoning: str = ""
    objects: tuple[PredictedObject, ...] = ()


@dataclass(frozen=True)
class PredictionRequest:
    """What a predictor is given: the observed graph, the unknown regions to fill, the BEV image, the target.

    Everything is a snapshot taken when the round was asked, safe to read from another thread.

    Attributes:
        graph: the observed scene graph in the paper's prompt JSON form (``graph_to_dict(detail=False)``).
        unknown_regions: the unknown regions near the frontiers
            (:class:`sgnav.imagination.unknown_regions.UnknownRegion`), in prompt order.
        bev_image: (H, W, 3) uint8 BEV image of the floor with the unknown-region centres drawn, or None.
        target: the goal category.
        floor: the floor the agent is on.
        step: the episode step.
        frame: where the BEV image shows the floor (a :class:`sgnav.scene_graph.bev.BevFrame`: world <-> image
            pixels), or None.
    """

    graph: dict[str, Any]
    unknown_regions: Sequence[Any]
    bev_image: np.ndarray | None
    target: str
    floor: int
    step: int
    frame: Any = None


@dataclass(frozen=True, eq=False)  # identity equality: it holds arrays
class MappedFloor:
    """One floor as the agent mapped it during its episode (read-only), for pictures and measures.

    Attributes:
        index: the agent's floor index (0 = the floor it started on, then in the order it entered them).
        base_height: world height of the floor [m].
        grid: the maps' grid (world (x, z) [m] <-> cells).
        explored: (rows, cols) bool, observed cells at the end of the episode.
        occupancy: (rows, cols) bool, obstacle cells at the end of the episode.
        explored_step: (rows, cols) int32, the step each cell was first explored (-1: never), so the map at
            step ``t`` is ``0 <= explored_step <= t``.
    """

    index: int
    base_height: float
    grid: GridSpec
    explored: np.ndarray
    occupancy: np.ndarray
    explored_step: np.ndarray


@dataclass
class EpisodeReport:
    """What an agent reports about its episode (``Agent.episode_report``), for the measures.

    Attributes:
        failure_reason: the agent's own diagnosis of why the episode would fail, should the env judge it so.
        columns: plain JSON counters and labels for the result row (``stop_reason``, ``collisions``, ...).
        scene_graph: the agent's scene graph (observed regions, and its predictions apart), or None.
        decisions: one plain dict per frontier decision (candidates, gains, choice), for artifacts.
        verdicts: one plain dict per verifier verdict (``node_id``, ``category``, ``position`` (3,) world [m],
            ``decision``, ``reason``, ``step``), for measures that judge the verifier.
        retired_predictions: one plain dict per predicted region dropped because its centre was observed
            (``caption``, ``center`` (3,) world [m], ``floor``, ``step``), for measures that judge imagination.
        floors: the agent's maps of the floors it visited, for pictures (empty for an agent without maps).
    """

    failure_reason: str = "unknown"
    columns: dict[str, Any] = field(default_factory=dict)
    scene_graph: Any = None
    decisions: list[dict[str, Any]] = field(default_factory=list)
    verdicts: list[dict[str, Any]] = field(default_factory=list)
    retired_predictions: list[dict[str, Any]] = field(default_factory=list)
    floors: list[MappedFloor] = field(default_factory=list)


@dataclass
class EpisodeOutcome:
    """What the measures read when an episode ends: the env's verdict, the agent's report, the telemetry."""

    episode: EpisodeInfo
    metrics: EpisodeMetrics
    report: EpisodeReport
    telemetry: Telemetry
    env: Env


# -- contracts ------------------------------------------------------------------------------------------


@runtime_checkable
class Env(Protocol):
    """Episodes, observations, the task's settings and its verdict (kind ``env``)."""

    def episodes(self) -> list[EpisodeInfo]:
        """All episodes of the configured split, in a fixed order."""

    def task_spec(self) -> TaskSpec:
        """The task's settings (step, turn, tilt, radius, camera, depth range, success distance, budget)."""

    def reset(self, episode_id: str) -> Observation:
        """Start the episode and return the first observation."""

    def step(self, action: Action) -> Observation:
        """Apply one action. After STOP or the step budget the observation has ``done=True``."""

    def episode_metrics(self) -> EpisodeMetrics:
        """The verdict on the current episode (valid once ``done``, or at any time for the current pose)."""

    def ground_truth(self) -> Any:
        """Exact scene facts for oracle plugins and measures only; the agent's own logic never calls this."""

    def close(self) -> None:
        """Release what the env holds (renderers, processes); the runner calls it when the job ends."""


@runtime_checkable
class Agent(Protocol):
    """Maps observations to actions (kind ``agent``).

    An agent may also define ``save_episode_artifacts(directory: Path)``: the runner calls it after the first
    ``artifact_episodes`` episodes of a job, and the tracker logs what it writes; and ``close()``, which the
    runner calls when the job ends (work the agent still runs, such as a model call on a thread of its own,
    ends there).
    """

    def reset(self, episode: EpisodeInfo, observation: Observation) -> None: ...

    def act(self, observation: Observation) -> Action: ...

    def episode_report(self) -> EpisodeReport:
        """The agent's view of the episode that just ended (failure diagnosis, counters, scene graph); called
        once the episode ends, before its row is written: the episode's model work should end here."""


@runtime_checkable
class Tracker(Protocol):
    """Experiment tracking (kind ``tracking``)."""

    def start(self, job: Any, config: dict[str, Any], tags: dict[str, str], episodes: list[EpisodeInfo]) -> None:
        """A job starts (or resumes): ``job`` is a :class:`sgnav.runner.JobInfo`, ``config`` the resolved config
        (secrets not yet redacted: redacting is the tracker's duty), ``tags`` component names and providers,
        ``episodes`` the episodes the job runs (the run's dataset)."""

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
    """Geodesic distances, paths and the next action toward a goal cell on a traversable map (kind ``planner``).

    ``traversable`` is a (rows, cols) bool map of the floor's grid; cells are (row, col). ``map_key`` is any
    hashable that changes whenever ``traversable`` does, so a planner can reuse its distance field.
    """

    def reset(self) -> None: ...

    def distance_field(
        self, traversable: np.ndarray, source: tuple[int, int], resolution: float, map_key: Any = None
    ) -> np.ndarray:
        """Geodesic distance [m] from ``source`` to every cell (``resolution`` [m/cell]); ``inf`` unreachable."""

    def path(
        self,
        traversable: np.ndarray,
        source: tuple[int, int],
        goal: tuple[int, int],
        resolution: float,
        map_key: Any = None,
    ) -> np.ndarray:
        """The planned path from ``source`` to ``goal`` as (n, 2) cells, both ends included; (0, 2) when the
        goal is unreachable."""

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
    """Chooses the frontier to explore next from its gains (kind ``fusion``).

    ``uses_gains`` names the gains it reads (``"exploitation"``, ``"exploration"``): the others are not
    computed, and arrive as ``None``.
    """

    uses_gains: frozenset[str]

    def choose(self, candidates: Sequence[FrontierCandidate]) -> int | None:
        """The index of the chosen candidate, or None to explore nothing (no candidate is worth it)."""


@runtime_checkable
class Verifier(Protocol):
    """Accepts, rejects or defers a detected goal object (kind ``verifier``).

    ``uses_frames`` asks the agent to keep each goal-category node's best frames with their boxes
    (``VerificationRequest.frames``); verifiers that judge the evidence counts alone set it ``False``.
    """

    uses_frames: bool

    def verify(self, request: VerificationRequest) -> Verdict: ...


@runtime_checkable
class Predictor(Protocol):
    """Imagines regions and objects in unknown space near the frontiers (kind ``predictor``).

    What it returns is never merged into the observed graph or the maps; it feeds the exploitation gain only.
    ``predict`` may run on a worker thread (the agent keeps moving meanwhile): it must not touch the agent's
    state, only its request. ``imagines`` is ``False`` for a predictor that never imagines anything (the
    scheduler then never builds a request). ``slow`` says whether a round takes long (a model call: the
    scheduler runs it on a worker thread by default) or milliseconds (a computation: run in the step, so that
    runs are reproducible).
    """

    imagines: bool
    slow: bool

    def reset(self, episode: EpisodeInfo) -> None: ...

    def predict(self, request: PredictionRequest) -> list[PredictedRegion]: ...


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
    """Semantic relevance ``u_s(node, target)`` of scene-graph nodes to the goal category (kind ``score``).

    ``uses_crops`` asks the agent to keep image crops of the object nodes (``NodeView.crops``, CLIP-V);
    label-only scores set it ``False``.
    """

    uses_crops: bool

    def score(self, nodes: Sequence[NodeView], target: str) -> list[float]:
        """One value in [0, 1] per node, in the order of ``nodes``: how strongly the node suggests that
        ``target`` is near it."""


@runtime_checkable
class Measure(Protocol):
    """Per-episode columns of the result row, and their run-level summary (kind ``measure``).

    Modelled on habitat-lab's measures: ``reset`` when an episode starts, ``update`` after every step,
    ``metrics`` when it ends. A measure may read the env's ground truth (``ctx.env``): it is a metric, never
    an input of the agent.
    """

    def reset(self, episode: EpisodeInfo) -> None: ...

    def update(self, action: Action, observation: Observation) -> None:
        """After each step: the action taken and the observation it led to."""

    def metrics(self, outcome: EpisodeOutcome) -> dict[str, Any]:
        """This episode's columns (plain JSON values); a column name belongs to one measure only."""

    def summary(self, rows: Sequence[dict[str, Any]]) -> dict[str, float]:
        """Run-level metrics from the rows of every episode so far (e.g. ``sr``, the mean of ``success``)."""


CONTRACTS: dict[str, type] = {
    "env": Env,
    "agent": Agent,
    "detector": Detector,
    "captioner": Captioner,
    "score": Score,
    "predictor": Predictor,
    "verifier": Verifier,
    "fusion": Fusion,
    "planner": Planner,
    "tracking": Tracker,
    "measure": Measure,
}
"""The contract of each component kind: what building a component checks it against."""
