"""The decision layer: goal policies asked in priority order, each proposing a navigation goal or passing.

The agent (:mod:`sgnav.agent`) builds a :class:`~sgnav.decision.situation.Situation` every step and asks its
policies in order: spin (look around) -> stairs (a climb in progress) -> target (a verified goal object:
approach, then STOP) -> frontier (gains, then fusion) -> floor change (start a stair climb). The first goal
proposed is executed; the policy that proposed it owns it and hears back through ``on_unreachable`` (the
planner found no way) and ``on_progress`` (an action toward it was taken).
"""

from sgnav.decision.situation import GoalPolicy, NavGoal, Situation

__all__ = ["GoalPolicy", "NavGoal", "Situation"]
