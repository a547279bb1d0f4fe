"""A hand-made box world for the navigation tests: a floor plane and axis-aligned boxes, ray-cast to depth.

It is a test fake: small rooms built from boxes, rendered to depth and instance images with the habitat
camera conventions of ``sgnav.types``, and a kinematic agent that moves 0.25 m or turns 30 degrees, blocked
by boxes (stairs are tested in the simulator itself).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sgnav.mapping import camera_rotation
from sgnav.types import Action, CameraIntrinsics, EpisodeInfo, Observation, Pose


@dataclass
class Box:
    low: tuple[float, float, float]
    high: tuple[float, float, float]
    category: str = "wall"
    instance: int = 0


@dataclass
class BoxWorld:
    boxes: list[Box]
    floor_height: float = 0.0

    def render(self, pose: Pose, intrinsics: CameraIntrinsics, max_depth: float = 5.0, min_depth: float = 0.5):
        """Depth [m] (0 out of range) and instance ids of the view from ``pose``."""
        v, u = np.mgrid[0 : intrinsics.height, 0 : intrinsics.width]
        rays_cam = np.stack(
            [(u - intrinsics.cx) / intrinsics.fx, -(v - intrinsics.cy) / intrinsics.fy, -np.ones_like(u, float)], -1
        ).reshape(-1, 3)
        rays = rays_cam @ camera_rotation(pose).T
        origin = pose.camera_position
        t_best = np.full(len(rays), np.inf)
        ids = np.zeros(len(rays), np.int32)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_floor = (self.floor_height - origin[1]) / rays[:, 1]
        t_floor[(t_floor <= 0) | ~np.isfinite(t_floor)] = np.inf
        t_best = np.minimum(t_best, t_floor)
        for box in self.boxes:
            low, high = np.array(box.low), np.array(box.high)
            with np.errstate(divide="ignore", invalid="ignore"):
                t1 = (low - origin) / rays
                t2 = (high - origin) / rays
            t_near = np.nanmax(np.minimum(t1, t2), axis=1)
            t_far = np.nanmin(np.maximum(t1, t2), axis=1)
            hit = (t_near <= t_far) & (t_far > 0) & (t_near > 0)
            closer = hit & (t_near < t_best)
            t_best[closer] = t_near[closer]
            ids[closer] = box.instance
        depth = t_best  # rays have unit z in the camera frame, so t is the z-depth
        depth[(depth > max_depth) | (depth < min_depth) | ~np.isfinite(depth)] = 0.0
        ids[depth == 0] = 0
        shape = (intrinsics.height, intrinsics.width)
        return depth.reshape(shape).astype(np.float32), ids.reshape(shape)

    def blocked(self, x: float, z: float, feet: float, radius: float, climb: float = 0.2) -> bool:
        for box in self.boxes:
            near_x = box.low[0] - radius < x < box.high[0] + radius
            near_z = box.low[2] - radius < z < box.high[2] + radius
            if near_x and near_z and box.high[1] > feet + climb and box.low[1] < feet + 1.5:
                return True
        return False


def room(width: float, depth: float, height: float = 2.5, thickness: float = 0.1) -> list[Box]:
    """Four walls around [0, width] x [0, depth] (x, z) [m]."""
    w, d, t = width, depth, thickness
    return [
        Box((-t, 0, -t), (w + t, height, 0)),
        Box((-t, 0, d), (w + t, height, d + t)),
        Box((-t, 0, 0), (0, height, d)),
        Box((w, 0, 0), (w + t, height, d)),
    ]


@dataclass
class BoxWorldEnv:
    """A minimal env over a :class:`BoxWorld` (one episode): habitat actions, a goal category, collisions."""

    world: BoxWorld
    start: Pose
    goal_category: str = "chair"
    intrinsics: CameraIntrinsics = field(default_factory=lambda: CameraIntrinsics.from_hfov(96, 72, 79.0))
    max_steps: int = 300
    radius: float = 0.18

    def __post_init__(self):
        self.categories = {b.instance: b.category for b in self.world.boxes if b.instance}
        self.episode = EpisodeInfo("ep0", "boxworld", self.goal_category, self.max_steps)

    def reset(self) -> Observation:
        self.pose, self.step_count, self.stopped = self.start, 0, False
        self.path = [np.array(self.start.position)]
        return self.observe(False)

    def observe(self, collided: bool) -> Observation:
        depth, ids = self.world.render(self.pose, self.intrinsics)
        done = self.stopped or self.step_count >= self.max_steps
        return Observation(
            rgb=np.zeros((*depth.shape, 3), np.uint8),
            depth=depth,
            pose=self.pose,
            gps=np.zeros(2, np.float32),
            compass=0.0,
            goal_category=self.goal_category,
            intrinsics=self.intrinsics,
            step=self.step_count,
            semantic=ids,
            semantic_categories=dict(self.categories),
            collided=collided,
            done=done,
        )

    def step(self, action: Action) -> Observation:
        self.step_count += 1
        self.stopped = action == Action.STOP
        self.pose, collided = apply_action(self.pose, action, lambda x, z: self.world.blocked(x, z, 0.0, self.radius))
        self.path.append(np.array(self.pose.position))
        return self.observe(collided)


def apply_action(pose: Pose, action: Action, blocked) -> tuple[Pose, bool]:
    """Habitat kinematics: forward 0.25 m unless ``blocked(x, z)`` at the new position, turns of 30 degrees."""
    x, y, z = pose.position
    yaw, collided = pose.yaw, False
    if action == Action.TURN_LEFT:
        yaw += np.deg2rad(30)
    elif action == Action.TURN_RIGHT:
        yaw -= np.deg2rad(30)
    elif action == Action.MOVE_FORWARD:
        nx, nz = x - 0.25 * np.sin(yaw), z - 0.25 * np.cos(yaw)
        collided = bool(blocked(nx, nz))
        if not collided:
            x, z = nx, nz
    return Pose((float(x), float(y), float(z)), float(yaw)), collided
