"""The language-model layer: one config, one client, a disk cache for replay, robust answer parsing, faults.

Every model-calling plugin (scene-graph predictor, LLM score, goal verifier) holds an ``llm: LLMConfig`` field
and talks to its model through :class:`LLMClient`. Nothing here imports litellm until a model is first called.
"""

from sgnav.llm.cache import ReplayMissError, ResponseCache
from sgnav.llm.client import Answer, LLMClient, attach_images, png_data_url
from sgnav.llm.config import LLMConfig
from sgnav.llm.faults import FAULT_KINDS, Fault, LLMSetupError
from sgnav.llm.parsing import ParseFailure, extract_json, parse_yes_no, read_yes_no, validation_error

__all__ = [
    "FAULT_KINDS",
    "Answer",
    "Fault",
    "LLMClient",
    "LLMConfig",
    "LLMSetupError",
    "ParseFailure",
    "ReplayMissError",
    "ResponseCache",
    "attach_images",
    "extract_json",
    "parse_yes_no",
    "png_data_url",
    "read_yes_no",
    "validation_error",
]
