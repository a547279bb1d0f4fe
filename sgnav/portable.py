"""Floating-point results that are the same on every CPU, for everything a decision is taken from.

Why: numpy picks its SIMD kernels for ``sin``, ``cos``, ``arctan2``, ``exp``, ``log`` and ``power`` when it
starts, by the CPU (AVX-512 kernels where the CPU has them, AVX2 or plain C elsewhere: see
``np.show_runtime()``), and the kernels agree to a few units in the last place (ulp), not bit for bit. BLAS
kernels (``@``, ``np.dot``, ``np.linalg``) are chosen the same way (OpenBLAS's core type) and sum in different
orders. A map cell on the edge of a view fan then comes out explored on one machine and unknown on another, and
the episode's path parts there: baseline episode ``val_0_0000_03`` ended after 139 steps with AVX-512 and after
123 without (``NPY_DISABLE_CPU_FEATURES=X86_V4``). IEEE-754 makes ``+ - * /`` and ``sqrt`` correctly rounded on
every CPU, so only the rest needs care:

- :func:`snap` rounds a result to :data:`SIGNIFICANT_BITS` significant bits, far above the kernels' few-ulp
  disagreement: two machines' values round to the same number unless the exact value lies within a few ulp of
  a rounding boundary (about one value in 2^30). The trigonometric and exponential functions here are numpy's,
  snapped.
- :func:`hypot`, :func:`norm`, :func:`dot` and :func:`rotate` use the basic operations alone, in a fixed order.

Use these (not ``np.sin``, ``np.linalg.norm``, ``@``) in the agent's mapping, scene graph and decisions, and
:func:`snap` on any other result computed by a CPU-dependent kernel (a BLAS call, a torch model's output).
``tests/test_portable.py`` checks the functions; ``tests/test_platform_independence.py`` replays the pinned
episodes with numpy's and OpenBLAS's CPU dispatch restricted.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import ArrayLike

from sgnav import fast_paths

SIGNIFICANT_BITS = 30  # of float64's 53: 2^-30 ~ 1e-9 relative, 5 nm at 5 m


def snap(values: ArrayLike) -> np.ndarray:
    """``values`` (float64) rounded to :data:`SIGNIFICANT_BITS` significant bits (exact: frexp, rint, ldexp)."""
    mantissa, exponent = np.frexp(np.asarray(values, dtype=np.float64))
    return np.ldexp(np.rint(np.ldexp(mantissa, SIGNIFICANT_BITS)), exponent - SIGNIFICANT_BITS)


def sin(angle: ArrayLike) -> np.ndarray:
    """sin of ``angle`` [rad], snapped."""
    return snap(np.sin(np.asarray(angle, dtype=np.float64)))


def cos(angle: ArrayLike) -> np.ndarray:
    """cos of ``angle`` [rad], snapped."""
    return snap(np.cos(np.asarray(angle, dtype=np.float64)))


def tan(angle: ArrayLike) -> np.ndarray:
    """tan of ``angle`` [rad], snapped."""
    return snap(np.tan(np.asarray(angle, dtype=np.float64)))


def arctan2(y: ArrayLike, x: ArrayLike) -> np.ndarray:
    """The angle [rad] of (x, y), in [-pi, pi], snapped."""
    return snap(np.arctan2(np.asarray(y, dtype=np.float64), np.asarray(x, dtype=np.float64)))


def exp(values: ArrayLike) -> np.ndarray:
    """e to ``values``, snapped."""
    return snap(np.exp(np.asarray(values, dtype=np.float64)))


def log(values: ArrayLike) -> np.ndarray:
    """The natural logarithm of ``values``, snapped."""
    return snap(np.log(np.asarray(values, dtype=np.float64)))


def power(base: ArrayLike, exponent: ArrayLike) -> np.ndarray:
    """``base`` to ``exponent``, snapped."""
    return snap(np.power(np.asarray(base, dtype=np.float64), exponent))


def hypot(dx: ArrayLike, dz: ArrayLike) -> np.ndarray:
    """sqrt(dx^2 + dz^2) from the basic operations (numpy's hypot calls the C library's)."""
    dx, dz = np.asarray(dx, dtype=np.float64), np.asarray(dz, dtype=np.float64)
    return np.sqrt(dx * dx + dz * dz)


def dot(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """The sum over the last axis of ``a * b``, left to right (BLAS's dot sums in a CPU-dependent order)."""
    products = np.asarray(a, dtype=np.float64) * np.asarray(b, dtype=np.float64)
    total = products[..., 0].copy()
    for k in range(1, products.shape[-1]):
        total += products[..., k]
    return total


def norm(vectors: np.ndarray) -> np.ndarray:
    """The Euclidean length over the last axis."""
    return np.sqrt(dot(vectors, vectors))


def rotate_reference(points: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """:func:`rotate` from :func:`dot` (the plain reference of the compiled kernel)."""
    points = np.asarray(points, dtype=np.float64)
    return np.stack([dot(points, row) for row in np.asarray(rotation, dtype=np.float64)], axis=-1)


@numba.njit(cache=True)
def _rotate_kernel(points: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """out[i, j] = (p[i, 0] r[j, 0] + p[i, 1] r[j, 1]) + p[i, 2] r[j, 2]: :func:`dot`'s order, products and sums
    only (numba contracts nothing into fused multiply-adds without ``fastmath``)."""
    n = points.shape[0]
    out = np.empty((n, 3), np.float64)
    for i in range(n):
        p0, p1, p2 = points[i, 0], points[i, 1], points[i, 2]
        for j in range(3):
            total = p0 * rotation[j, 0]
            total += p1 * rotation[j, 1]
            total += p2 * rotation[j, 2]
            out[i, j] = total
    return out


def rotate(points: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """``points @ rotation.T`` for (n, 3) points and a 3x3 rotation, in float64, from the basic operations
    (compiled; the same bits as :func:`rotate_reference`, ``tests/test_portable.py``)."""
    points = np.asarray(points, dtype=np.float64)
    rotation = np.asarray(rotation, dtype=np.float64)
    if not fast_paths.ENABLED or points.ndim != 2 or points.shape[1] != 3 or rotation.shape != (3, 3):
        return rotate_reference(points, rotation)
    return _rotate_kernel(np.ascontiguousarray(points), np.ascontiguousarray(rotation))
