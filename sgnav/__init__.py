"""sgnav: zero-shot object-goal navigation research framework (SGImagineNav and its ablations).

``import sgnav`` stays light: torch, open_clip, litellm and mlflow are imported only by the components that
use them.
"""

from sgnav.errors import ConfigError, MissingDependencyError, RegistryError, SgnavError
from sgnav.hookspecs import hookimpl
from sgnav.registry import KINDS, ComponentSpec

__version__ = "0.1.0"

__all__ = [
    "KINDS",
    "ComponentSpec",
    "ConfigError",
    "MissingDependencyError",
    "RegistryError",
    "SgnavError",
    "__version__",
    "hookimpl",
]
