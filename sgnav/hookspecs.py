"""The hooks a plugin may implement. Every hook name starts with ``sgnav_``.

A plugin is any module (or object) with functions decorated by ``sgnav.hookimpl``::

    from sgnav import hookimpl, ComponentSpec

    @hookimpl
    def sgnav_register_components():
        return [ComponentSpec(kind="detector", name="my_detector", factory=build, schema=MyDetectorConfig)]

and is made known through the ``sgnav`` entry-point group of its distribution (built-in plugins use the same
path, see ``pyproject.toml``), or through ``SGNAV_PLUGINS`` (comma-separated module names).
"""

from __future__ import annotations

import pluggy

PROJECT_NAME = "sgnav"

hookspec = pluggy.HookspecMarker(PROJECT_NAME)
hookimpl = pluggy.HookimplMarker(PROJECT_NAME)


@hookspec
def sgnav_register_components() -> list:  # type: ignore[empty-body]
    """Return a list of :class:`sgnav.registry.ComponentSpec` this plugin provides.

    Called once when the registry loads. A (kind, name) pair registered by two plugins is an error, and so is a
    factory that cannot be called as ``factory(config, ctx)`` or a schema that is not a dataclass type
    (:func:`sgnav.registry.check_spec`): a third-party plugin with such an error is skipped with a warning.
    """


@hookspec
def sgnav_register_commands() -> list:  # type: ignore[empty-body]
    """Return a list of :class:`sgnav.commands.Command`: subcommands of the ``sgnav`` executable.

    ``sgnav NAME args...`` runs the command named NAME instead of the Hydra app. Names must be unique and
    must not contain ``=`` (which would make them look like Hydra overrides).
    """


@hookspec
def sgnav_episode_end(row: dict, run_dir: str) -> None:
    """Called after each finished episode with its result row (already written to ``results.jsonl``).

    Use it for side channels (e.g. live dashboards); it must not change ``row``.
    """
