"""Subcommands of the ``sgnav`` executable, contributed by plugins through ``sgnav_register_commands``."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Command:
    """``sgnav <name> [args...]`` calls ``run(args)``; its return value is the exit status.

    ``run`` parses its own arguments (argparse is fine) and raises :class:`sgnav.errors.SgnavError` for user
    mistakes, which the CLI prints as one line.
    """

    name: str
    help: str
    run: Callable[[list[str]], int]
