name: sgnav
# The task's settings (turn angle, agent radius, camera, forward step) are the env's (env.task_spec()).
build_scene_graph: true  # regions (captioned by the configured captioner) and floors over the object nodes
scene_graph:  # paper appendix: k-d tree k = 5, d_max = 2.5 m, w_max = 15 cells, n_min = 3, walls at 1.2 m
  k_neighbours: 5
  max_link_distance: 2.5  # [m]
  max_wall_cells: 15  # [cells]
  min_region_objects: 3
  wall_threshold: 1.2  # [m]
  corridor_halfwidth: 1.0  # [m]
  footprint_margin: 0.1  # [m]
  move_tolerance: 0.1  # [m]
  stair_labels: [stairs]
  frames_per_region: 3
  max_frames: 48
  frame_size: 224  # [pixels]
mapping:
  resolution: 0.05  # [m] cell size (VLFM, SG-Nav and the authors' code use 5 cm)
  map_size: 40.0  # [m] side of the square map around the start (houses are up to 25 m a side)
  obstacle_min_height: 0.2  # [m] above the floor; habitat climbs 0.2 m
  obstacle_max_height: 1.5  # [m] above the floor
  drop_height: 0.3  # [m] below the floor: a drop (stairwell) blocks
  height_cap_above_feet: 1.6  # [m] higher points (ceilings) are ignored
  clearance_margin: 0.07  # [m] kept from obstacle cells on top of the env's agent radius
  pixel_stride: 1  # use every depth pixel for mapping
  floor_band: 0.1  # [m] floor points lie within this of the feet (stair arrival test)
association:
  min_points: 20
  max_lift_points: 800
  depth_margin: 0.3  # [m]
  match_margin: 0.1  # [m]
  match_distance: 0.5  # [m]
  voxel: 0.05  # [m]
  max_points: 3000
nav:  # navigation maps
  traversable_gradient: 0.3  # [m] 2.5D: traversable below this height gradient
  gap_cells: 3  # [cells] 2.5D: unobserved gaps this wide are filled from their neighbours
  exit_radius: 1.0  # [m] a way out of an obstacle's clearance to the nearest navigable cell
spin:  # policy 1: look around at the start and on a new floor
  enabled: true
stairs:  # policies 2 and 5: the appendix's stair procedure, and leaving a floor once it is explored
  category: stairs
  base_margin: 0.1  # [m] mean stair height above the floor -> up list, else down list
  window: 2.0  # [m] 2x2 m window for the next climbing goal
  floor_points: 800  # arrival: more floor points than this within floor_band of the feet
  min_floor_separation: 1.8  # [m] between floors
  entrance_fraction: 0.05
  max_climb_steps: 150
  climb_pitch: -30.0  # [deg] camera looks down while climbing, to see the next treads (a multiple of the env's tilt)
target:  # policy 3: goal objects
  min_confidence: 0.0
  stop_distance: 0.6  # [m] from the object's box; habitat view points lie within 1.0 m
  max_stop_distance: 0.9  # [m] STOP this far too when the approach has stalled (tight rooms)
  approach_patience: 10  # [steps] without getting closer: a stalled approach
  retry_steps: 40  # [steps] an unreachable goal object is tried again after this
frontier:  # policy 4: exploration
  min_size: 5  # [cells]
  reached: 0.5  # [m]
  patience: 80  # [steps]
  blacklist_radius: 0.5  # [m]
stuck:  # stuck when the agent moved less than distance over window
  window: 40  # [steps]
  distance: 0.3  # [m]
