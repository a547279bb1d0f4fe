# The embedded simulator: procedurally generated multi-floor houses with the habitat ObjectNav rules
# (HM3D values: 500 steps, STOP within 0.1 m of a view point, hfov 79, camera 0.88 m, depth 0.5-5 m).
# 160x120 by default: at 5 m one pixel spans ~4.3 cm, about one 5 cm map cell; habitat's 640x480 works too.
name: proc_house
seed: 0  # selects the set of houses of the split
split: "val"  # train (for anything learned), val (choosing and tuning) or test (reporting)
num_houses: 10
episodes_per_house: 5
episodes_path: ""  # read episodes from a habitat ObjectNav JSON(.gz) instead of generating them
min_floors: 1
max_floors: 3
multi_floor_share: 0.4  # share of houses with 2+ floors (when max_floors > 1)
cross_floor_share: 0.5  # share of multi-floor episodes whose nearest goal is on another floor
strict_cross_floor: false  # true: a cross-floor episode's start floor holds no goal of its category at all
table_noise: 0.3  # per-house perturbation of the generator's room and object tables (0: none)
min_geodesic: 1.0  # [m]
max_geodesic: 30.0  # [m]
width: 160  # [px]
height: 120  # [px]
hfov: 79.0  # [deg]
max_steps: 500
success_distance: 0.1  # [m] geodesic to a view point at STOP
forward_step: 0.25  # [m]
turn_angle: 30.0  # [deg]
tilt_angle: 30.0  # [deg]
max_tilt: 90.0  # [deg] look_up / look_down stop here
agent_radius: 0.18  # [m]
agent_height: 1.5  # [m]
max_climb: 0.2  # [m] per move
camera_height: 0.88  # [m]
min_depth: 0.5  # [m]
max_depth: 5.0  # [m]
render_semantic: true
