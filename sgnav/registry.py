"""The component registry: every env, detector, planner, ... is a registered (kind, name).

Plugins load through pluggy from the ``sgnav`` entry-point group. Built-in plugins (``sgnav_plugins.*``) are
entry points of the ``sgnav`` distribution itself, so they travel the same path as a third-party package.

``SGNAV_DISABLE_PLUGIN_AUTOLOAD=1`` skips the entry points of every *other* distribution (the built-ins still
load, like pytest's ``PYTEST_DISABLE_PLUGIN_AUTOLOAD``); ``SGNAV_DISABLE_PLUGINS=name_a,name_b`` skips single
plugins (an entry point's name, its distribution's name or its module); ``SGNAV_PLUGINS=mod_a,mod_b`` loads
modules by name on top, which is how tests and local experiments add plugins without packaging them.

A third-party plugin (another distribution's entry point, or a ``SGNAV_PLUGINS`` module) that fails to import,
whose hook raises, or that registers something inconsistent (a factory that cannot be called as
``factory(config, ctx)``, a schema that is not a dataclass, a name taken, an unknown hook) is skipped as a whole
with one warning line on stderr naming it and the error; the other plugins and every command still work. The
built-in plugins and the plugin objects passed to :func:`load_registry` are strict: their errors raise.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
import importlib.util
import inspect
import os
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import pluggy

from sgnav import hookspecs
from sgnav.commands import Command
from sgnav.errors import ConfigError, MissingDependencyError, RegistryError, one_line

ENTRY_POINT_GROUP = "sgnav"
AUTOLOAD_OFF_ENV = "SGNAV_DISABLE_PLUGIN_AUTOLOAD"
DISABLE_PLUGINS_ENV = "SGNAV_DISABLE_PLUGINS"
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

BUILTIN_COMMANDS: tuple[str, ...] = ("plugins",)
"""Subcommands the CLI itself provides; a plugin's command may not take these names."""

FACTORY_CALL = "factory(config, ctx)"
"""How the host calls a component's factory (:meth:`sgnav.context.BuildContext.build`)."""


@dataclass
class ComponentSpec:
    """What a plugin registers for one component.

    Attributes:
        kind: one of :data:`KINDS`.
        name: registered name, the value users write (``detector=<name>``); also the YAML file stem.
        factory: ``factory(config, ctx) -> component``, ``config`` an instance of ``schema``,
            ``ctx`` a :class:`sgnav.context.BuildContext`; its signature is checked when it is registered.
        schema: a dataclass type: the typed config of the component; every field needs a default (both checked
            when it is registered, see :func:`check_spec`).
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


def check_spec(spec: ComponentSpec) -> None:
    """What a spec must satisfy on its own, checked when it is registered: a known kind, a factory the host can
    call as ``factory(config, ctx)``, a dataclass schema whose fields all have defaults.

    Raises:
        RegistryError: one line naming the component, its provider and what is expected.
    """
    where = f"{spec.kind} '{spec.name}' (plugin {spec.provider or '?'})"
    if spec.kind not in KINDS:
        raise RegistryError(
            f"plugin {spec.provider or '?'} registers {spec.name!r} under unknown kind {spec.kind!r}; "
            f"valid kinds: {', '.join(KINDS)}"
        )
    factory = spec.factory
    if not callable(factory):
        raise RegistryError(
            f"{where}: factory {factory!r} is not callable; expected a callable the host calls as {FACTORY_CALL}"
        )
    signature = _call_signature(factory)
    if signature is not None and not _accepts(signature, 2):
        name = getattr(factory, "__qualname__", None) or type(factory).__name__
        fix = (f"; for a class whose __init__ takes only the config, register factory=lambda config, ctx: "
               f"{name}(config)" if isinstance(factory, type) and _accepts(signature, 1) else "")
        raise RegistryError(
            f"{where}: factory {name}{signature} cannot be called as {FACTORY_CALL} (the validated config and the "
            f"BuildContext); expected a signature like (config, ctx) or (*args){fix}"
        )
    schema = spec.schema
    if not (isinstance(schema, type) and dataclasses.is_dataclass(schema)):
        raise RegistryError(
            f"{where}: schema must be a dataclass type (decorate its class with @dataclass), got {schema!r}"
        )
    required = [f.name for f in dataclasses.fields(schema) if f.init and _has_no_default(f)]
    if required:
        raise RegistryError(
            f"{where}: schema {schema.__name__} field(s) {', '.join(required)} need a default: every field of a "
            f"component config has one (the config group entry is made from them)"
        )


def _has_no_default(f: dataclasses.Field) -> bool:
    return f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING


def _call_signature(factory: Callable[..., Any]) -> inspect.Signature | None:
    """The signature ``factory`` is called with (a class: its ``__init__``'s without ``self``); None for callables
    without a readable one (some builtins and C extensions), which are trusted."""
    try:
        return inspect.signature(factory)
    except (TypeError, ValueError):
        return None


def _accepts(signature: inspect.Signature, positional: int) -> bool:
    try:
        signature.bind(*([None] * positional))
    except TypeError:
        return False
    return True


@dataclass
class _Plugin:
    """A plugin object as loaded: who provides it and whether its errors raise (built-ins) or skip it."""

    obj: object
    provider: str
    strict: bool
    disable_name: str = ""  # what to put in SGNAV_DISABLE_PLUGINS to turn it off


class Registry:
    """All registered components, indexed by (kind, name), and the subcommands plugins contribute.

    Attributes:
        commands: name -> :class:`sgnav.commands.Command` contributed by ``sgnav_register_commands``.
        skipped: (provider, error) of every third-party plugin skipped while loading (each also warned about).
    """

    def __init__(self) -> None:
        self._specs: dict[tuple[str, str], ComponentSpec] = {}
        self._plugins: list[_Plugin] = []
        self.commands: dict[str, Command] = {}
        self.skipped: list[tuple[str, str]] = []
        self.plugin_manager = pluggy.PluginManager(hookspecs.PROJECT_NAME)
        self.plugin_manager.add_hookspecs(hookspecs)

    def add(self, spec: ComponentSpec) -> None:
        check_spec(spec)
        self._check_free(spec, {})
        self._specs[(spec.kind, spec.name)] = spec

    def _check_free(self, spec: ComponentSpec, pending: dict[tuple[str, str], ComponentSpec]) -> None:
        key = (spec.kind, spec.name)
        other = self._specs.get(key) or pending.get(key)
        if other is not None:
            raise RegistryError(
                f"{spec.kind} '{spec.name}' is registered twice: by {other.provider} and by "
                f"{spec.provider}; rename one of them"
            )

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

    def register_plugin(self, plugin: object, provider: str, strict: bool = True, disable_name: str = "") -> None:
        """Register a plugin object or module with pluggy (its components are collected by ``collect``).

        A strict plugin's errors raise :class:`RegistryError`; any other plugin is skipped with a warning."""
        if self.plugin_manager.is_registered(plugin):
            return
        try:
            self.plugin_manager.register(plugin, name=provider)
        except (pluggy.PluginValidationError, ValueError) as exc:  # a hook's arguments differ from its spec
            self.reject(provider, strict, f"{exc}", disable_name)
            return
        self._plugins.append(_Plugin(plugin, provider, strict, disable_name))

    def reject(self, provider: str, strict: bool, error: str, disable_name: str = "") -> None:
        """A plugin is broken: raise for a strict one, else warn in one line and skip it."""
        if strict:
            raise RegistryError(error)
        hint = f"; to silence this, set {DISABLE_PLUGINS_ENV}={disable_name}" if disable_name else ""
        self.skipped.append((provider, one_line(error)))
        named = "the plugin" if provider in error else f"plugin {provider}"  # no name twice in the line
        warn(f"skipping {named}: {error}{hint}")

    def collect_components(self) -> None:
        """Collect every registered plugin's components and commands, plugin by plugin, in registration order:
        its hooks must be known ones, its specs and command names valid and free. A non-strict plugin that
        fails any of this (or whose hook raises) is unregistered and adds nothing."""
        for plugin in self._plugins:
            try:
                specs, commands = self._collect(plugin)
            except RegistryError as exc:
                error = str(exc)
            except Exception as exc:  # a hook that raises
                if plugin.strict:
                    raise
                error = f"a hook raised {type(exc).__name__}: {exc}"
            else:
                self._specs.update(specs)
                self.commands.update(commands)
                continue
            if not plugin.strict:
                self.plugin_manager.unregister(plugin.obj)
            self.reject(plugin.provider, plugin.strict, error, plugin.disable_name)
        self._plugins = []

    def _collect(self, plugin: _Plugin) -> tuple[dict[tuple[str, str], ComponentSpec], dict[str, Command]]:
        for caller in self.plugin_manager.get_hookcallers(plugin.obj) or []:
            impls = [impl for impl in caller.get_hookimpls() if impl.plugin is plugin.obj]
            if not caller.has_spec() and any(not impl.optionalhook for impl in impls):
                raise RegistryError(
                    f"plugin {plugin.provider} implements unknown hook {caller.name!r}; "
                    f"known hooks: {', '.join(_hook_names())}"
                )
        specs: dict[tuple[str, str], ComponentSpec] = {}
        for spec in self._call(plugin, "sgnav_register_components"):
            if not isinstance(spec, ComponentSpec):
                raise RegistryError(
                    f"plugin {plugin.provider}: sgnav_register_components returned {spec!r}, not a ComponentSpec"
                )
            spec.provider = plugin.provider
            check_spec(spec)
            self._check_free(spec, specs)
            specs[(spec.kind, spec.name)] = spec
        commands: dict[str, Command] = {}
        for command in self._call(plugin, "sgnav_register_commands"):
            if not isinstance(getattr(command, "name", None), str) or not callable(getattr(command, "run", None)):
                raise RegistryError(
                    f"plugin {plugin.provider}: sgnav_register_commands returned {command!r}, not a Command"
                )
            name = command.name
            if name in BUILTIN_COMMANDS or name in self.commands or name in commands or "=" in name or not name:
                raise RegistryError(
                    f"plugin {plugin.provider}: command name {name!r} is taken or invalid; pick another"
                )
            commands[name] = command
        return specs, commands

    def _call(self, plugin: _Plugin, hook_name: str) -> list[Any]:
        """What ``plugin``'s implementation of ``hook_name`` returns (``[]`` without one)."""
        for impl in getattr(self.plugin_manager.hook, hook_name).get_hookimpls():
            if impl.plugin is plugin.obj:
                return list(impl.function() or [])
        return []


def warn(message: str) -> None:
    """One warning line on stderr (``sgnav: warning: ...``), secrets redacted."""
    from sgnav.secrets import redact_text

    print(f"sgnav: warning: {redact_text(one_line(message))}", file=sys.stderr)


def _hook_names() -> list[str]:
    return sorted(name for name in vars(hookspecs) if name.startswith(f"{hookspecs.PROJECT_NAME}_"))


def _iter_entry_points(include_third_party: bool) -> Iterable[tuple[importlib.metadata.EntryPoint, str, bool]]:
    """Entry points of the ``sgnav`` group: (entry point, provider, built-in?), the built-ins first; a
    distribution found twice on the path counts once, the first (as ``importlib.metadata.entry_points`` does: a
    shadowed copy's entry points may name modules gone)."""
    seen: set[tuple[str, str]] = set()
    seen_distributions: set[str] = set()
    found = []
    for dist in importlib.metadata.distributions():
        dist_name = dist.metadata["Name"] or ""
        if _normalise(dist_name) in seen_distributions:
            continue
        seen_distributions.add(_normalise(dist_name))
        builtin = _normalise(dist_name) == BUILTIN_DISTRIBUTION
        if not include_third_party and not builtin:
            continue
        for ep in dist.entry_points:
            if ep.group != ENTRY_POINT_GROUP or (ep.name, ep.value) in seen:
                continue
            seen.add((ep.name, ep.value))
            found.append((ep, f"{dist_name} {dist.version} ({ep.value})", builtin))
    found.sort(key=lambda item: not item[2])  # stable: the built-ins first, else in path order
    yield from found


def _normalise(dist_name: str) -> str:
    return dist_name.lower().replace("_", "-")


def disabled_plugins() -> set[str]:
    """The names in ``SGNAV_DISABLE_PLUGINS`` (normalised: lower case, ``-`` for ``_``)."""
    return {_normalise(n.strip()) for n in os.environ.get(DISABLE_PLUGINS_ENV, "").split(",") if n.strip()}


def load_registry(extra_plugins: Iterable[object] = ()) -> Registry:
    """Build a registry from entry points, ``SGNAV_PLUGINS`` and ``extra_plugins`` (objects or modules).

    The built-ins load first, so a third-party plugin that takes a built-in's name is the one skipped."""
    registry = Registry()
    autoload = os.environ.get(AUTOLOAD_OFF_ENV, "").strip().lower() not in {"1", "true", "yes"}
    disabled = disabled_plugins()
    matched: set[str] = set()
    for ep, provider, builtin in _iter_entry_points(include_third_party=autoload):
        names = {_normalise(ep.name), _normalise(ep.module)}
        if not builtin:  # "sgnav" would turn every built-in off
            names.add(_normalise(provider.split(" ", 1)[0]))
        if names & disabled:
            matched |= names & disabled
            continue
        try:
            plugin = ep.load()
        except Exception as exc:  # a broken package must not hide which one it is
            what = "a bug in sgnav" if builtin else "fix or uninstall it"
            registry.reject(
                provider, builtin,
                f"plugin {provider} (entry point '{ep.name} = {ep.value}') failed to import: "
                f"{type(exc).__name__}: {exc}; {what}, or set {DISABLE_PLUGINS_ENV}={ep.name}",
            )
            continue
        registry.register_plugin(plugin, provider, strict=builtin, disable_name=ep.name)
    for module_name in filter(None, (m.strip() for m in os.environ.get(EXTRA_PLUGINS_ENV, "").split(","))):
        if _normalise(module_name) in disabled:
            matched.add(_normalise(module_name))
            continue
        try:
            module = importlib.import_module(module_name)
        except Exception as exc:
            registry.reject(
                module_name, False,
                f"{EXTRA_PLUGINS_ENV} names {module_name!r}, which cannot be imported: {type(exc).__name__}: {exc}",
            )
            continue
        registry.register_plugin(module, module_name, strict=False, disable_name=module_name)
    for plugin in extra_plugins:
        registry.register_plugin(plugin, getattr(plugin, "__name__", type(plugin).__name__))
    registry.collect_components()
    if autoload and disabled - matched:
        warn(
            f"{DISABLE_PLUGINS_ENV} names {', '.join(sorted(disabled - matched))}, which matches no plugin "
            "(an entry point's name, its distribution's name or its module)"
        )
    return registry


_DEFAULT: Registry | None = None


def default_registry() -> Registry:
    """The process-wide registry, loaded on first use."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = load_registry()
    return _DEFAULT
