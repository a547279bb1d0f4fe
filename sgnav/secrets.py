"""Keeping secrets out of params, tags, artifacts and run names.

A config key looks secret when one of its ``_``-separated words is ``api_key``/``apikey``, ``token``, ``secret``,
``password``/``passwd`` or ``credential(s)`` (so ``max_tokens`` is not, ``access_token`` is). Keys ending in
``_env`` hold the *name* of an environment variable, by convention, and are not secrets.
"""

from __future__ import annotations

import re
from typing import Any

REDACTED = "***"
_SECRET_WORD = re.compile(r"(^|_)(api_?key|apikey|token|secret|password|passwd|credentials?)(_|$)", re.IGNORECASE)


def is_secret_key(key: str) -> bool:
    leaf = key.rsplit(".", 1)[-1]
    return bool(_SECRET_WORD.search(leaf)) and not leaf.lower().endswith("_env")


def flatten(config: Any, prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}``; lists stay values."""
    if not isinstance(config, dict):
        return {prefix: config}
    flat: dict[str, Any] = {}
    for key, value in config.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, dict) and value:
            flat.update(flatten(value, path))
        else:
            flat[path] = value
    return flat


def redact(config: Any, prefix: str = "") -> Any:
    """A copy of a nested config with the values of secret-looking keys replaced by ``***``."""
    if isinstance(config, dict):
        out = {}
        for key, value in config.items():
            path = f"{prefix}.{key}" if prefix else str(key)
            secret = is_secret_key(path) and value not in (None, "", {})
            out[key] = REDACTED if secret else redact(value, path)
        return out
    if isinstance(config, list):
        return [redact(v, prefix) for v in config]
    return config


def secret_values(config: Any) -> set[str]:
    """The string forms of all secret values in a config (to scrub them from free text such as overrides)."""
    flat = flatten(config)
    secret_paths = [k for k in flat if any(is_secret_key(".".join(k.split(".")[: i + 1]))
                                           for i in range(k.count(".") + 1))]
    return {str(flat[k]) for k in secret_paths if flat[k] not in (None, "") and len(str(flat[k])) >= 4}


def scrub(text: str, secrets: set[str]) -> str:
    for value in sorted(secrets, key=len, reverse=True):
        text = text.replace(value, REDACTED)
    return text
