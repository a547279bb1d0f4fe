"""What a factory receives besides its own config: a way to build sibling components, and run services."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sgnav.errors import ConfigError
from sgnav.registry import KINDS, ComponentSpec, Registry
from sgnav.schema import NAME_KEY, validate_config
from sgnav.telemetry import Telemetry

ARTIFACTS_DIR = "artifacts"
"""Files components write under ``<run_dir>/artifacts/`` (BEV images, ...) are logged by the tracker."""


@dataclass
class BuildContext:
    """Shared by all components of one Hydra job.

    Attributes:
        registry: the loaded registry.
        config: the whole resolved config as plain dicts (``config["detector"]["name"]``, ...).
        run_dir: the job's output directory (results, caches, artifacts).
        telemetry: per-episode accounting; the runner resets it for every episode.
        env: the built env, set by the runner before the agent is built (oracle plugins use it).
        seed: the job's seed.
    """

    registry: Registry
    config: dict[str, Any]
    run_dir: Path
    telemetry: Telemetry = field(default_factory=Telemetry)
    env: Any = None
    seed: int = 0
    built: set[str] = field(default_factory=set)  # kinds built so far (to tell the user of unused choices)

    @property
    def artifacts_dir(self) -> Path:
        """Where components put files for the tracker to log (created on first use)."""
        path = Path(self.run_dir) / ARTIFACTS_DIR
        path.mkdir(parents=True, exist_ok=True)
        return path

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

    def validate_all(self) -> None:
        """Check every component node of the config before the first episode (names, keys, types)."""
        for kind in KINDS:
            if kind in self.config:
                self.component_config(kind)

    def build(self, kind: str) -> Any:
        """Build the configured component of ``kind`` (checks its optional dependencies first)."""
        spec = self.spec(kind)
        config = self.component_config(kind)
        spec.check_requirements()
        self.built.add(kind)
        return spec.factory(config, self)
