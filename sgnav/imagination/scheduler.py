"""When the predictor imagines, and how the agent uses what it imagined (paper: "Update mechanism").

Every step, :meth:`PredictionScheduler.tick`, before the goal policies:

1. ``collect``: a finished round's predicted regions replace the world model's predictions (kept apart from
   the observed graph; those whose centre is observed are dropped there);
2. ``due``: the paper's trigger (``interval`` 20 steps, or earlier when a region appears or changes its label)
   or the authors' code's (``interval`` 10 from ``start_step`` 30, and only when the observed graph changed);
3. ``submit``: the request is built on the agent's thread (frontiers -> unknown regions
   (:mod:`sgnav.imagination.unknown_regions`) -> the BEV image with their centres -> the graph's prompt JSON),
   then the predictor runs on a worker thread (``mode: async``: the agent keeps moving with the last finished
   prediction, a slow model never stalls a step) or at once (``mode: sync``: deterministic, for tests and
   replays); ``auto`` (the default) runs a slow predictor (a model) asynchronously and a fast one (the offline
   commonsense) at once. One round is in flight at a time.

A round belongs to the episode that started it. When the episode ends (:meth:`PredictionScheduler.end_episode`,
called by the agent's ``episode_report``, before the runner writes the row) a round still in flight is called
off, not waited for: its answer could no longer help the episode, and waiting for it would cost wall time up to
the model's whole deadline and retries (minutes with the defaults), with the model time the episode still had.
The round's calls run inside a :class:`sgnav.llm.client.CallScope`; ending it is the calls' deadline come early:
the model call in flight is cancelled at once (its connection closed), a wait between retries ends, and the call
ends in the ``abandoned`` fault, which the predictor's fallback meets like any other (it tries no more). The
worker gets :data:`ROUND_GRACE_S` to hand that back (milliseconds, normally), so the episode's row carries the
round's calls, their model time and the fault (``fallback_abandoned``: one per abandoned round, counted by the
scheduler when no call of the round met it, e.g. a round between two calls), and the round counts in
``prediction_abandoned_rounds``. Then the scope is closed: a predictor that still runs (one that does not call
through the model client, or a loaded machine) is left to finish on a thread of its own and nothing it does is
charged or recorded any more, so no call of the round reaches ``calls.jsonl`` after the episode's row or without
it, and none counts in the next episode. The next episode never waits for the old round (``reset`` calls off a
leftover round at once); neither does the job's end (:meth:`PredictionScheduler.close`).

Counted per episode: rounds (finished ones), empty rounds (the predictor imagined nothing: a failed call, an
unusable answer), abandoned rounds (called off at the episode's end), the finished rounds' latency [s] and, for
every step a prediction was used, how many steps old its request was (staleness). The first ``saved_rounds``
rounds of an episode keep their BEV image and parsed prediction for the episode's artifacts.
"""

from __future__ import annotations

import json
import logging
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from sgnav import fast_paths
from sgnav.errors import one_line
from sgnav.frontiers import detect_frontiers
from sgnav.imagination.unknown_regions import identify_unknown_regions
from sgnav.interfaces import PredictedRegion, PredictionRequest
from sgnav.llm.client import CallScope
from sgnav.scene_graph.bev import BevFrame, explored_window, render_bev
from sgnav.scene_graph.serialize import graph_to_dict
from sgnav.telemetry import Telemetry
from sgnav.types import EpisodeInfo
from sgnav.world_model import WorldModel, WorldUpdate

ROUND_GRACE_S = 2.0
"""[s] at an episode's end, how long a called-off round may take to hand back its calls' faults (see the module
docstring); the next episode starts at most this much later."""

ABANDONED_REASON = "the episode ended before its prediction round returned"

log = logging.getLogger("sgnav.imagination")


@dataclass
class UnknownRegionConfig:
    """``agent.prediction.unknown``: unknown-region identification (the authors' code's values)."""

    num_rays: int = 600
    ray_length: float = 3.2  # [m]
    min_area_fraction: float = 0.05
    merge_distance: float = 1.0  # [m]
    nearby_radius: float = 4.0  # [m]
    max_nearby: int = 3

    def __post_init__(self) -> None:
        from sgnav.imagination.unknown_regions import check_parameters

        check_parameters(self.num_rays, self.ray_length, self.min_area_fraction, self.merge_distance,
                         self.nearby_radius, self.max_nearby)


@dataclass
class PredictionConfig:
    """``agent.prediction``: the schedule of imagination rounds (see the module docstring).

    Attributes:
        interval: steps between rounds [steps] (paper: 20; the authors' code: 10).
        start_step: no round before this step (the code: 30).
        on_region_event: a region that appears or changes its label starts a round early (paper).
        only_when_changed: no round unless the observed graph changed since the last one (the code).
        mode: ``async`` (a worker thread: the agent keeps moving), ``sync`` (in the step: reproducible), or
            ``auto``: async for a slow predictor (a model call), sync for one that computes in milliseconds.
        frontier_min_size: smallest frontier whose unknown surroundings are imagined [cells].
        bev_scale: pixels per map cell of the BEV image sent with the prompt.
        saved_rounds: rounds of an episode whose image and prediction are kept for its artifacts.
        unknown: unknown-region identification.
    """

    interval: int = 20
    start_step: int = 0
    on_region_event: bool = True
    only_when_changed: bool = False
    mode: Literal["auto", "async", "sync"] = "auto"
    frontier_min_size: int = 5
    bev_scale: int = 2
    saved_rounds: int = 3
    unknown: UnknownRegionConfig = field(default_factory=UnknownRegionConfig)

    def __post_init__(self) -> None:
        if self.interval < 1:
            raise ValueError(f"prediction.interval={self.interval} must be >= 1 [steps]")
        if self.start_step < 0 or self.saved_rounds < 0 or self.frontier_min_size < 1 or self.bev_scale < 1:
            raise ValueError("prediction.start_step and saved_rounds must be >= 0, frontier_min_size and bev_scale >= 1")


@dataclass
class Round:
    """One imagination round: when it was asked, what it answered, how long it took."""

    step: int
    request: PredictionRequest
    started: float
    result: list[PredictedRegion] | None = None
    latency_s: float = 0.0


@dataclass
class _InFlight:
    """A round on the worker thread: its future, and the scope of its model calls."""

    round: Round
    future: Future
    scope: CallScope


class PredictionScheduler:
    """Runs the ``predictor`` component on the paper's or the code's schedule (see the module docstring)."""

    def __init__(self, config: PredictionConfig, predictor: Any, world: WorldModel, telemetry: Telemetry) -> None:
        self.config = config
        self.predictor = predictor
        self.world = world
        self.telemetry = telemetry
        self._executor = self._new_executor()
        self._pending: _InFlight | None = None
        self.reset(None)

    @staticmethod
    def _new_executor() -> ThreadPoolExecutor:
        return ThreadPoolExecutor(max_workers=1, thread_name_prefix="sgnav-predictor")

    def reset(self, episode: EpisodeInfo | None) -> None:
        """Start an episode: a round still in flight (its episode never ended) is called off, not waited for."""
        self._call_off(grace_s=0.0)
        self.last_request_step = -10**9
        self.last_signature: tuple | None = None
        self.used_step: int | None = None  # the request step of the prediction in use
        self.rounds = 0
        self.empty_rounds = 0
        self.abandoned_rounds = 0
        self.latency_s = 0.0
        self.staleness: list[int] = []
        self.saved: list[Round] = []

    # -- steps ----------------------------------------------------------------------------------------------

    def tick(self, situation: Any, update: WorldUpdate) -> None:
        """Collect a finished round, start a due one (see the module docstring)."""
        with self.telemetry.time("prediction"):
            self.collect()
            if self.used_step is not None and self.world.predictions:
                self.staleness.append(situation.step - self.used_step)
            if self._pending is None and self.due(situation.step, update):
                self.submit(situation)

    def due(self, step: int, update: WorldUpdate) -> bool:
        c = self.config
        if step < c.start_step:
            return False
        if c.only_when_changed and self.graph_signature() == self.last_signature:
            return False
        return step - self.last_request_step >= c.interval or (c.on_region_event and update.region_event)

    def graph_signature(self) -> tuple:
        graph = self.world.scene_graph
        regions = () if graph is None else tuple((r.region_id, r.label) for r in graph.regions.values())
        return regions, len(self.world.objects.nodes)

    def submit(self, situation: Any) -> None:
        request = self.request(situation)
        self.last_request_step = situation.step
        self.last_signature = self.graph_signature()
        if request is None:
            return
        round_ = Round(situation.step, request, time.perf_counter())
        if self.config.mode == "sync" or (self.config.mode == "auto" and not self.predictor.slow):
            self.finish(round_, self.predictor.predict(request))
        else:
            scope = CallScope(self.telemetry.episode_id, ABANDONED_REASON)
            self._pending = _InFlight(round_, self._executor.submit(self._predict, request, scope), scope)

    def _predict(self, request: PredictionRequest, scope: CallScope) -> list[PredictedRegion]:
        """The worker thread's round: the predictor's model calls belong to the round's scope."""
        with scope.active():
            return self.predictor.predict(request)

    def collect(self) -> None:
        if self._pending is None or not self._pending.future.done():
            return
        pending, self._pending = self._pending, None
        pending.scope.close()
        self.finish(pending.round, pending.future.result())  # a setup error raised by the predictor surfaces here

    def end_episode(self) -> None:
        """The episode ended: a round still in flight is called off and charged to it (see the module docstring).

        Raises:
            Exception: what the predictor raised (a setup error), when it raised within the grace.
        """
        if self._pending is None:
            return
        with self.telemetry.time("prediction"):
            self.collect()  # a round that finished since the last step counts as finished
            self._call_off(ROUND_GRACE_S)

    def close(self) -> None:
        """The job ends: a round in flight is called off at once and the worker thread let go. What the round
        raised is logged, not raised: the job's own outcome (and its summary) must not be masked by it."""
        try:
            self._call_off(grace_s=0.0)
        except Exception as exc:  # noqa: BLE001 (the round's answer is discarded anyway)
            log.warning("the prediction round called off at the job's end failed: %s", one_line(str(exc)))
        self._executor.shutdown(wait=False, cancel_futures=True)

    def _call_off(self, grace_s: float) -> None:
        """Call off the round in flight, give it ``grace_s`` [s] to return, and close its scope: whatever it does
        later is charged nowhere. A worker still busy then is left to finish; later rounds get a fresh one."""
        pending, self._pending = self._pending, None
        if pending is None:
            return
        pending.scope.end()
        try:
            pending.future.result(timeout=grace_s)  # what the predictor raised surfaces here
        except TimeoutError:
            log.warning("the prediction round of step %d still runs after its episode ended; its thread is left to "
                        "finish, nothing it does is charged", pending.round.step)
            self._executor.shutdown(wait=False, cancel_futures=True)
            self._executor = self._new_executor()
        finally:
            self.abandoned_rounds += 1
            with pending.scope.lock:
                if not pending.scope.faults["abandoned"] and pending.scope.accepts(self.telemetry):
                    self.telemetry.record_fallback("abandoned")  # no call of the round met the fault: the round did
                pending.scope.close()

    def finish(self, round_: Round, result: list[PredictedRegion]) -> None:
        round_.result = list(result)
        round_.latency_s = time.perf_counter() - round_.started
        self.rounds += 1
        self.empty_rounds += not round_.result
        self.latency_s += round_.latency_s
        if len(self.saved) < self.config.saved_rounds:
            self.saved.append(round_)
        self.world.set_predictions(round_.result)
        self.used_step = round_.step

    def request(self, situation: Any) -> PredictionRequest | None:
        """What the predictor is asked now, or None when no unknown region lies beyond the frontiers."""
        world, nav, c = self.world, situation.nav, self.config
        floor = world.active_floor
        frontiers = detect_frontiers(nav.navigable(), floor.explored, nav.distance("2d"), floor.grid,
                                     floor.base_height, c.frontier_min_size, floor.index)
        if not frontiers:
            return None
        graph = world.scene_graph
        regions = graph.regions_on(floor.index) if graph is not None else []
        labels = {i: node.category for i, node in world.objects.nodes.items()}
        u = c.unknown
        unknown = identify_unknown_regions(
            floor.obstacles(), ~floor.explored, np.array([f.cell for f in frontiers]), floor.grid, regions, labels,
            base_height=floor.base_height, num_rays=u.num_rays, ray_length=u.ray_length,
            min_area_fraction=u.min_area_fraction, merge_distance=u.merge_distance, nearby_radius=u.nearby_radius,
            max_nearby=u.max_nearby,
        )
        if not unknown:
            return None
        window = explored_window(floor.explored)
        frame = BevFrame(floor.grid, window, c.bev_scale)
        image = None
        if graph is not None and floor.index in graph.grids and self.wants_image():
            centres = [[(r.center[0] - floor.grid.origin_x) / floor.grid.resolution,
                        (r.center[2] - floor.grid.origin_z) / floor.grid.resolution] for r in unknown]
            image = np.asarray(render_bev(graph, floor.index, floor.explored, floor.occupancy, centres,
                                          scale=c.bev_scale, window=window))
        snapshot = graph_to_dict(graph, detail=False, include_predicted=False) if graph is not None else {"floors": []}
        return PredictionRequest(snapshot, unknown, image, situation.target, floor.index, situation.step, frame)

    def wants_image(self) -> bool:
        """The BEV image is drawn for the predictor that looks at it (``uses_bev_image``, True when it does not
        say) and for the rounds kept for the artifacts (the first ``saved_rounds``): nothing else reads it.
        Always drawn with ``sgnav.fast_paths.references()``."""
        if not fast_paths.ENABLED:
            return True
        return bool(getattr(self.predictor, "uses_bev_image", True)) or len(self.saved) < self.config.saved_rounds

    # -- report ---------------------------------------------------------------------------------------------

    def columns(self) -> dict[str, Any]:
        return {
            "prediction_rounds": self.rounds,
            "prediction_empty_rounds": self.empty_rounds,
            "prediction_abandoned_rounds": self.abandoned_rounds,
            "prediction_latency_s": round(self.latency_s, 4),
            "prediction_staleness_steps": float(np.mean(self.staleness)) if self.staleness else None,
        }

    def save_rounds(self, directory: Path) -> None:
        """The saved rounds' BEV images (``prediction_<step>.png``) and parsed predictions (``.json``)."""
        from PIL import Image

        for round_ in self.saved:
            stem = directory / f"prediction_{round_.step:03d}"
            if round_.request.bev_image is not None:
                Image.fromarray(round_.request.bev_image).save(stem.with_suffix(".png"))
            regions = [{**asdict(r), "center": [float(v) for v in r.center],
                        "objects": [{**asdict(o), "center": [float(v) for v in o.center]} for o in r.objects]}
                       for r in round_.result or []]
            stem.with_suffix(".json").write_text(json.dumps({"step": round_.step, "regions": regions}, indent=1))
