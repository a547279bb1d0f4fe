"""Keeping secrets out of params, tags, artifacts, run names, logs, error messages and the response cache.

A config key looks secret when one of its ``_``-separated words is ``api_key``/``apikey``, ``token``, ``secret``,
``password``/``passwd`` or ``credential(s)`` (so ``max_tokens`` is not, ``access_token`` is). Keys ending in
``_env`` hold the *name* of an environment variable, by convention, and are not secrets.

Free text (a log line, a fault's detail, a model's answer, an error message) goes through :func:`redact_text`,
which removes every secret value known to the process wherever it occurs, and the user-info of every URL.
"""

from __future__ import annotations

import base64
import dataclasses
import logging
import os
import re
import threading
from typing import Any
from urllib.parse import unquote

REDACTED = "***"
_SECRET_WORD = re.compile(r"(^|_)(api_?key|apikey|token|secret|password|passwd|credentials?)(_|$)", re.IGNORECASE)
_SECRET_ENV_WORD = re.compile(
    r"(^|_)(key|api_?key|apikey|token|secret|password|passwd|credentials?)(_|$)", re.IGNORECASE
)
_URL_USERINFO = re.compile(r"(?<![A-Za-z0-9+.-])([A-Za-z][A-Za-z0-9+.-]*+://)([^/?#\s@]*+)@")

MIN_SECRET_CHARS = 4
"""Shorter values are not scrubbed (they would mangle ordinary words); every real key is far longer."""
MIN_GUESSED_SECRET_CHARS = 8
"""The same for variables that are secret by their name only: ``SOME_TOKEN=false`` is no secret."""

_known_key_envs: set[str] = set()
_known_secrets: set[str] = set()
_known_lock = threading.Lock()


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


def is_secret_env_name(name: str) -> bool:
    """An environment variable whose name has a secret word (``key`` included: ``LLM_KEY``), e.g. ``HF_TOKEN``."""
    return bool(_SECRET_ENV_WORD.search(name))


def remember_secrets_of(config: Any) -> None:
    """From now on, :func:`redact_text` also removes the secrets ``config`` names: the values of its key variables
    (every ``*_env`` key, e.g. ``api_key_env``) and the credentials in its URLs. A model client calls this when
    it is built, so that every later log line of the process is scrubbed of the keys it sends.
    """
    names, values = _secrets_named_by(config)
    with _known_lock:
        _known_key_envs.update(names)
        _known_secrets.update(values)


def secret_strings(config: Any = None) -> set[str]:
    """Every string :func:`redact_text` removes now: the values of the remembered key variables, of ``config``'s
    key variables and of every environment variable whose name looks secret; the secret-looking values of
    ``config``; the credentials in the URLs of ``config`` and of remembered configs (``user:password``, the
    password, and the base64 of the Basic-auth header made from them).
    """
    names, values = _secrets_named_by(config) if config is not None else (set(), set())
    with _known_lock:
        names |= _known_key_envs
        values |= _known_secrets
    found = {v for v in values if len(v) >= MIN_SECRET_CHARS}
    found |= {os.environ[n] for n in names if len(os.environ.get(n, "")) >= MIN_SECRET_CHARS}
    found |= {v for n, v in os.environ.items() if is_secret_env_name(n) and len(v) >= MIN_GUESSED_SECRET_CHARS}
    return found


def url_userinfos(text: str) -> list[str]:
    """The user-info (``user:password``, or a lone token) of every URL in ``text``."""
    return [match.group(2) for match in _URL_USERINFO.finditer(text)]


def redact_text(text: str, config: Any = None) -> str:
    """``text`` with every secret of :func:`secret_strings` replaced by ``***``, wherever it occurs, and the
    user-info of every URL removed (``http://user:KEY@host`` -> ``http://***@host``). Linear in ``text``.
    """
    return _redact_with(str(text), secret_strings(config))


def redacted_flat_config(config: dict[str, Any]) -> dict[str, Any]:
    """``config`` flattened (``a.b`` keys) as it may be shown (params, signatures): the values of secret-looking
    keys replaced by ``***``, every string (in lists too) passed through :func:`redact_text`."""
    secrets = secret_strings(config)

    def shown(value: Any) -> Any:
        if isinstance(value, str):
            return _redact_with(value, secrets)
        return [shown(v) for v in value] if isinstance(value, list) else value

    return {key: shown(value) for key, value in flatten(redact(config)).items()}


def _redact_with(text: str, secrets: set[str]) -> str:
    return _URL_USERINFO.sub(lambda m: f"{m.group(1)}{REDACTED}@", scrub(text, secrets))


class RedactingFilter(logging.Filter):
    """A logging filter that passes every record's message through :func:`redact_text`."""

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        redacted = redact_text(message)
        if redacted != message:
            record.msg, record.args = redacted, ()
        return True


def _secrets_named_by(config: Any) -> tuple[set[str], set[str]]:
    """(key variable names, secret values) that ``config`` (a mapping or a dataclass) names."""
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        config = dataclasses.asdict(config)
    flat = flatten(config)
    names = {v for k, v in flat.items() if k.rsplit(".", 1)[-1].endswith("_env") and isinstance(v, str) and v}
    values = secret_values(config)
    for value in flat.values():
        if isinstance(value, str):
            for userinfo in url_userinfos(value):
                values |= _userinfo_forms(userinfo)
    return names, values


def _userinfo_forms(userinfo: str) -> set[str]:
    """How URL user-info can show up in text: as written, decoded, its password, and as a Basic-auth token."""
    user, _, password = userinfo.partition(":")
    forms = {userinfo, unquote(userinfo), password, unquote(password)}
    for pair in (f"{user}:{password}", f"{unquote(user)}:{unquote(password)}"):
        forms.add(base64.b64encode(pair.encode()).decode())
    return {form for form in forms if len(form) >= MIN_SECRET_CHARS}
