"""Names that tell variants apart: the values of the keys that vary across a sweep (or across a report's rows).

A multirun's job ``detector.noise=off,episodes.limit=2`` of the sweep ``-m detector.noise=off,on
episodes.limit=2`` is named ``noise=off``: only the swept keys count, each shortened to the last parts of its
dotted path that no other swept key ends with (``fusion.threshold`` and ``score.threshold`` stay whole).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

SWEEP_CONFIG_FILE = "multirun.yaml"  # Hydra's sweepers save the sweep's config here before any job starts
_ESCAPED = re.compile(r"\\(.)")


def override_key(override: str) -> str:
    """``++detector.noise=off`` -> ``detector.noise`` (the key without Hydra's +, ++ and ~ prefixes)."""
    return override.lstrip("+~").partition("=")[0]


def override_values(overrides: Iterable[str]) -> dict[str, str]:
    """Each override's key and value as written, Hydra's escapes (``sqlite\\:``) removed."""
    values = {}
    for override in overrides:
        key, _, value = override.lstrip("+~").partition("=")
        values[key] = _ESCAPED.sub(r"\1", value)
    return values


def short_keys(keys: Iterable[str]) -> dict[str, str]:
    """Each key's shortest tail of dotted parts that is not also a tail of another key:
    ``{detector.noise, fusion.threshold, score.threshold}`` -> ``noise``, ``fusion.threshold``,
    ``score.threshold``."""
    unique = sorted(set(keys))
    parts = {key: key.split(".") for key in unique}
    short = {}
    for key in unique:
        for length in range(1, len(parts[key]) + 1):
            tail = parts[key][-length:]
            if not any(other != key and parts[other][-length:] == tail for other in unique):
                break
        short[key] = ".".join(tail)
    return short


def variant_name(values: Mapping[str, str], keys: Sequence[str]) -> str:
    """``short key=value`` of ``keys`` (in sorted key order, joined by commas); secret-looking keys redacted;
    ``default`` when ``keys`` is empty."""
    from sgnav.secrets import REDACTED, is_secret_key

    short = short_keys(keys)
    parts = [
        f"{short[key]}={REDACTED if is_secret_key(key) else values.get(key, '')}" for key in sorted(short)
    ]
    return ",".join(parts) or "default"


def swept_keys(sweep_dir: Path) -> list[str]:
    """The keys a multirun sweeps over (several values, a range or an interval), read from the sweep config
    that Hydra's sweeper saved in ``sweep_dir``: the command line's overrides and ``hydra.sweeper.params``.
    Keys of ``hydra`` itself (launcher settings) are left out. Empty when the file is missing or unreadable:
    callers then fall back to the full override names."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    path = Path(sweep_dir) / SWEEP_CONFIG_FILE
    try:
        hydra_node = OmegaConf.load(path).hydra
        overrides = list(hydra_node.overrides.task)
        params = hydra_node.sweeper.get("params") or {}
        overrides += [f"{key}={value}" for key, value in params.items()]
        parsed = OverridesParser.create().parse_overrides(overrides)
    except (OSError, OmegaConfBaseException, HydraException):
        return []
    keys = {override_key(o.get_key_element()) for o in parsed if o.is_sweep_override()}
    return sorted(key for key in keys if key and not key.startswith("hydra"))


def run_label(values: Mapping[str, str], keys: Sequence[str], groups: Sequence[str] = ()) -> str:
    """The MLflow run name of a sweep's job, short enough for the UI's Run Name column: the value alone when one
    key varies (``-m experiment=baseline,sgimaginenav`` -> ``baseline``, ``sgimaginenav``; ``-m
    detector.noise=off,on`` -> ``off``, ``on``: the sweep's parent and ``sgnav.overrides`` say what it sets);
    otherwise the value alone for the one swept config group, first, and the short ``key=value`` of every other
    swept key: ``-m experiment=baseline,exploit env.seed=0,1`` -> ``baseline,seed=0``. With two swept groups
    each is ``key=value``. ``default`` when ``keys`` is empty."""
    from sgnav.secrets import REDACTED, is_secret_key

    chosen = [key for key in keys if key in set(groups)] if len(keys) > 1 else list(keys)
    bare = chosen[0] if len(chosen) == 1 and not is_secret_key(chosen[0]) else None
    rest = [key for key in keys if key != bare]
    short = short_keys(rest)
    parts = [values.get(bare, "")] if bare is not None else []
    parts += [f"{short[key]}={REDACTED if is_secret_key(key) else values.get(key, '')}" for key in sorted(short)]
    return ",".join(part for part in parts if part) or "default"
