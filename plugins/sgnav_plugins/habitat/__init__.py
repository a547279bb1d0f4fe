"""``env=habitat``: sgnav on habitat-lab's ``habitat.Env``, judged by habitat-lab's own ObjectNav measures; the
``ProcHouseSim-v0`` habitat-lab simulator backed by proc_house; ``SgnavHabitatAgent``, the configured sgnav agent as
a habitat-lab ``Agent``. habitat-lab is imported only when the env is built (``pip install -e ".[habitat]"``, then
habitat-lab itself with ``--no-deps``: see README, env=habitat)."""

from sgnav import ComponentSpec, hookimpl


@hookimpl
def sgnav_register_components():
    from .config import HabitatEnvConfig

    return [
        ComponentSpec(
            kind="env", name="habitat", factory=build_env, schema=HabitatEnvConfig,
            description="habitat-lab's habitat.Env (ObjectNav task and measures); proc_house scenes on ProcHouseSim-v0",
        ),
    ]


def build_env(config, ctx):
    """Factory of ``env=habitat``; habitat-lab is imported here, not when the plugin registers."""
    from .env import HabitatEnv

    return HabitatEnv(config)
