"""The ``sgnav`` executable: the Hydra app, plus subcommands that plugins contribute.

    sgnav                                   # the default experiment
    sgnav detector.noise=off episodes.limit=10
    sgnav -m fusion=nearest,other           # a multirun: one MLflow run per job under one parent
    sgnav --cfg job                         # print the composed config
    sgnav plugins                           # registered components, their providers and dependencies
    sgnav plugins --labels                  # the label vocabulary: room types, goal categories, object labels
    sgnav <command> --help                  # a plugin's subcommand (e.g. ``sgnav house``)

User mistakes (unknown component names, bad keys or values, missing optional packages) print one line on
stderr and exit with status 2, without a traceback.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn, cast

from sgnav.commands import Command
from sgnav.context import MEASURES_KEY
from sgnav.errors import ConfigError, RegistryError, SgnavError, one_line
from sgnav.registry import KINDS, SINGLE_CHOICE_KINDS, Registry, default_registry
from sgnav.schema import NAME_KEY, schema_defaults

CONFIG_DIR_ENV = "SGNAV_CONFIG_DIR"
_GROUP_OVERRIDE = re.compile(r"^[+~]{0,2}(?P<group>[A-Za-z_]\w*)(?:@[\w.]+)?=(?P<value>.*)$")
_COMPONENT_KEY_OVERRIDE = re.compile(rf"^(?P<kind>{'|'.join((*SINGLE_CHOICE_KINDS, MEASURES_KEY))})\.[\w.]+=")
_INTERPOLATION = re.compile(r"^\$\{[^${}]*\}$")  # one whole ${...}, e.g. ${oc.env:MY_KEY}
_EMPTY_VALUES = ("", "null", "''", '""')
RUN_NAME_RESOLVER = "sgnav_run_name"
ABLATION_GROUP = "ablation"
"""The config group of sweep presets (``conf/ablation/``)."""
MAX_FOLDER_NAME = 200  # [bytes] below the 255 of common file systems


def run_name(overrides: Sequence[str], exclude_keys: Sequence[str] = ()) -> str:
    """A job's name from its overrides: ``key=value`` sorted and joined by commas, prefixes (+, ++, ~) and
    ``hydra`` settings dropped, secret values and URL credentials redacted, ``/`` written ``-``; ``default`` when
    there are none.
    Used for run directories and MLflow run names."""
    from sgnav.secrets import REDACTED, is_secret_key, redact_text

    parts = []
    for override in overrides:
        key, _, value = override.lstrip("+~").partition("=")
        if key in exclude_keys or key.startswith("hydra"):  # launcher settings do not change results
            continue
        # Hydra hands the overrides over resolved: ${oc.env:...} inside a URL is its secret by now
        shown = REDACTED if is_secret_key(key) else redact_text(value)
        parts.append(f"{key}={shown}".replace("/", "-"))  # one folder level
    return ",".join(sorted(parts)) or "default"


def run_folder_name(overrides: Sequence[str], exclude_keys: Sequence[str] = ()) -> str:
    """:func:`run_name`, cut to fit a file name (255 bytes) with a hash of the whole name keeping it unique."""
    import hashlib

    name = run_name(overrides, exclude_keys)
    if len(name.encode()) <= MAX_FOLDER_NAME:
        return name
    digest = hashlib.sha1(name.encode()).hexdigest()[:12]
    return f"{name.encode()[: MAX_FOLDER_NAME - 14].decode(errors='ignore')}~{digest}"


def register_resolvers() -> None:
    """OmegaConf resolvers the configs use (``${sgnav_run_name:...}`` in ``hydra.run.dir``)."""
    from omegaconf import OmegaConf

    if not OmegaConf.has_resolver(RUN_NAME_RESOLVER):
        OmegaConf.register_new_resolver(
            RUN_NAME_RESOLVER, lambda overrides, exclude=(): run_folder_name(overrides, exclude)
        )


def loosen_component_overrides(args: Sequence[str]) -> list[str]:
    """``detector.foo=1`` -> ``++detector.foo=1``: component keys are checked by the plugin's schema (which names
    the valid keys in its message) instead of failing in Hydra's struct mode with a multi-line error."""
    return ["++" + arg if _COMPONENT_KEY_OVERRIDE.match(arg) else arg for arg in args]


def check_secret_overrides(args: Sequence[str]) -> None:
    """Refuse secrets on the command line (shell history, run names, Hydra's ``.hydra/`` copies and MLflow tags
    would keep them): a value for a secret-looking key, credentials in a URL, the value of a secret environment
    variable. Interpolations such as ``${oc.env:MY_KEY}`` are welcome: they stay unresolved in every copy.
    The messages never show the value."""
    from sgnav.secrets import is_secret_key, scrub, secret_strings, url_userinfos

    secrets = secret_strings()
    for arg in args:
        key, sep, value = arg.lstrip("+~").partition("=")
        if arg.startswith("-") or not sep or value.strip() in _EMPTY_VALUES:
            continue
        unquoted = value.strip().strip("'\"")
        if is_secret_key(key) and not _INTERPOLATION.match(unquoted):
            raise ConfigError(
                f"{key}: secrets are not taken on the command line (they would stay in shell history, run names and "
                f"Hydra's .hydra/ files); export it and name the variable instead: {key}_env=<VARIABLE> where the "
                f"component reads one, else {key}='${{oc.env:<VARIABLE>}}'"
            )
        for userinfo in url_userinfos(unquoted):
            user, colon, password = userinfo.partition(":")
            if not _INTERPOLATION.match(password if colon else user):
                example = "<user>:${oc.env:<VARIABLE>}" if colon else "${oc.env:<VARIABLE>}"
                raise ConfigError(
                    f"{key}: a URL with credentials is not taken on the command line (it would stay in shell history, "
                    f"run names and Hydra's .hydra/ files); export the password and write it as "
                    f"{key}='<scheme>://{example}@<host>/...'"
                )
        if scrub(unquoted, secrets) != unquoted:
            raise ConfigError(
                f"{key}: the value holds the secret of an environment variable; name the variable instead "
                f"({key}_env=<VARIABLE> where the component reads one, else '${{oc.env:<VARIABLE>}}')"
            )


def fail(error: Exception) -> NoReturn:
    from sgnav.secrets import redact_text

    print(f"sgnav: error: {redact_text(one_line(str(error)))}", file=sys.stderr)
    sys.exit(getattr(error, "exit_code", 2))


def find_config_dir() -> Path:
    """``$SGNAV_CONFIG_DIR``, else the ``conf/`` beside the sgnav package (a source checkout), else ``./conf``."""
    candidates: list[str | Path] = [
        os.environ.get(CONFIG_DIR_ENV, ""), Path(__file__).resolve().parents[1] / "conf", Path("conf")
    ]
    for candidate in candidates:
        path = Path(candidate)
        if candidate and (path / "config.yaml").is_file():
            return path.resolve()
    raise SgnavError(f"no conf/config.yaml found; set {CONFIG_DIR_ENV} to the folder that holds it")


def group_options(config_dir: Path, group: str) -> list[str]:
    return sorted(p.stem for p in (config_dir / group).glob("*.yaml"))


def check_group_overrides(args: Sequence[str], registry: Registry, config_dir: Path) -> None:
    """Reject ``kind=<unknown name>`` before Hydra composes, listing the registered names."""
    for arg in args:
        match = _GROUP_OVERRIDE.match(arg)
        if not match or "(" in match["value"]:  # sweep functions such as choice(...) are Hydra's to parse
            continue
        group = match["group"]
        if group in SINGLE_CHOICE_KINDS:
            valid, what = registry.names(group), f"registered {group}s"
        elif (config_dir / group).is_dir():
            valid, what = group_options(config_dir, group), f"available {group} configs"
        else:
            continue
        for value in (v.strip() for v in match["value"].split(",")):
            if value not in valid and value != "null":
                raise ConfigError(f"unknown {group} {value!r}; {what}: {', '.join(valid) or '(none)'}")


def check_override_keys(args: Sequence[str], config_dir: Path) -> None:
    """Catch the override mistakes Hydra reports in several lines: an unknown top-level key, a preset group
    that components choose (``llm``), a comma-separated sweep without ``-m``."""
    import yaml

    primary = yaml.safe_load((config_dir / "config.yaml").read_text()) or {}
    chosen = {next(iter(e)) for e in primary.get("defaults", []) if isinstance(e, dict)}
    top_level = (set(primary) - {"defaults"}) | chosen | set(SINGLE_CHOICE_KINDS) | {"hydra"}
    # a sweep preset (`+ablation=...`) sets hydra.mode to MULTIRUN itself
    multirun = any(arg in ("-m", "--multirun") or arg.startswith(f"+{ABLATION_GROUP}=") for arg in args)
    for arg in args:
        if arg.startswith("-") or "=" not in arg or arg.startswith(("+", "~")):
            continue
        key, _, value = arg.partition("=")
        if "@" in key:  # group@package: a preset chosen for one component, Hydra checks it
            continue
        head = re.split(r"[./]", key, maxsplit=1)[0]
        if head not in top_level and (config_dir / head).is_dir():
            raise ConfigError(
                f"'{key}' is not chosen at the top level: each component picks its own {head} preset, "
                f"e.g. {head}@score.{head}={next(iter(group_options(config_dir, head)), '<preset>')}"
            )
        if head not in top_level:
            raise ConfigError(
                f"unknown key '{key}'; top-level keys: {', '.join(sorted(top_level))} (add a new key with +{arg})"
            )
        if not multirun and "," in re.sub(r"\[.*?\]|\(.*?\)|'.*?'|\".*?\"", "", value):
            raise ConfigError(f"'{arg}' sweeps several values: add -m (multirun), or quote a value with commas")


def store_plugin_defaults(registry: Registry, config_dir: Path) -> None:
    """Give every registered component without a YAML file a config built from its schema defaults."""
    from hydra.core.config_store import ConfigStore

    store = ConfigStore.instance()
    for spec in registry.specs():
        if (config_dir / spec.kind / f"{spec.name}.yaml").is_file():
            continue
        try:
            defaults = schema_defaults(spec.schema)
        except TypeError as exc:
            raise RegistryError(
                f"{spec.kind} '{spec.name}' ({spec.provider}): schema fields need defaults: {exc}"
            ) from None
        store.store(group=spec.kind, name=spec.name, node={NAME_KEY: spec.name, **defaults}, provider=spec.provider)


def print_plugins(registry: Registry, args: Sequence[str] = ()) -> int:
    """``sgnav plugins [--labels]``: the registered components; with ``--labels``, the label vocabulary."""
    import argparse

    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    parser = argparse.ArgumentParser(prog="sgnav plugins", description="list the registered components")
    parser.add_argument("--labels", action="store_true",
                        help="print the label vocabulary (room types, goal categories, object labels) instead")
    options = parser.parse_args(list(args))
    if options.labels:
        print(format_labels())
        return 0
    table = Table(title="sgnav plugins")
    for column in ("kind", "name", "provider", "dependencies", "description"):
        table.add_column(column)
    for spec in sorted(registry.specs(), key=lambda s: (KINDS.index(s.kind), s.name)):
        missing = spec.missing_requirements()
        deps = f"missing {', '.join(missing)} ({spec.install_hint})" if missing else "ok"
        # Text, not markup: "pip install 'sgnav[clip]'" would lose its [clip] to rich's markup
        table.add_row(*(Text(cell) for cell in (spec.kind, spec.name, spec.provider, deps, spec.description)))
    Console(width=200 if not sys.stdout.isatty() else None).print(table)
    for provider, error in registry.skipped:
        print(f"skipped: {provider}: {error}")
    return 0


def label_vocabulary() -> list[tuple[str, str, tuple[str, ...]]]:
    """(title, where it is defined, labels) of every label set components exchange, as the code defines them."""
    from sgnav.commonsense import OBJECT_VOCABULARY
    from sgnav.types import GOAL_CATEGORIES, REGION_TYPES, UNKNOWN_REGION

    sections = [
        ("room types: region captions and the room keys of captioner / score tables, written with spaces",
         "sgnav.types.REGION_TYPES", REGION_TYPES),
        ("the 17th caption answer, for a room of none of those types", "sgnav.types.UNKNOWN_REGION",
         (UNKNOWN_REGION,)),
        ("goal categories: the targets of ObjectNav episodes", "sgnav.types.GOAL_CATEGORIES", GOAL_CATEGORIES),
        ("object labels the commonsense priors know; any other label gets a flat prior",
         "sgnav.commonsense.OBJECT_VOCABULARY", OBJECT_VOCABULARY),
    ]
    try:  # the built-in simulator's categories: what detector=sim_semantic reports on env=proc_house
        from sgnav_plugins.proc_house.tables import OBJECT_KINDS
    except ImportError:
        return sections
    sections.append((
        "object categories detector=sim_semantic reports on env=proc_house; on env=habitat, the scene's own",
        "sgnav_plugins.proc_house.tables.OBJECT_KINDS, and its stairs",
        tuple(sorted({*OBJECT_KINDS, "stairs"})),  # House.categories() labels every flight "stairs"
    ))
    return sections


def format_labels() -> str:
    """:func:`label_vocabulary` as text: each section's title, then one label per line, exactly as written."""
    blocks = []
    for title, source, labels in label_vocabulary():
        blocks.append("\n".join([f"{title} ({len(labels)}, {source}):", *(f"  {label}" for label in labels)]))
    return "\n\n".join(blocks)


def available_commands(registry: Registry) -> dict[str, Command]:
    builtin = Command("plugins", "list the registered components (--labels: the label vocabulary)",
                      lambda args: print_plugins(registry, args))
    return {builtin.name: builtin, **registry.commands}


def run_app(config_dir: Path) -> None:
    import hydra
    from hydra.errors import HydraException
    from omegaconf import DictConfig, OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    job_entered = False  # in this process: Hydra's own OSErrors (creating the run dir) come before

    @hydra.main(config_path=str(config_dir), config_name="config", version_base="1.3")
    def app(cfg: DictConfig) -> float:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        from sgnav.runner import JobInfo, abandon_job, run_job

        nonlocal job_entered
        job_entered = True
        hydra_cfg = cast(DictConfig, HydraConfig.get())  # typed as Hydra's schema, a DictConfig at run time
        run_dir = Path(hydra_cfg.runtime.output_dir)
        log_file = OmegaConf.select(hydra_cfg, "job_logging.handlers.file.filename")
        launcher_files = [run_dir / p for p in (hydra_cfg.output_subdir, log_file) if p]
        try:  # resolving the overrides and the config runs every ${oc.env:...} they hold
            job = JobInfo(
                run_dir=run_dir,
                run_name=run_name(hydra_cfg.overrides.task, hydra_cfg.job.config.override_dirname.exclude_keys),
                overrides=list(hydra_cfg.overrides.task),
                sweep_dir=Path(hydra_cfg.sweep.dir) if hydra_cfg.mode == RunMode.MULTIRUN else None,
                job_num=int(OmegaConf.select(hydra_cfg, "job.num", default=0) or 0),  # a single run has none
                launcher_files=launcher_files,
            )
            config = cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=True))
        except OmegaConfBaseException as exc:
            abandon_job(run_dir, launcher_files)
            fail(exc)
        try:
            # launchers may run the job in another process: look the registry up there, not in a closure
            summary = run_job(config, job, default_registry())
        except SgnavError as exc:
            fail(exc)
        shown = " ".join(f"{k}={summary[k]:.3f}" for k in ("sr", "spl", "soft_spl") if k in summary)
        print(f"sgnav: {job.run_name}: {summary.get('episodes', 0)} episodes {shown} -> {job.run_dir}")
        return float(summary.get("sr", float("nan")))  # the objective a tuning sweeper (Optuna) maximises

    os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra raises its errors to us instead of printing them in many lines
    try:
        app()
    except HydraException as exc:
        fail(ConfigError(hydra_error_line(exc)))
    except OmegaConfBaseException as exc:  # e.g. an ${oc.env:...} in the overrides names an unset variable
        fail(exc)
    except (OSError, ValueError) as exc:  # ValueError: logging could not open the job's log file
        cause = exc if isinstance(exc, OSError) else exc.__cause__
        if job_entered or not isinstance(cause, OSError):
            raise
        fail(SgnavError(
            f"cannot create {cause.filename or 'the run directory'}: {cause.strerror or cause}; run sgnav where it "
            "may write, or set hydra.run.dir (hydra.sweep.dir with -m) to a folder it may write"
        ))


def hydra_error_line(error: Exception) -> str:
    """Hydra's error in one line: ``unknown hydra/launcher 'x'; available: basic, joblib, ...`` for a config
    that is not there, else its first paragraph (without the search path it appends)."""
    from omegaconf.errors import OmegaConfBaseException

    missing, options = getattr(error, "missing_cfg_file", None), getattr(error, "options", None)
    if missing and options:
        group, _, name = str(missing).rpartition("/")
        return f"unknown {group} {name!r}; available: {', '.join(options)}"
    line = str(error).split("\n\n")[0]
    if isinstance(error.__cause__, OmegaConfBaseException):
        line += f": {error.__cause__}"
    return line


def main(argv: Sequence[str] | None = None) -> None:
    if argv is not None:
        sys.argv = [sys.argv[0], *argv]
    args = sys.argv[1:]
    try:
        registry = default_registry()
        commands = available_commands(registry)
        if args and args[0] in commands:
            sys.exit(commands[args[0]].run(list(args[1:])))
        check_secret_overrides(args)  # first: the other checks quote the overrides they refuse
        config_dir = find_config_dir()
        check_override_keys(args, config_dir)
        check_group_overrides(args, registry, config_dir)
        store_plugin_defaults(registry, config_dir)
    except SgnavError as exc:
        fail(exc)
    sys.argv = [sys.argv[0], *loosen_component_overrides(args)]
    register_resolvers()
    run_app(config_dir)


if __name__ == "__main__":
    main()
