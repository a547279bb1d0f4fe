"""Typed component configs: turn a plain config dict into the plugin's schema dataclass, or say what is wrong.

Supported field types: ``bool``, ``int``, ``float`` (an int is accepted), ``str``, ``Literal[...]``,
``X | None``, ``list[X]``, ``tuple[X, ...]``, ``dict[str, X]``, nested dataclasses and ``Any``.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, Literal, Union

from sgnav.errors import ConfigError

NAME_KEY = "name"
"""Every component config node carries its registered name under this key (``detector.name``)."""


def validate_config(schema: type, values: dict[str, Any], where: str) -> Any:
    """Return ``schema(**values)`` after checking keys and types recursively.

    Args:
        schema: a dataclass type.
        values: the component's config, without ``name``.
        where: dotted config path used in messages, e.g. ``"detector"``.

    Raises:
        ConfigError: one line naming the bad key or value and what is allowed.
    """
    if not dataclasses.is_dataclass(schema):
        raise TypeError(f"schema for {where} must be a dataclass, got {schema!r}")
    if not isinstance(values, dict):
        raise ConfigError(f"{where} must be a mapping of {schema.__name__} fields, got {values!r}")
    hints = typing.get_type_hints(schema)
    fields = {f.name: f for f in dataclasses.fields(schema) if f.init}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ConfigError(
            f"unknown key '{_join(where, unknown[0])}'; valid keys for {where or 'the config'}: "
            f"{', '.join(sorted(fields)) or '(none)'}"
        )
    kwargs = {key: _check(hints[key], value, _join(where, key)) for key, value in values.items()}
    try:
        return schema(**kwargs)
    except (TypeError, ValueError) as exc:  # missing required fields, or __post_init__ range checks
        raise ConfigError(f"{where}: {exc}" if where else str(exc)) from None


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _check(tp: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in (a for a in args if a is not type(None)):
            try:
                return _check(arg, value, where)
            except ConfigError as exc:
                errors.append(str(exc))
        if len(errors) == 1:
            raise ConfigError(errors[0])
        raise ConfigError(f"{where}={value!r} is not allowed; expected {_describe(tp)}")
    if origin is Literal:
        if value in args:
            return value
        raise ConfigError(f"{where}={value!r} is not allowed; choose one of: {', '.join(map(str, args))}")
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return validate_config(tp, value, where)
    if origin in (list, tuple) or tp in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}={value!r} must be a list of {_name(args[0]) if args else 'values'}")
        item_type = args[0] if args else Any
        items = [_check(item_type, item, f"{where}[{i}]") for i, item in enumerate(value)]
        return tuple(items) if (origin is tuple or tp is tuple) else items
    if origin is dict or tp is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where}={value!r} must be a mapping")
        value_type = args[1] if len(args) == 2 else Any
        return {str(k): _check(value_type, v, f"{where}.{k}") for k, v in value.items()}
    if tp is bool:
        if isinstance(value, bool):
            return value
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif tp is str:
        if isinstance(value, str):
            return value
    elif isinstance(tp, type) and isinstance(value, tp):
        return value
    raise ConfigError(f"{where}={value!r} has the wrong type: expected {_name(tp)}, got {type(value).__name__}")


def _describe(tp: Any) -> str:
    """Human wording of an allowed type: ``Literal["on", "off"] | bool`` -> ``one of on, off, or true/false``."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (Union, types.UnionType):
        parts = [_describe(a) for a in args if a is not type(None)]
        if type(None) in args:
            parts.append("null")
        return ", or ".join(parts)
    if origin is Literal:
        return "one of " + ", ".join(map(str, args))
    return {bool: "true/false", int: "an integer", float: "a number", str: "a string"}.get(tp, _name(tp))


def _name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def schema_defaults(schema: type) -> dict[str, Any]:
    """The schema's defaults as a plain dict (for generated configs and docs)."""
    return dataclasses.asdict(schema())
