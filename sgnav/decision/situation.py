"""The values goal policies work with: the step's :class:`Situation`, the :class:`NavGoal` a policy proposes,
and the :class:`GoalPolicy` contract."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from sgnav.frontiers import Frontier
from sgnav.nav_maps import Layers, NavMaps
from sgnav.types import Action, EpisodeInfo, Observation, TaskSpec
from sgnav.world_model import WorldView


@dataclass
class NavGoal:
    """Where the agent heads this step, and which policy owns the goal.

    Exactly one of ``action`` (an action to take as it is: a spin turn, a turn to face the target, STOP, a
    camera tilt) and ``cell`` (a goal cell for the planner) is set.

    Attributes:
        policy: name of the policy that proposed it (``spin``, ``stairs``, ``target``, ``frontier``, ...).
        action: the action to take directly.
        cell: goal (row, col) on the current floor's grid, planned to on the ``layers`` map.
        layers: ``"2d"`` (navigable map) or ``"2.5d"`` (the climbing map, stairs traversable).
        pitch: camera pitch the goal wants [rad]; the agent tilts first when the camera is elsewhere.
        node_id: the target or stair object node.
        frontier: the chosen frontier.
        reason: why the agent stops, when ``action`` is STOP (``target``, ``explored_all``).
    """

    policy: str
    action: Action | None = None
    cell: tuple[int, int] | None = None
    layers: Layers = "2d"
    pitch: float = 0.0
    node_id: int | None = None
    frontier: Frontier | None = None
    reason: str = ""

    def __post_init__(self) -> None:
        if (self.action is None) == (self.cell is None):
            raise ValueError(f"a NavGoal needs exactly one of action and cell (policy {self.policy!r})")


@dataclass
class Situation:
    """What the policies see at one step.

    Attributes:
        observation: this step's observation.
        step: the agent's step count in the episode (1 at the first ``act``).
        episode: the episode's public facts.
        world: the world model, read-only.
        nav: the navigation maps of the current floor.
        task: the env's task settings.
        previous_goal: the goal executed at the previous step (None at the first).
        stuck: set by the agent after a planned action when the agent barely moved over its stuck window.
    """

    observation: Observation
    step: int
    episode: EpisodeInfo
    world: WorldView
    nav: NavMaps
    task: TaskSpec
    previous_goal: NavGoal | None = None
    stuck: bool = False

    @property
    def target(self) -> str:
        """The goal category."""
        return self.observation.goal_category


class GoalPolicy(Protocol):
    """One source of navigation goals.

    Attributes:
        name: the policy's name, written into the goals it proposes (``NavGoal.policy``).
        timing_module: the telemetry module its ``propose`` is timed under (``planning``, ``frontiers``), or
            None when it takes no time worth counting.
    """

    name: str
    timing_module: str | None

    def reset(self, episode: EpisodeInfo) -> None:
        """Forget the last episode."""

    def propose(self, situation: Situation) -> NavGoal | None:
        """A goal for this step, or None to let the next policy propose."""

    def on_unreachable(self, goal: NavGoal, situation: Situation) -> None:
        """The planner found no way to ``goal`` (the agent turns instead; the next step chooses again)."""

    def on_progress(self, goal: NavGoal, situation: Situation) -> None:
        """An action toward ``goal`` was taken (``situation.stuck`` says whether the agent is stuck)."""

    def columns(self) -> dict[str, Any]:
        """Counters for the episode's result row."""
