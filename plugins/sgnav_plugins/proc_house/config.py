"""The typed config of the ``proc_house`` env (kept free of numba so that registering the plugin stays light)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from .tables import MAX_FLOORS

MAX_HOUSES = 10_000
"""Houses per (split, seed)."""

MAX_SEED = 2**31 - 1
"""Largest config ``seed``: seeds 0 .. MAX_SEED each select their own set of houses of a split."""


@dataclass
class ProcHouseConfig:
    """Config of the ``proc_house`` env (habitat ObjectNav HM3D values by default)."""

    seed: int = 0  # selects the set of houses of the split (0 to MAX_SEED)
    split: Literal["train", "val", "test"] = "val"  # train: for anything learned; val: tuning; test: reporting
    num_houses: int = 10
    episodes_per_house: int = 5
    episodes_path: str = ""  # read episodes from a habitat ObjectNav JSON(.gz) instead of generating them
    min_floors: int = 1
    max_floors: int = 3
    multi_floor_share: float = 0.4  # share of houses with 2+ floors (when max_floors > 1)
    cross_floor_share: float = 0.5  # share of multi-floor episodes whose nearest goal is on another floor
    strict_cross_floor: bool = False  # a cross-floor episode's start floor holds no goal of its category at all
    table_noise: float = 0.3  # per-house perturbation of the generator's room and object tables (0: none)
    min_geodesic: float = 1.0  # [m]
    max_geodesic: float = 30.0  # [m]
    width: int = 160  # [px]
    height: int = 120  # [px]
    hfov: float = 79.0  # [deg]
    max_steps: int = 500
    success_distance: float = 0.1  # [m] geodesic to a view point at STOP
    forward_step: float = 0.25  # [m]
    turn_angle: float = 30.0  # [deg]
    tilt_angle: float = 30.0  # [deg]
    max_tilt: float = 90.0  # [deg] look_up / look_down stop here
    agent_radius: float = 0.18  # [m]
    agent_height: float = 1.5  # [m]
    max_climb: float = 0.2  # [m] per move
    camera_height: float = 0.88  # [m]
    min_depth: float = 0.5  # [m]
    max_depth: float = 5.0  # [m]
    render_semantic: bool = True

    def __post_init__(self) -> None:
        checks = [
            (0 <= self.seed <= MAX_SEED, f"seed={self.seed}: must be 0 to {MAX_SEED} (each seed selects its own houses)"),
            (1 <= self.min_floors <= MAX_FLOORS, f"min_floors={self.min_floors}: must be 1 to {MAX_FLOORS}"),
            (self.min_floors <= self.max_floors <= MAX_FLOORS,
             f"max_floors={self.max_floors}: must be min_floors ({self.min_floors}) to {MAX_FLOORS}"),
            (1 <= self.num_houses <= MAX_HOUSES, f"num_houses={self.num_houses}: must be 1 to {MAX_HOUSES}"),
            (self.episodes_per_house >= 1, f"episodes_per_house={self.episodes_per_house}: must be >= 1"),
            (0.0 <= self.multi_floor_share <= 1.0, f"multi_floor_share={self.multi_floor_share}: must be in [0, 1]"),
            (0.0 <= self.cross_floor_share <= 1.0, f"cross_floor_share={self.cross_floor_share}: must be in [0, 1]"),
            (0.0 <= self.table_noise < 1.0, f"table_noise={self.table_noise}: must be in [0, 1) (0 keeps the tables)"),
            (0.0 <= self.min_geodesic < self.max_geodesic,
             f"min_geodesic={self.min_geodesic}, max_geodesic={self.max_geodesic}: need 0 <= min < max"),
            (16 <= self.width <= 4096 and 16 <= self.height <= 4096,
             f"width={self.width}, height={self.height}: must be 16 to 4096 pixels"),
            (1.0 <= self.hfov <= 170.0, f"hfov={self.hfov}: must be 1 to 170 degrees"),
            (self.max_steps >= 1, f"max_steps={self.max_steps}: must be >= 1"),
            (self.success_distance > 0, f"success_distance={self.success_distance}: must be > 0"),
            (0 < self.forward_step <= 1.0, f"forward_step={self.forward_step}: must be in (0, 1] m"),
            (0 < self.turn_angle <= 180, f"turn_angle={self.turn_angle}: must be in (0, 180] degrees"),
            (0 < self.tilt_angle <= 90, f"tilt_angle={self.tilt_angle}: must be in (0, 90] degrees"),
            (0 <= self.max_tilt <= 90, f"max_tilt={self.max_tilt}: must be in [0, 90] degrees"),
            (0.05 <= self.agent_radius <= 0.4, f"agent_radius={self.agent_radius}: must be 0.05 to 0.4 m"),
            (0.5 <= self.agent_height <= 2.0, f"agent_height={self.agent_height}: must be 0.5 to 2.0 m"),
            (0.18 <= self.max_climb <= 0.5, f"max_climb={self.max_climb}: must be 0.18 (the stairs' rise) to 0.5 m"),
            (0.1 <= self.camera_height < self.agent_height,
             f"camera_height={self.camera_height}: must be 0.1 m to agent_height ({self.agent_height})"),
            (0 < self.min_depth < self.max_depth, f"min_depth={self.min_depth}, max_depth={self.max_depth}: need 0 < min < max"),
        ]
        for ok, message in checks:
            if not ok:
                raise ValueError(message)
