"""The decision layer: goal policies asked in priority order, each proposing a navigation goal or passing.

The agent (:mod:`sgnav.agent`) builds a :class:`~sgnav.decision.situation.Situation` every step and asks its
policies in order: spin (look around) -> stairs (a climb in progress) -> target (a verified goal object:
approach, then STOP) -> frontier (gains, then fusion) -> floor change (start a stair climb). The first goal
proposed is executed; the policy that proposed it owns it and hears back through ``on_unreachable`` (the
planner found no way) and ``on_progress`` (an action toward it was taken).

Modules: :mod:`~sgnav.decision.situation` (the values and the policy contract), one module per policy
(:mod:`~sgnav.decision.spin`, :mod:`~sgnav.decision.stairs`, :mod:`~sgnav.decision.target`,
:mod:`~sgnav.decision.frontier`), the gains (:mod:`~sgnav.decision.exploration`), and stuck detection with the
failure diagnosis (:mod:`~sgnav.decision.progress`). Nothing is imported here, so that any module can use a
decision module without import cycles.
"""
