"""RGB-D and semantic rendering of a box scene: a z-buffer rasteriser with deferred shading (numba).

Steps per frame:
1. camera basis from the pose (yaw about +y, pitch about the camera's right axis);
2. per box: cull boxes of floors other than the camera's and its neighbours, and boxes outside the frustum;
3. per visible face: clip the quad against the near plane, fan it into triangles, rasterise them with edge
   functions, interpolating 1/z (exact z-depth for planar faces) into the depth buffer, and keep the face id;
4. deferred shading per pixel from the face id: material colour x procedural texture (from the world point)
   x Lambert light x distance falloff; semantic id = the box's instance; depth clipped to the sensor range.

Pixel centres lie at integer image coordinates, with the intrinsics of :meth:`CameraIntrinsics.from_hfov`.
Depth pixels outside ``[min_depth, max_depth]`` hold 0.0; background pixels (sky, seen from a balcony)
have depth 0.0 and semantic id 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from sgnav.types import CameraIntrinsics

from .geometry import FACE_NORMALS, BoxScene

NEAR_PLANE = 0.02  # [m]
SKY_RGB = np.array([0.67, 0.78, 0.92])
GROUND_RGB = np.array([0.42, 0.5, 0.33])
LIGHT = np.array([0.35, 0.85, 0.4]) / np.linalg.norm([0.35, 0.85, 0.4])


@dataclass
class Frame:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 [m], 0.0 out of range
    semantic: np.ndarray  # (H, W) int32
    instances: np.ndarray  # ids of the instances in view, 0 (structure) excluded


def camera_basis(yaw: float, pitch: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up, forward) unit vectors in the world frame; yaw 0 looks along -z, positive yaw turns left."""
    cp, sp = math.cos(pitch), math.sin(pitch)
    forward = np.array([-math.sin(yaw) * cp, sp, -math.cos(yaw) * cp])
    right = np.array([math.cos(yaw), 0.0, -math.sin(yaw)])
    return right, np.cross(right, forward), forward


class Renderer:
    """Renders one house; per-level culling masks are computed once."""

    def __init__(self, scene: BoxScene, intrinsics: CameraIntrinsics, min_depth: float, max_depth: float) -> None:
        self.scene = scene
        self.intrinsics = intrinsics
        self.min_depth = min_depth
        self.max_depth = max_depth
        self._level_masks: dict[int, np.ndarray] = {}

    def visible_boxes(self, level: int) -> np.ndarray:
        """Indices of the boxes on ``level`` and the floors right above and below (seen through stair holes)."""
        if level not in self._level_masks:
            self._level_masks[level] = np.flatnonzero(np.abs(self.scene.level - level) <= 1).astype(np.int64)
        return self._level_masks[level]

    def render(self, eye: np.ndarray, yaw: float, pitch: float, level: int) -> Frame:
        k = self.intrinsics
        right, up, forward = camera_basis(yaw, pitch)
        depth = np.full((k.height, k.width), np.inf, dtype=np.float32)
        face = np.full((k.height, k.width), -1, dtype=np.int32)
        s = self.scene
        rasterise(s.lo, s.hi, self.visible_boxes(level), eye, right, up, forward, k.fx, k.fy, k.cx, k.cy, depth, face)
        rgb = np.empty((k.height, k.width, 3), dtype=np.uint8)
        depth_out = np.empty((k.height, k.width), dtype=np.float32)
        semantic = np.empty((k.height, k.width), dtype=np.int32)
        present = np.zeros(int(s.instance.max()) + 1, dtype=np.bool_)
        shade(depth, face, s.face_material, s.instance, s.material_rgb, s.material_pattern, FACE_NORMALS, LIGHT,
              SKY_RGB, GROUND_RGB, eye, right, up, forward, k.fx, k.fy, k.cx, k.cy, self.min_depth, self.max_depth,
              rgb, depth_out, semantic, present)
        present[0] = False
        return Frame(rgb, depth_out, semantic, np.flatnonzero(present))


@numba.njit(cache=True)
def rasterise(lo, hi, boxes, eye, right, up, forward, fx, fy, cx, cy, depth, face):
    """Fill ``depth`` (z-depth [m], inf = empty) and ``face`` (box * 6 + face index) for the listed boxes."""
    height, width = depth.shape
    corners = np.empty((8, 3))
    cam = np.empty((4, 3))
    poly = np.empty((8, 3))
    clipped = np.empty((8, 3))
    screen = np.empty((8, 3))
    tan_x = max(cx, width - 1 - cx) / fx + 0.05
    tan_y = max(cy, height - 1 - cy) / fy + 0.05
    for bi in range(boxes.shape[0]):
        b = boxes[bi]
        # frustum culling on the 8 corners in camera coordinates
        n_behind = 0
        n_left = 0
        n_right = 0
        n_low = 0
        n_high = 0
        for i in range(8):
            px = lo[b, 0] if (i & 1) == 0 else hi[b, 0]
            py = lo[b, 1] if (i & 2) == 0 else hi[b, 1]
            pz = lo[b, 2] if (i & 4) == 0 else hi[b, 2]
            dx = px - eye[0]
            dy = py - eye[1]
            dz = pz - eye[2]
            xc = dx * right[0] + dy * right[1] + dz * right[2]
            yc = dx * up[0] + dy * up[1] + dz * up[2]
            zc = dx * forward[0] + dy * forward[1] + dz * forward[2]
            corners[i, 0] = xc
            corners[i, 1] = yc
            corners[i, 2] = zc
            if zc < NEAR_PLANE:
                n_behind += 1
            if xc < -tan_x * zc:
                n_left += 1
            if xc > tan_x * zc:
                n_right += 1
            if yc < -tan_y * zc:
                n_low += 1
            if yc > tan_y * zc:
                n_high += 1
        if n_behind == 8 or n_left == 8 or n_right == 8 or n_low == 8 or n_high == 8:
            continue
        for f in range(6):
            axis = f // 2
            positive = f % 2 == 1
            if positive and eye[axis] <= hi[b, axis]:
                continue
            if not positive and eye[axis] >= lo[b, axis]:
                continue
            # the face's 4 corners in loop order, from the 8 box corners (bit 0: x, bit 1: y, bit 2: z)
            a1 = (axis + 1) % 3
            a2 = (axis + 2) % 3
            fixed_bit = (1 << axis) if positive else 0
            for q in range(4):
                s1 = 1 if (q == 1 or q == 2) else 0
                s2 = 1 if q >= 2 else 0
                idx = fixed_bit | (s1 << a1) | (s2 << a2)
                cam[q, 0] = corners[idx, 0]
                cam[q, 1] = corners[idx, 1]
                cam[q, 2] = corners[idx, 2]
            n = clip_near(cam, 4, poly, clipped)
            if n < 3:
                continue
            for i in range(n):
                z = clipped[i, 2]
                screen[i, 0] = cx + fx * clipped[i, 0] / z
                screen[i, 1] = cy - fy * clipped[i, 1] / z
                screen[i, 2] = 1.0 / z
            face_id = b * 6 + f
            for i in range(1, n - 1):
                triangle(screen, 0, i, i + 1, depth, face, face_id)


@numba.njit(cache=True)
def clip_near(cam, n, poly, out):
    """Sutherland-Hodgman clip of a polygon against z >= NEAR_PLANE; returns the vertex count in ``out``."""
    for i in range(n):
        poly[i, 0] = cam[i, 0]
        poly[i, 1] = cam[i, 1]
        poly[i, 2] = cam[i, 2]
    count = 0
    for i in range(n):
        j = (i + 1) % n
        zi = poly[i, 2]
        zj = poly[j, 2]
        inside_i = zi >= NEAR_PLANE
        inside_j = zj >= NEAR_PLANE
        if inside_i:
            out[count, 0] = poly[i, 0]
            out[count, 1] = poly[i, 1]
            out[count, 2] = poly[i, 2]
            count += 1
        if inside_i != inside_j:
            t = (NEAR_PLANE - zi) / (zj - zi)
            out[count, 0] = poly[i, 0] + t * (poly[j, 0] - poly[i, 0])
            out[count, 1] = poly[i, 1] + t * (poly[j, 1] - poly[i, 1])
            out[count, 2] = NEAR_PLANE
            count += 1
    return count


@numba.njit(cache=True)
def triangle(screen, i0, i1, i2, depth, face, face_id):
    """Rasterise one triangle (screen x, y, 1/z per vertex) with a depth test at pixel centres.

    The barycentric weights and 1/z are linear in x along a row, so each row's covered span is solved for
    directly and 1/z advances by a constant per pixel.
    """
    height, width = depth.shape
    x0, y0, w0 = screen[i0, 0], screen[i0, 1], screen[i0, 2]
    x1, y1, w1 = screen[i1, 0], screen[i1, 1], screen[i1, 2]
    x2, y2, w2 = screen[i2, 0], screen[i2, 1], screen[i2, 2]
    area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
    if abs(area) < 1e-12:
        return
    min_x = max(0, int(math.ceil(min(x0, min(x1, x2)))))
    max_x = min(width - 1, int(math.floor(max(x0, max(x1, x2)))))
    min_y = max(0, int(math.ceil(min(y0, min(y1, y2)))))
    max_y = min(height - 1, int(math.floor(max(y0, max(y1, y2)))))
    inv_area = 1.0 / area
    # e0 = a0 * x + b0(y), e1 = a1 * x + b1(y), e2 = 1 - e0 - e1 (barycentric weights of vertices 0, 1, 2)
    a0 = -(y2 - y1) * inv_area
    a1 = -(y0 - y2) * inv_area
    a2 = -a0 - a1
    slope_z = a0 * w0 + a1 * w1 + a2 * w2
    tolerance = -1e-7
    for py in range(min_y, max_y + 1):
        b0 = ((x2 - x1) * (py - y1) + (y2 - y1) * x1) * inv_area
        b1 = ((x0 - x2) * (py - y2) + (y0 - y2) * x2) * inv_area
        b2 = 1.0 - b0 - b1
        lo = float(min_x)
        hi = float(max_x)
        empty = False
        for a, b in ((a0, b0), (a1, b1), (a2, b2)):
            if a > 0.0:
                lo = max(lo, (tolerance - b) / a)
            elif a < 0.0:
                hi = min(hi, (tolerance - b) / a)
            elif b < tolerance:
                empty = True
        if empty or lo > hi:
            continue
        start = int(math.ceil(lo))
        stop = int(math.floor(hi))
        inv_z = b0 * w0 + b1 * w1 + b2 * w2 + slope_z * start
        for px in range(start, stop + 1):
            if inv_z > 0.0:
                z = 1.0 / inv_z
                if z < depth[py, px]:
                    depth[py, px] = z
                    face[py, px] = face_id
            inv_z += slope_z


@numba.njit(cache=True)
def texture(pattern, u, v):
    """Brightness factor of a procedural texture at surface coordinates (u, v) [m]."""
    if pattern == 1:  # tiles: 40 cm tiles with grout and a faint checker
        fu = u / 0.4 - math.floor(u / 0.4)
        fv = v / 0.4 - math.floor(v / 0.4)
        if fu < 0.05 or fv < 0.05:
            return 0.72
        return 1.0 if (int(math.floor(u / 0.4)) + int(math.floor(v / 0.4))) % 2 == 0 else 0.92
    if pattern == 2:  # planks: 15 cm boards of varying tone
        board = int(math.floor(u / 0.15))
        if u / 0.15 - board < 0.06:
            return 0.7
        return 0.82 + 0.18 * hash_unit(board, int(math.floor(v / 1.2 + 0.37 * board)))
    if pattern == 3:  # stripes: 10 cm bands
        return 1.0 if int(math.floor(u / 0.1)) % 2 == 0 else 0.86
    if pattern == 4:  # noise: 4 cm speckles
        return 0.86 + 0.14 * hash_unit(int(math.floor(u / 0.04)), int(math.floor(v / 0.04)))
    return 1.0


@numba.njit(cache=True)
def hash_unit(a, b):
    """A deterministic pseudo-random number in [0, 1) from two integers."""
    h = (a * 73856093) ^ (b * 19349663)
    h = (h ^ (h >> 13)) * 1274126177
    return ((h ^ (h >> 16)) & 0xFFFF) / 65536.0


@numba.njit(cache=True)
def shade(depth, face, face_material, instance, material_rgb, material_pattern, normals, light, sky, ground,
          eye, right, up, forward, fx, fy, cx, cy, min_depth, max_depth, rgb, depth_out, semantic, present):
    """Colour, clipped depth and instance id per pixel; ``present[id]`` is set for every instance in view."""
    height, width = depth.shape
    for py in range(height):
        for px in range(width):
            du = (px - cx) / fx
            dv = -(py - cy) / fy
            dir_y = forward[1] + du * right[1] + dv * up[1]
            fid = face[py, px]
            if fid < 0:
                colour = sky if dir_y > 0 else ground
                for ch in range(3):
                    rgb[py, px, ch] = np.uint8(255.0 * colour[ch])
                depth_out[py, px] = 0.0
                semantic[py, px] = 0
                continue
            b = fid // 6
            f = fid - 6 * b
            z = depth[py, px]
            wx = eye[0] + z * (forward[0] + du * right[0] + dv * up[0])
            wy = eye[1] + z * dir_y
            wz = eye[2] + z * (forward[2] + du * right[2] + dv * up[2])
            axis = f // 2
            if axis == 0:
                u, v = wz, wy
            elif axis == 1:
                u, v = wx, wz
            else:
                u, v = wx, wy
            m = face_material[b, f]
            lambert = normals[f, 0] * light[0] + normals[f, 1] * light[1] + normals[f, 2] * light[2]
            brightness = texture(material_pattern[m], u, v) * (0.62 + 0.38 * max(lambert, 0.0)) / (1.0 + 0.035 * z)
            for ch in range(3):
                rgb[py, px, ch] = np.uint8(min(255.0, 255.0 * material_rgb[m, ch] * brightness))
            depth_out[py, px] = z if min_depth <= z <= max_depth else 0.0
            semantic[py, px] = instance[b]
            present[instance[b]] = True
