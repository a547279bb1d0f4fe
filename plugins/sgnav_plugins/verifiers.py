"""Verifier ``none``: every detected goal object is accepted as it is (no context check).

The context-aware goal verifier of the full method registers next to it under another name.
"""

from __future__ import annotations

from dataclasses import dataclass

from sgnav import ComponentSpec, hookimpl
from sgnav.interfaces import Verdict, VerificationRequest


@dataclass
class NoVerifierConfig:
    """``none`` has no parameters."""


class AcceptAll:
    def verify(self, request: VerificationRequest) -> Verdict:
        return Verdict("accepted", "no verification")


def build(config: NoVerifierConfig, ctx) -> AcceptAll:
    return AcceptAll()


@hookimpl
def sgnav_register_components():
    return [
        ComponentSpec(
            kind="verifier",
            name="none",
            factory=build,
            schema=NoVerifierConfig,
            description="accept every detected goal object (no verification)",
        )
    ]
