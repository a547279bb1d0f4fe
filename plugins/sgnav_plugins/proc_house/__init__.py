"""The embedded simulator ``env=proc_house`` (procedural multi-floor houses, habitat ObjectNav rules), its
shortest-path ``agent=oracle`` and the ``sgnav house`` command that draws a house."""

from sgnav import ComponentSpec, hookimpl


@hookimpl
def sgnav_register_components():
    from .config import ProcHouseConfig
    from .oracle import OracleConfig, build_oracle

    return [
        ComponentSpec(
            kind="env", name="proc_house", factory=build_env, schema=ProcHouseConfig,
            description="procedurally generated multi-floor houses, RGB-D + semantic, habitat ObjectNav rules",
        ),
        ComponentSpec(
            kind="agent", name="oracle", factory=build_oracle, schema=OracleConfig,
            description="walks the geodesic path to the nearest goal view point and stops (needs env ground truth)",
        ),
    ]


@hookimpl
def sgnav_register_commands():
    from sgnav.commands import Command

    return [
        Command("house", "draw a proc_house house (top-down per floor) and first-person frames of an episode", run_house),
        Command("episodes", "export proc_house episodes as a habitat ObjectNav dataset (.json/.json.gz)", run_episodes),
    ]


def run_house(args: list[str]) -> int:
    from .viz import run_house_command

    return run_house_command(args)


def run_episodes(args: list[str]) -> int:
    from .habitat_json import run_export_command

    return run_export_command(args)


def build_env(config, ctx):
    """Factory of ``env=proc_house``; the simulator (numba kernels) is imported only when an env is built."""
    from .env import ProcHouseEnv

    return ProcHouseEnv(config)
