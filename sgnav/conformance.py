"""Does a built component conform to its kind's contract? Checked once, when it is built.

For every method of the contract (:data:`sgnav.interfaces.CONTRACTS`) the component must have a callable of
that name that accepts the contract's arguments as the core passes them (required ones by position, optional
ones by keyword); for every annotated attribute (``uses_frames``, ``uses_gains``) it must have the attribute.
A mismatch is a :class:`sgnav.errors.ConfigError` with one line naming the component, the method and both
signatures, so a plugin author finds the mistake before the first episode.
"""

from __future__ import annotations

import inspect
from typing import Any

from sgnav.errors import ConfigError
from sgnav.interfaces import CONTRACTS

_PLACEHOLDER = object()


def contract_methods(contract: type) -> dict[str, inspect.Signature]:
    """The contract's public methods -> their signatures without ``self``."""
    methods = {}
    for name, member in vars(contract).items():
        if name.startswith("_") or not inspect.isfunction(member):
            continue
        signature = inspect.signature(member)
        methods[name] = signature.replace(parameters=list(signature.parameters.values())[1:])
    return methods


def contract_attributes(contract: type) -> list[str]:
    """The attributes a contract declares by annotation (e.g. ``uses_frames``)."""
    return [name for name in getattr(contract, "__annotations__", {}) if not name.startswith("_")]


def accepts(implementation: Any, expected: inspect.Signature) -> bool:
    """Whether ``implementation`` can be called with ``expected``'s required arguments by position and its
    optional ones by keyword."""
    try:
        signature = inspect.signature(implementation)
    except (TypeError, ValueError):  # a builtin without a signature: trust it
        return True
    required = [p for p in expected.parameters.values() if p.default is inspect.Parameter.empty]
    optional = [p.name for p in expected.parameters.values() if p.default is not inspect.Parameter.empty]
    try:
        signature.bind(*[_PLACEHOLDER] * len(required), **dict.fromkeys(optional, _PLACEHOLDER))
    except TypeError:
        return False
    return True


def check_conformance(kind: str, component: Any, label: str) -> None:
    """Raise :class:`ConfigError` when ``component`` does not implement the contract of ``kind``.

    ``label`` names the component in the message, e.g. ``"fusion 'nearest' (sgnav 0.1.0 (sgnav_plugins.fusion))"``.
    """
    contract = CONTRACTS.get(kind)
    if contract is None:
        return
    for attribute in contract_attributes(contract):
        if not hasattr(component, attribute):
            raise ConfigError(f"{label} does not conform to the {kind} contract: it has no attribute '{attribute}'")
    for name, expected in contract_methods(contract).items():
        implementation = getattr(component, name, None)
        if not callable(implementation):
            raise ConfigError(f"{label} does not conform to the {kind} contract: it has no method {name}{expected}")
        if not accepts(implementation, expected):
            raise ConfigError(
                f"{label} does not conform to the {kind} contract: method {name}{inspect.signature(implementation)} "
                f"cannot be called as {name}{expected}"
            )
