"""A multirun is one comparison: its jobs share one sweep folder, one experiment name and (with MLflow) one parent
run, whatever their presets set.

Before the first job, the Hydra callback :class:`SweepCallback` (``hydra.callbacks.sweep`` in ``conf/config.yaml``,
in the launching process) fixes the sweep's name (:func:`sweep_name`):

1. ``name=`` on the command line (not swept): that name;
2. else, when every job composes the same ``name`` (no swept config group sets another one): that name;
3. else the jobs' names joined by ``-vs-`` in sweep order (``-m experiment=baseline,sgimaginenav`` gives
   ``baseline-vs-sgimaginenav``), when that is at most :data:`MAX_SWEEP_NAME` characters;
4. else the sweep stops with one line before the first job, asking for ``name=``.

Hydra resolves ``hydra.sweep.dir`` (``runs/${name}/multirun``) again for each job, with that job's ``name``; the
callback resolves it once with the sweep's name and hands the jobs that folder as a Hydra override, so the
sweep's config (``multirun.yaml``), its record (:data:`SWEEP_FILE`: name, experiment, overrides, swept config
groups, start time) and every job's run folder lie in one place, with every launcher (the jobs read the overrides
from the launching process's config, also in other processes or on other machines).
"""

from __future__ import annotations

import itertools
import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback

SWEEP_FILE = "sweep.json"
MAX_SWEEP_NAME = 80  # [characters] of a name built from the jobs' names
NAME_KEY = "name"
VS = "-vs-"


@dataclass
class SweepRecord:
    """What the launching process fixed for every job of a multirun (``<sweep dir>/sweep.json``)."""

    name: str  # the sweep's name: its folder runs/<name>/multirun and its experiment
    experiment: str | None = None  # the MLflow experiment of every job (None: each job's tracking.experiment)
    overrides: list[str] = field(default_factory=list)  # the sweep's command-line overrides, as typed
    groups: list[str] = field(default_factory=list)  # the swept keys that choose a config (experiment, fusion)
    started_ms: int = 0  # when the launching process fixed it [ms since the epoch]

    def write(self, sweep_dir: Path) -> None:
        sweep_dir.mkdir(parents=True, exist_ok=True)
        (sweep_dir / SWEEP_FILE).write_text(json.dumps(asdict(self), indent=1))


def read_sweep(sweep_dir: Path | None) -> SweepRecord | None:
    """The record the launching process wrote in ``sweep_dir``; None without one (or when unreadable)."""
    if sweep_dir is None:
        return None
    try:
        values = json.loads((Path(sweep_dir) / SWEEP_FILE).read_text())
        return SweepRecord(**{k: values[k] for k in SweepRecord.__dataclass_fields__ if k in values})
    except (OSError, ValueError, TypeError, KeyError):
        return None


def joined_name(names: list[str]) -> str | None:
    """``baseline-vs-sgimaginenav`` from the jobs' distinct names (in order), or None when it is too long."""
    distinct = list(dict.fromkeys(names))
    joined = VS.join(distinct)
    return joined if len(joined) <= MAX_SWEEP_NAME else None


def quote_override_value(value: str) -> str:
    """A value for Hydra's override grammar, single-quoted with its backslashes and quotes escaped."""
    return "'" + value.replace("\\", "\\\\").replace("'", "\\'") + "'"


def _parsed(overrides: list[str], loader: Any) -> list[Any]:
    from hydra.core.override_parser.overrides_parser import OverridesParser

    return list(OverridesParser.create(config_loader=loader).parse_overrides(overrides))


def _group(override: Any) -> str:
    """``llm`` of ``llm@predictor.llm``, ``experiment`` of ``+experiment``: the key without package or prefix."""
    return str(override.key_or_group).lstrip("+~").split("@")[0]


def task_overrides(config: Any) -> list[str]:
    """The sweep's command-line overrides as typed: ``${oc.env:...}`` unresolved (a secret stays in its variable)."""
    from omegaconf import OmegaConf

    return [str(o) for o in OmegaConf.to_container(config.hydra.overrides.task, resolve=False)]  # type: ignore[union-attr]


def sweep_overrides(config: Any) -> list[str]:
    """The sweep's command-line overrides and its sweeper's ``params`` (as ``key=value``), unresolved."""
    from omegaconf import OmegaConf

    node = config.hydra.sweeper.get("params")
    params = OmegaConf.to_container(node, resolve=False) if OmegaConf.is_config(node) else node
    return task_overrides(config) + [f"{key}={value}" for key, value in dict(params or {}).items()]  # type: ignore[arg-type]


def sweep_name(config: Any, loader: Any) -> tuple[str | None, list[str]]:
    """The sweep's name (None: the jobs' names do not join into one, see the module) and the swept keys that
    choose a config group, from the launching process's config and Hydra's config loader."""
    from hydra.types import RunMode

    parsed = _parsed(sweep_overrides(config), loader)
    groups = set(loader.list_groups("")) - {"hydra"}
    swept = [o for o in parsed if o.is_sweep_override() and not _group(o).startswith("hydra")]
    swept_groups = sorted({o.get_key_element().lstrip("+~") for o in swept if _group(o) in groups})
    if any(not o.is_sweep_override() and _group(o) == NAME_KEY for o in parsed):
        return str(config[NAME_KEY]), swept_groups
    naming = [o for o in swept if _group(o) in groups | {NAME_KEY} and o.is_discrete_sweep()]
    if not naming:
        return str(config[NAME_KEY]), swept_groups
    fixed = [str(o.input_line) for o in parsed if not o.is_sweep_override() and not o.is_hydra_override()]
    choices = [[f"{o.get_key_element()}={value}" for value in o.sweep_string_iterator()] for o in naming]
    names = []
    for combination in itertools.product(*choices):
        composed = loader.load_configuration(
            config_name=config.hydra.job.config_name, overrides=[*fixed, *combination], run_mode=RunMode.RUN
        )
        names.append(str(composed[NAME_KEY]))
    return joined_name(names), swept_groups


def tracked_experiment(config: Any, loader: Any) -> str | None:
    """The experiment every job tracks into: the launching config's ``tracking.experiment`` (``${name}``, the
    sweep's name, unless the command line set it); None when the sweep varies the tracking itself."""
    from omegaconf import OmegaConf

    swept = {o.get_key_element().lstrip("+~") for o in _parsed(sweep_overrides(config), loader)
             if o.is_sweep_override()}
    if swept & {"tracking", "tracking.experiment"}:
        return None
    value = OmegaConf.select(config, "tracking.experiment", default=None)
    return None if value is None else str(value)


def plan_sweep(config: Any) -> SweepRecord:
    """Fix the sweep's name, folder and experiment in the launching process's ``config`` (changed in place: its
    ``name`` and ``hydra.sweep.dir``, and a ``hydra.sweep.dir`` override every job gets) and write its record.

    Raises:
        SystemExit: (2, after one ``sgnav: error:`` line) when the jobs' names join into no name.
    """
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import open_dict, read_write

    loader = GlobalHydra.instance().config_loader()
    try:
        name, groups = sweep_name(config, loader)
    except Exception:  # noqa: BLE001 - a job that cannot compose says why itself, in its one line
        name, groups = str(config[NAME_KEY]), []
    if name is None:
        print("sgnav: error: the jobs of this sweep set different names that join into more than "
              f"{MAX_SWEEP_NAME} characters; name the comparison: name=<name>", file=sys.stderr)
        raise SystemExit(2)
    with read_write(config), open_dict(config):
        config[NAME_KEY] = name
        folder = str(config.hydra.sweep.dir)  # resolved with the sweep's name
        config.hydra.sweep.dir = folder
        config.hydra.overrides.hydra.append(f"hydra.sweep.dir={quote_override_value(folder)}")
    record = SweepRecord(name=name, experiment=tracked_experiment(config, loader),
                         overrides=task_overrides(config), groups=groups,
                         started_ms=int(time.time() * 1000))
    record.write(Path(folder))
    return record


class SweepCallback(Callback):
    """Hydra callback (``hydra.callbacks.sweep``): :func:`plan_sweep` when a multirun starts."""

    def on_multirun_start(self, config: Any, **kwargs: Any) -> None:
        plan_sweep(config)
