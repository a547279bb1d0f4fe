"""The switch between the agent's compiled fast paths and the plain references kept beside them.

Every fast path (:mod:`sgnav.morphology`, :func:`sgnav.portable.rotate`, :func:`sgnav.mapping.depth_points`,
:func:`sgnav.stair_discovery.between_known`) gives the same bits as its reference (``tests/test_fast_paths.py``);
the references stay for those tests and for ``benchmarks/bench_agent_rows.py``, which times both in one process:

    with fast_paths.references():
        ...  # every fast path runs its plain reference
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

ENABLED = True
"""False: the fast paths call their references (see :func:`references`)."""


@contextmanager
def references() -> Iterator[None]:
    """Run the plain references instead of the fast paths inside the block."""
    global ENABLED
    previous, ENABLED = ENABLED, False
    try:
        yield
    finally:
        ENABLED = previous
