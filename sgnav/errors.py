"""User-facing errors: the CLI prints them as one line and exits non-zero, without a traceback."""

from __future__ import annotations


class SgnavError(Exception):
    """A mistake the user can fix (bad config value, unknown plugin, missing dependency, ...).

    The message is a single line that names what was wrong and what is allowed.
    """

    exit_code = 2


class ConfigError(SgnavError):
    """A component config does not match its schema, or names an unknown plugin."""


class RegistryError(SgnavError):
    """A plugin registered something inconsistent (e.g. the same kind and name twice)."""


class MissingDependencyError(SgnavError):
    """A component needs an optional package that is not installed."""


def one_line(message: str) -> str:
    """Collapse whitespace so a message always prints as one line."""
    return " ".join(str(message).split())
