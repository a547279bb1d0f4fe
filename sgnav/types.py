"""Data types that cross component boundaries.

Conventions used everywhere in sgnav:

- World frame: right-handed, metres. ``x`` east, ``y`` up (gravity along -y), ``z`` south, as in habitat.
  Positions are ``(x, y, z)`` with ``y`` the height of the agent's *feet* (the floor it stands on).
- Yaw [rad]: rotation about +y; yaw 0 looks along -z, positive yaw turns left (counter-clockwise seen from
  above), as habitat's ``turn_left``.
- Pitch [rad]: camera tilt, positive looks up.
- Images are row-major, row 0 at the top; ``depth`` is metric z-depth along the optical axis [m].
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sgnav import portable

GOAL_CATEGORIES: tuple[str, ...] = ("chair", "bed", "plant", "toilet", "tv_monitor", "sofa")
"""The six HM3D ObjectNav goal categories."""

REGION_TYPES: tuple[str, ...] = (
    "living room",
    "study room",
    "dining room",
    "stair hall",
    "hallway",
    "bedroom",
    "wardrobe area",
    "balcony",
    "laundry room",
    "tv room",
    "gym",
    "entryway",
    "storage",
    "kitchen",
    "bathroom",
    "garage",
)
"""The paper's 16 region types (appendix, region captioning); ``"unknown"`` is the 17th answer."""

UNKNOWN_REGION = "unknown"


class Action(enum.IntEnum):
    """The habitat ObjectNav discrete action space."""

    STOP = 0
    MOVE_FORWARD = 1
    TURN_LEFT = 2
    TURN_RIGHT = 3
    LOOK_UP = 4
    LOOK_DOWN = 5

    @classmethod
    def parse(cls, value: Action | int | str) -> Action:
        """Accept an ``Action``, its int value or its lower-case name; raise ``ValueError`` naming the choices."""
        if isinstance(value, Action):
            return value
        if isinstance(value, str):
            try:
                return cls[value.upper()]
            except KeyError:
                pass
        elif isinstance(value, (int, np.integer)) and int(value) in cls._value2member_map_:
            return cls(int(value))
        choices = ", ".join(a.name.lower() for a in cls)
        raise ValueError(f"unknown action {value!r}; valid actions: {choices}")


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of the depth/RGB camera (both share one sensor) [pixels]."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_hfov(cls, width: int, height: int, hfov_deg: float) -> CameraIntrinsics:
        """Square pixels, principal point at the image centre, habitat's convention."""
        fx = (width / 2.0) / float(portable.tan(np.deg2rad(hfov_deg) / 2.0))
        return cls(width, height, fx, fx, (width - 1) / 2.0, (height - 1) / 2.0)


@dataclass(frozen=True)
class Pose:
    """Agent pose in the world frame: feet position [m], yaw [rad], camera pitch [rad], camera height [m]."""

    position: tuple[float, float, float]
    yaw: float
    pitch: float = 0.0
    camera_height: float = 0.88

    @property
    def camera_position(self) -> np.ndarray:
        x, y, z = self.position
        return np.array([x, y + self.camera_height, z])


@dataclass
class Observation:
    """What the env hands the agent after ``reset`` and every ``step``.

    ``depth`` holds 0.0 for pixels outside the sensor's range (nearer than ``min_depth`` or farther than
    ``max_depth``), so mapping code can skip them with one mask. ``semantic`` (instance ids, 0 = none) and
    ``semantic_categories`` (id -> category) are present only when the env renders them; detectors that
    stand in for a learned model may use them, the agent's own logic never does.
    """

    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 [m], 0.0 = out of range
    pose: Pose
    gps: np.ndarray  # (2,) float32 [m]: displacement from the start in the start frame (habitat: forward -z, right +x)
    compass: float  # [rad] yaw relative to the start yaw
    goal_category: str
    intrinsics: CameraIntrinsics
    step: int
    min_depth: float = 0.5
    max_depth: float = 5.0
    semantic: np.ndarray | None = None  # (H, W) int32 instance ids
    semantic_categories: dict[int, str] = field(default_factory=dict)
    collided: bool = False  # the last move was blocked
    done: bool = False  # the episode is over (STOP taken or step budget spent)


@dataclass(frozen=True)
class TaskSpec:
    """The task's settings as the env defines them (``Env.task_spec()``).

    Agents, planners and measures read these instead of keeping copies, so that ``env.turn_angle=15`` (or
    another env) changes every part at once.
    """

    forward_step: float  # [m] one MOVE_FORWARD
    turn_angle: float  # [deg] one TURN_LEFT / TURN_RIGHT
    tilt_angle: float  # [deg] one LOOK_UP / LOOK_DOWN
    agent_radius: float  # [m]
    camera_height: float  # [m] above the feet
    hfov: float  # [deg] horizontal field of view
    min_depth: float  # [m] nearer depth reads 0
    max_depth: float  # [m] farther depth reads 0
    success_distance: float  # [m] STOP within this geodesic distance of a goal view point succeeds
    max_steps: int  # actions per episode

    def __post_init__(self) -> None:
        positive = ("forward_step", "turn_angle", "tilt_angle", "agent_radius", "camera_height", "hfov",
                    "success_distance")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"task {name}={getattr(self, name)} must be > 0")
        if not 0 <= self.min_depth < self.max_depth:
            raise ValueError(f"task depth range {self.min_depth}..{self.max_depth} must satisfy 0 <= min < max [m]")
        if self.max_steps < 1:
            raise ValueError(f"task max_steps={self.max_steps} must be >= 1")

    @property
    def turns_per_circle(self) -> int:
        """Turns that make (about) a full circle."""
        return max(1, int(round(360.0 / self.turn_angle)))


@dataclass(frozen=True)
class EpisodeInfo:
    """Public facts of an episode: what any agent may know before it starts."""

    episode_id: str
    scene_id: str
    goal_category: str
    max_steps: int = 500


@dataclass
class EpisodeMetrics:
    """The env's verdict on a finished episode (habitat-lab definitions, see ``sgnav.metrics``)."""

    success: bool
    spl: float
    soft_spl: float
    distance_to_goal: float  # [m] geodesic, at the end
    geodesic_start: float  # [m] geodesic from the start to the nearest view point
    path_length: float  # [m] actually walked
    steps: int
    collisions: int
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class Detection:
    """One 2D detection in a frame."""

    mask: np.ndarray  # (H, W) bool
    category: str
    confidence: float  # [0, 1]
    instance_hint: int | None = None  # optional tracker id from the detector; association never relies on it


@dataclass
class ObjectNode:
    """An object level node of the scene graph (built by association, see ``sgnav.association``)."""

    node_id: int
    category: str
    center: np.ndarray  # (3,) world [m]
    extent_min: np.ndarray  # (3,) world [m], axis-aligned bounds of the fused points
    extent_max: np.ndarray  # (3,)
    confidence: float  # accumulated detection confidence
    num_detections: int
    frames: list[int] = field(default_factory=list)  # step indices the node was seen in
    frame_scores: dict[int, float] = field(default_factory=dict)  # step -> detection confidence in that frame
    floor: int = 0
    viewpoints: set[tuple[int, int]] = field(default_factory=set)  # agent positions it was detected from, 0.5 m bins
