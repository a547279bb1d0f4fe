"""The embedded simulator (being written)."""

from sgnav import hookimpl


@hookimpl
def sgnav_register_components():
    return []
