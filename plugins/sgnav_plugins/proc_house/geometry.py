"""Axis-aligned box scenes: the one primitive of the simulator, and an exact ray/box intersection.

A house is a list of boxes (walls with door openings, floor and ceiling slabs, stair steps, object parts).
Each box has a material per face, a semantic instance id (0 for structure), the floor it belongs to (for
culling) and a flag telling whether its top is a walkable support (floor slabs and stair steps).

Face order everywhere: ``-x, +x, -y, +y, -z, +z``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

PATTERNS = ("plain", "tiles", "planks", "stripes", "noise")
"""Procedural textures of a material; the renderer knows them by index."""

FACE_NORMALS = np.array(
    [[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]], dtype=np.float64
)


@dataclass
class BoxScene:
    """All boxes of a house as flat arrays (what the numba kernels consume).

    Attributes:
        lo, hi: (N, 3) box corners [m].
        face_material: (N, 6) material index of each face.
        instance: (N,) semantic instance id, 0 = structure (walls, floors, ceilings).
        level: (N,) floor index the box belongs to.
        support: (N,) True where the box's top is a walkable surface.
        material_rgb: (M, 3) float32 base colour in [0, 1].
        material_pattern: (M,) index into :data:`PATTERNS`.
    """

    lo: np.ndarray
    hi: np.ndarray
    face_material: np.ndarray
    instance: np.ndarray
    level: np.ndarray
    support: np.ndarray
    material_rgb: np.ndarray
    material_pattern: np.ndarray

    def __len__(self) -> int:
        return len(self.lo)


class SceneBuilder:
    """Collects boxes and materials while a house is generated."""

    def __init__(self) -> None:
        self._materials: dict[tuple[tuple[int, int, int], str], int] = {}
        self._boxes: list[tuple] = []

    def material(self, rgb: tuple[int, int, int], pattern: str = "plain") -> int:
        red, green, blue = rgb
        key = ((int(red), int(green), int(blue)), pattern)
        return self._materials.setdefault(key, len(self._materials))

    def add_box(
        self,
        lo: tuple[float, float, float],
        hi: tuple[float, float, float],
        material: int | tuple[int, int, int, int, int, int],
        instance: int = 0,
        level: int = 0,
        support: bool = False,
    ) -> None:
        """Add a box; ``material`` is one index for all faces or one per face (``-x, +x, -y, +y, -z, +z``)."""
        if any(high - low <= 1e-9 for low, high in zip(lo, hi)):
            return  # degenerate pieces appear when an opening spans a whole wall
        faces = (material,) * 6 if isinstance(material, (int, np.integer)) else tuple(material)
        self._boxes.append((tuple(lo), tuple(hi), faces, instance, level, support))

    def build(self) -> BoxScene:
        lo, hi, faces, instance, level, support = zip(*self._boxes)
        ordered = sorted(self._materials.items(), key=lambda item: item[1])
        return BoxScene(
            lo=np.array(lo, dtype=np.float64),
            hi=np.array(hi, dtype=np.float64),
            face_material=np.array(faces, dtype=np.int32),
            instance=np.array(instance, dtype=np.int32),
            level=np.array(level, dtype=np.int32),
            support=np.array(support, dtype=bool),
            material_rgb=np.array([rgb for (rgb, _), _ in ordered], dtype=np.float32) / 255.0,
            material_pattern=np.array([PATTERNS.index(p) for (_, p), _ in ordered], dtype=np.int32),
        )


@numba.njit(cache=True)
def ray_box_entry(origin, direction, lo, hi):
    """Slab method: the ray parameter where ``origin + t * direction`` enters the box, or inf (t >= 0)."""
    t_enter = 0.0
    t_exit = np.inf
    for axis in range(3):
        d = direction[axis]
        if abs(d) < 1e-12:
            if origin[axis] < lo[axis] or origin[axis] > hi[axis]:
                return np.inf
            continue
        t0 = (lo[axis] - origin[axis]) / d
        t1 = (hi[axis] - origin[axis]) / d
        if t0 > t1:
            t0, t1 = t1, t0
        t_enter = max(t_enter, t0)
        t_exit = min(t_exit, t1)
        if t_enter > t_exit:
            return np.inf
    return t_enter


@numba.njit(cache=True)
def cast_rays(origins, directions, lo, hi):
    """First box hit by each ray: (t (K,), box index (K,), -1 for none). Brute force over all boxes."""
    n_rays = origins.shape[0]
    t_hit = np.full(n_rays, np.inf)
    box_hit = np.full(n_rays, -1, dtype=np.int64)
    for k in range(n_rays):
        for b in range(lo.shape[0]):
            t = ray_box_entry(origins[k], directions[k], lo[b], hi[b])
            if t < t_hit[k]:
                t_hit[k] = t
                box_hit[k] = b
    return t_hit, box_hit
