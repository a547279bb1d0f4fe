"""What a factory receives besides its own config: a way to build sibling components, and run services."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sgnav.conformance import check_conformance
from sgnav.errors import ConfigError
from sgnav.registry import SINGLE_CHOICE_KINDS, ComponentSpec, Registry
from sgnav.schema import NAME_KEY, validate_config
from sgnav.telemetry import CALLS_FILE, CallLog, Telemetry
from sgnav.types import TaskSpec

ARTIFACTS_DIR = "artifacts"
"""Files components write under ``<run_dir>/artifacts/`` (BEV images, ...) are logged by the tracker."""

MEASURES_KEY = "measures"
"""The config node of the measures: registered measure name -> its config (``measures.habitat: {}``)."""


@dataclass
class BuildContext:
    """Shared by all components of one Hydra job.

    Attributes:
        registry: the loaded registry.
        config: the whole resolved config as plain dicts (``config["detector"]["name"]``, ...).
        run_dir: the job's output directory (results, caches, artifacts).
        telemetry: per-episode accounting; the runner resets it for every episode. Its call log is
            ``<run_dir>/calls.jsonl`` unless one was given (one record per model call, :mod:`sgnav.report.calls`).
        env: the built env, set by the runner before the agent is built (planners and agents read its
            :meth:`task_spec`; oracle plugins and measures its ground truth).
        seed: the job's seed.
        built: kind -> the component built for it. Building a kind again returns the same instance, so the
            components of one agent share it (a score's cache, a planner's distance field).
            :meth:`build_named` builds any registered component by name, a new instance each time.
    """

    registry: Registry
    config: dict[str, Any]
    run_dir: Path
    telemetry: Telemetry = field(default_factory=Telemetry)
    env: Any = None
    seed: int = 0
    built: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.telemetry.call_log is None and self.run_dir is not None:
            self.telemetry.call_log = CallLog(Path(self.run_dir) / CALLS_FILE)

    @property
    def artifacts_dir(self) -> Path:
        """Where components put files for the tracker to log (created on first use)."""
        path = Path(self.run_dir) / ARTIFACTS_DIR
        path.mkdir(parents=True, exist_ok=True)
        return path

    def task_spec(self) -> TaskSpec:
        """The task's settings from the built env (``env.task_spec()``).

        Raises:
            ConfigError: no env was built yet (components that move the agent need one).
        """
        if self.env is None:
            raise ConfigError("no env is built yet: the task's settings (turn angle, agent radius, ...) come from it")
        return self.env.task_spec()

    def spec(self, kind: str) -> ComponentSpec:
        node = self.config.get(kind)
        if not isinstance(node, dict) or NAME_KEY not in node:
            raise ConfigError(f"config has no '{kind}' component (a '{kind}: {{name: ...}}' node)")
        return self.registry.get(kind, node[NAME_KEY])

    def component_config(self, kind: str) -> Any:
        """The validated, typed config of the configured ``kind`` component."""
        spec = self.spec(kind)
        values = {k: v for k, v in self.config[kind].items() if k != NAME_KEY}
        return validate_config(spec.schema, values, kind)

    def measure_configs(self) -> list[tuple[ComponentSpec, Any]]:
        """The configured measures in config order: (spec, validated config) each."""
        node = self.config.get(MEASURES_KEY) or {}
        if not isinstance(node, dict):
            raise ConfigError(f"{MEASURES_KEY} must map measure names to their configs, got {node!r}")
        configured = []
        for name, values in node.items():
            spec = self.registry.get("measure", name)
            configured.append((spec, validate_config(spec.schema, dict(values or {}), f"{MEASURES_KEY}.{name}")))
        return configured

    def validate_all(self) -> None:
        """Check every component node of the config before the first episode (names, keys, types)."""
        for kind in SINGLE_CHOICE_KINDS:
            if kind in self.config:
                self.component_config(kind)
        self.measure_configs()

    def build(self, kind: str) -> Any:
        """The configured component of ``kind``: built on first request (its optional dependencies checked,
        its conformance to the kind's contract checked), the same instance afterwards."""
        if kind in self.built:
            return self.built[kind]
        spec = self.spec(kind)
        component = self._make(spec, self.component_config(kind), kind)
        self.built[kind] = component
        return component

    def build_named(self, kind: str, name: str, /, **overrides: Any) -> Any:
        """A new instance of the registered ``kind`` component ``name``, whichever one the config chooses: for
        wrappers (a detector that filters another detector's output, a measure that runs a detector of its own).

        Its config is its schema's defaults (not a YAML file's) with ``overrides`` on top, checked like any
        config: an unknown key or a wrong type fails with one line naming ``<kind>[<name>].<key>``. Nested
        dataclass fields take dicts. The component is checked like a configured one (optional dependencies,
        the kind's contract) and is not shared: every call builds a new one.

        Example: ``ctx.build_named("detector", "sim_semantic", noise="off")``.

        Raises:
            ConfigError: unknown kind or name (listing the registered ones), or a bad override.
            MissingDependencyError: the component needs an optional package that is not installed.
        """
        spec = self.registry.get(kind, name)
        return self._make(spec, validate_config(spec.schema, dict(overrides), f"{kind}[{name}]"), kind)

    def build_measures(self) -> list[tuple[str, Any]]:
        """Every configured measure, built: (name, measure) in config order."""
        return [(spec.name, self._make(spec, config, "measure")) for spec, config in self.measure_configs()]

    def _make(self, spec: ComponentSpec, config: Any, kind: str) -> Any:
        spec.check_requirements()
        component = spec.factory(config, self)
        check_conformance(kind, component, f"{kind} '{spec.name}' ({spec.provider or 'unregistered'})")
        return component
