"""The component registry: every env, detector, planner, ... is a registered (kind, name).

Plugins load through pluggy from the ``sgnav`` entry-point group. Built-in plugins (``sgnav_plugins.*``) are
entry points of the ``sgnav`` distribution itself, so they travel the same path as a third-party package.

``SGNAV_DISABLE_PLUGIN_AUTOLOAD=1`` skips the entry points of every *other* distribution (the built-ins still
load, like pytest's ``PYTEST_DISABLE_PLUGIN_AUTOLOAD``); ``SGNAV_PLUGINS=mod_a,mod_b`` loads modules by name on
top, which is how tests and local experiments add plugins without packaging them.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, cast

import pluggy

from sgnav import hookspecs
from sgnav.errors import ConfigError, MissingDependencyError, RegistryError

ENTRY_POINT_GROUP = "sgnav"
AUTOLOAD_OFF_ENV = "SGNAV_DISABLE_PLUGIN_AUTOLOAD"
EXTRA_PLUGINS_ENV = "SGNAV_PLUGINS"
BUILTIN_DISTRIBUTION = "sgnav"

KINDS: tuple[str, ...] = (
    "env",
    "agent",
    "detector",
    "captioner",
    "score",
    "predictor",
    "verifier",
    "fusion",
    "planner",
    "tracking",
    "measure",
)
"""Component kinds. Each but ``measure`` is also a Hydra config group of the same name (``conf/<kind>/<name>.yaml``)
choosing one component; measures are many at once, a mapping under the top-level ``measures`` node."""

SINGLE_CHOICE_KINDS: tuple[str, ...] = tuple(kind for kind in KINDS if kind != "measure")
"""Kinds of which a config chooses exactly one component (``<kind>: {name: ...}``)."""


@dataclass
class ComponentSpec:
    """What a plugin registers for one component.

    Attributes:
        kind: one of :data:`KINDS`.
        name: registered name, the value users write (``detector=<name>``); also the YAML file stem.
        factory: ``factory(config, ctx) -> component``, ``config`` an instance of ``schema``,
            ``ctx`` a :class:`sgnav.context.BuildContext`.
        schema: a dataclass type: the typed config of the component; every field needs a default.
        requires: import names of optional packages the component needs (checked when it is built).
        install_hint: what to install when ``requires`` is not met, e.g. ``"pip install 'sgnav[clip]'"``.
        description: one line for ``sgnav plugins``.
    """

    kind: str
    name: str
    factory: Callable[..., Any]
    schema: type
    requires: tuple[str, ...] = ()
    install_hint: str = ""
    description: str = ""
    provider: str = field(default="", compare=False)  # "<distribution> <version>" or "<module>", set by the host

    def missing_requirements(self) -> list[str]:
        return [mod for mod in self.requires if importlib.util.find_spec(mod) is None]

    def check_requirements(self) -> None:
        missing = self.missing_requirements()
        if missing:
            hint = self.install_hint or f"pip install {' '.join(missing)}"
            raise MissingDependencyError(
                f"{self.kind} '{self.name}' needs {', '.join(missing)}, which is not installed; run: {hint}"
            )


class Registry:
    """All registered components, indexed by (kind, name)."""

    def __init__(self) -> None:
        self._specs: dict[tuple[str, str], ComponentSpec] = {}
        self.plugin_manager = pluggy.PluginManager(hookspecs.PROJECT_NAME)
        self.plugin_manager.add_hookspecs(hookspecs)

    def add(self, spec: ComponentSpec) -> None:
        if spec.kind not in KINDS:
            raise RegistryError(
                f"plugin {spec.provider or '?'} registers {spec.name!r} under unknown kind {spec.kind!r}; "
                f"valid kinds: {', '.join(KINDS)}"
            )
        key = (spec.kind, spec.name)
        if key in self._specs:
            raise RegistryError(
                f"{spec.kind} '{spec.name}' is registered twice: by {self._specs[key].provider} and by "
                f"{spec.provider}; rename one of them"
            )
        self._specs[key] = spec

    def names(self, kind: str) -> list[str]:
        return sorted(name for (k, name) in self._specs if k == kind)

    def specs(self) -> list[ComponentSpec]:
        return [self._specs[key] for key in sorted(self._specs)]

    def get(self, kind: str, name: str) -> ComponentSpec:
        if kind not in KINDS:
            raise ConfigError(f"unknown component kind {kind!r}; valid kinds: {', '.join(KINDS)}")
        try:
            return self._specs[(kind, name)]
        except KeyError:
            valid = ", ".join(self.names(kind)) or "(none registered)"
            raise ConfigError(f"unknown {kind} {name!r}; registered {kind}s: {valid}") from None

    # -- loading ---------------------------------------------------------------------------------------

    def register_plugin(self, plugin: object, provider: str) -> None:
        """Register a plugin object or module with pluggy (its components are collected by ``collect``)."""
        if not self.plugin_manager.is_registered(plugin):
            self.plugin_manager.register(plugin, name=provider)

    def collect_components(self) -> None:
        """Check that every ``sgnav_*`` hook implementation names a known hook, then call every
        ``sgnav_register_components`` implementation and add what it returns."""
        try:
            self.plugin_manager.check_pending()
        except pluggy.PluginValidationError as exc:
            raise RegistryError(f"{exc}; known hooks: {', '.join(_hook_names())}") from None
        for impl in self.plugin_manager.hook.sgnav_register_components.get_hookimpls():
            specs = cast(list[ComponentSpec], impl.function() or [])
            for spec in specs:
                spec.provider = impl.plugin_name
                self.add(spec)


def _hook_names() -> list[str]:
    return sorted(name for name in vars(hookspecs) if name.startswith(f"{hookspecs.PROJECT_NAME}_"))


def _iter_entry_points(include_third_party: bool) -> Iterable[tuple[importlib.metadata.EntryPoint, str]]:
    """Entry points of the ``sgnav`` group; a distribution found twice on the path counts once, the first
    (as ``importlib.metadata.entry_points`` does: a shadowed copy's entry points may name modules gone)."""
    seen: set[tuple[str, str]] = set()
    seen_distributions: set[str] = set()
    for dist in importlib.metadata.distributions():
        dist_name = dist.metadata["Name"] or ""
        if _normalise(dist_name) in seen_distributions:
            continue
        seen_distributions.add(_normalise(dist_name))
        if not include_third_party and _normalise(dist_name) != BUILTIN_DISTRIBUTION:
            continue
        for ep in dist.entry_points:
            if ep.group != ENTRY_POINT_GROUP or (ep.name, ep.value) in seen:
                continue
            seen.add((ep.name, ep.value))
            yield ep, f"{dist_name} {dist.version} ({ep.value})"


def _normalise(dist_name: str) -> str:
    return dist_name.lower().replace("_", "-")


def load_registry(extra_plugins: Iterable[object] = ()) -> Registry:
    """Build a registry from entry points, ``SGNAV_PLUGINS`` and ``extra_plugins`` (objects or modules)."""
    registry = Registry()
    autoload = os.environ.get(AUTOLOAD_OFF_ENV, "").strip().lower() not in {"1", "true", "yes"}
    for ep, provider in _iter_entry_points(include_third_party=autoload):
        try:
            plugin = ep.load()
        except Exception as exc:  # a broken third-party package must not hide which one it is
            raise RegistryError(
                f"plugin {provider} (entry point '{ep.name} = {ep.value}') failed to import: "
                f"{type(exc).__name__}: {exc}; fix or uninstall it, or set {AUTOLOAD_OFF_ENV}=1"
            ) from None
        registry.register_plugin(plugin, provider)
    for module_name in filter(None, (m.strip() for m in os.environ.get(EXTRA_PLUGINS_ENV, "").split(","))):
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:
            raise RegistryError(
                f"{EXTRA_PLUGINS_ENV} names {module_name!r}, which cannot be imported: {exc}"
            ) from None
        registry.register_plugin(module, module_name)
    for plugin in extra_plugins:
        registry.register_plugin(plugin, getattr(plugin, "__name__", type(plugin).__name__))
    registry.collect_components()
    return registry


_DEFAULT: Registry | None = None


def default_registry() -> Registry:
    """The process-wide registry, loaded on first use."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = load_registry()
    return _DEFAULT
