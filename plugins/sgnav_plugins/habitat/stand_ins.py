"""Stand-ins for the four habitat-lab modules that import habitat-sim (or its magnum bindings) with no fallback,
so that ``import habitat`` works without habitat-sim (which is not on PyPI) and ``env=habitat`` can run
habitat-lab's own ObjectNav task and measures on the ``ProcHouseSim-v0`` simulator.

Installed only when habitat-sim is missing (:func:`install_stand_ins` does nothing where it imports), and only
these four: faking ``habitat_sim`` itself would make habitat-lab register its real ``HabitatSim`` built of fake
parts. Each stand-in holds the one name habitat-lab's import path needs from the real module:

- ``habitat.sims.habitat_simulator.object_state_machine``: ``ObjectStateMachine`` (imported by the package's
  ``__init__``; object states are a rearrangement feature);
- ``habitat.core.batch_rendering.env_batch_renderer``: ``EnvBatchRenderer`` (imported by ``habitat.core.vector_env``;
  batch rendering needs habitat-sim's replay renderer);
- ``habitat.tasks.rearrange``: a no-op ``_try_register_rearrange_task`` (``habitat.tasks.registration`` calls it; the
  rearrangement tasks need habitat-sim's physics);
- ``habitat.tasks.rearrange.rearrange_sim``: ``add_perf_timing_func``, a decorator that does nothing (imported by
  ``habitat.gym.gym_wrapper``).

``tests/test_habitat_env.py`` checks that these four are exactly the modules on ``import habitat``'s path that
import habitat-sim, so a habitat-lab release that adds one fails a test instead of failing for users.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import importlib.util
import io
import logging
import os
import sys
import types
from collections.abc import Callable
from typing import Any

from sgnav.errors import MissingDependencyError

HABITAT_LAB_VERSION = "0.3.320260507"
"""The pinned habitat-lab release (PyPI's name for 0.3.3; ``pip install --no-deps``, see ``.ci/run``)."""

INSTALL_HINT = (
    'pip install -c constraints.txt -e ".[habitat]" && pip install -c constraints.txt --no-deps '
    f"habitat-lab=={HABITAT_LAB_VERSION}"
)

STAND_IN_MODULES = (
    "habitat.sims.habitat_simulator.object_state_machine",
    "habitat.core.batch_rendering.env_batch_renderer",
    "habitat.tasks.rearrange",
    "habitat.tasks.rearrange.rearrange_sim",
)
"""The habitat-lab modules replaced when habitat-sim is missing."""

STAND_IN_MARK = "__sgnav_stand_in__"


class ObjectStateMachine:
    """Stand-in: no object states (a rearrangement feature of habitat-sim scenes)."""

    def __init__(self, active_states: Any = None) -> None:
        self.active_states = list(active_states or [])
        self.objects_with_states: dict[str, list[Any]] = {}

    def initialize_object_state_map(self, sim: Any) -> None:
        self.objects_with_states = {}

    def register_object(self, obj: Any) -> None:
        """Nothing to register: no object has states."""

    def update_states(self, sim: Any, dt: float) -> None:
        """No states to update."""


class EnvBatchRenderer:
    """Stand-in: batch rendering needs habitat-sim's replay renderer."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        raise MissingDependencyError(
            "habitat.simulator.renderer.enable_batch_renderer needs habitat-sim (conda install habitat-sim -c conda-forge -c aihabitat)"
        )


def _try_register_rearrange_task() -> None:
    """Stand-in: the rearrangement tasks need habitat-sim's physics; nothing is registered."""


def add_perf_timing_func(*args: Any, **kwargs: Any) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Stand-in: a decorator factory that leaves the function as it is (no perf timing)."""

    def decorator(function: Callable[..., Any]) -> Callable[..., Any]:
        return function

    return decorator


def habitat_sim_installed() -> bool:
    return importlib.util.find_spec("habitat_sim") is not None


def habitat_lab_version() -> str | None:
    """The installed habitat-lab distribution's version, or None."""
    try:
        return importlib.metadata.version("habitat-lab")
    except importlib.metadata.PackageNotFoundError:
        return None


def stand_in_module(name: str, **attributes: Any) -> types.ModuleType:
    module = types.ModuleType(name, f"sgnav stand-in for {name} (habitat-sim is not installed)")
    setattr(module, STAND_IN_MARK, True)
    for key, value in attributes.items():
        setattr(module, key, value)
    return module


def install_stand_ins() -> list[str]:
    """Put the stand-ins in ``sys.modules`` when habitat-sim is missing; the names installed (empty when
    habitat-sim is there, or when habitat was imported already with them)."""
    if habitat_sim_installed():
        return []
    modules = {
        STAND_IN_MODULES[0]: stand_in_module(STAND_IN_MODULES[0], ObjectStateMachine=ObjectStateMachine),
        STAND_IN_MODULES[1]: stand_in_module(STAND_IN_MODULES[1], EnvBatchRenderer=EnvBatchRenderer),
        STAND_IN_MODULES[2]: stand_in_module(STAND_IN_MODULES[2], _try_register_rearrange_task=_try_register_rearrange_task,
                                             __path__=[]),
        STAND_IN_MODULES[3]: stand_in_module(STAND_IN_MODULES[3], add_perf_timing_func=add_perf_timing_func),
    }
    installed = []
    for name, module in modules.items():
        if name not in sys.modules:
            sys.modules[name] = module
            installed.append(name)
    modules[STAND_IN_MODULES[2]].rearrange_sim = modules[STAND_IN_MODULES[3]]  # type: ignore[attr-defined]
    return installed


def import_habitat() -> types.ModuleType:
    """``habitat`` (habitat-lab), with the stand-ins installed first where habitat-sim is missing.

    Raises:
        MissingDependencyError: habitat-lab is not installed (one line naming the install command).
    """
    if "habitat" in sys.modules:
        return sys.modules["habitat"]
    if importlib.util.find_spec("habitat") is None or habitat_lab_version() is None:
        raise MissingDependencyError(f"env=habitat needs habitat-lab; install it with: {INSTALL_HINT}")
    install_stand_ins()
    with contextlib.redirect_stderr(io.StringIO()):  # gym's import-time notice: habitat-lab's gym is pinned
        import habitat
    if "HABITAT_LAB_LOG" not in os.environ:  # habitat-lab logs every dataset and sim it builds, at INFO
        habitat.logger.setLevel(logging.WARNING)
    return habitat
