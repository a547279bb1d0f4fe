name: sgnav
# The task's settings (turn angle, agent radius, camera, forward step) are the env's (env.task_spec()).
build_scene_graph: true  # regions (captioned by the configured captioner) and floors over the object nodes
ground_truth_graph: false  # true: regions are the true rooms (an oracle: module ablation row f)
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
  drop_at: point  # the cell a drop blocks: point (its own) or crossing (where its ray passed the floor level)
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
stairs:  # the stair policies: a climb in progress (2), leaving a floor early (4) or with no frontier left (6)
  strategy: score_or_budget  # score_or_budget: another floor's score beats this one's, or no new object category for budget_steps and a floor not worse by more than score_margin; floor_score: the score rule alone; budget: the budget rule alone; exhaust: once no frontier is left (appendix)
  score_margin: 0.1  # floor_score, score_or_budget: another floor's expected score must beat this floor's by this
  budget_steps: 60  # [steps] budget, score_or_budget: on a floor without a new object category there
  min_stay: 40  # [steps] all but exhaust leave a floor early only after this long on it
  max_stay: 200  # [steps] budget, score_or_budget: a floor is fruitless after this long on it, new categories or not (0: off)
  decide_every: 10  # [steps] between two early-leave decisions
  value_half_life: 0  # [steps] floor_score, score_or_budget: this floor's value halves every this many steps without new evidence of the target on it (0: never falls)
  well_look_radius: 2.5  # [m] all but exhaust look into an unexplored stairwell this near before the floor is explored (0: off)
  early_stairwells: false  # true: leaving early, unexplored stairwells count as ways down too (else once the floor is explored)
  early_revisit: true  # leaving early, a floor visited before and left with frontiers is a way out (false: only floors not visited yet; a visited floor once this one is explored)
  floor_priors: general  # an unvisited floor's room types from the general (hand-written) or learned (train houses) tables
  category: stairs
  base_margin: 0.1  # [m] mean stair height above the floor -> up list, else down list
  merge_margin: 0.3  # [m] stair observations whose boxes come this close are one stair
  window: 2.0  # [m] 2x2 m window for the next climbing goal
  corridor: 0.8  # [m] climbing goals lie within this of the stair's axis
  run_on: 1.0  # [m] the axis runs on this far beyond the stair's far end (the landing)
  floor_points: 800  # arrival: more floor points than this within floor_band of the feet
  min_floor_separation: 1.8  # [m] between floors
  entrance_fraction: 0.05
  max_climb_steps: 150
  climb_pitch: -30.0  # [deg] camera looks down while climbing and into stairwells (a multiple of the env's tilt)
  discovery:  # flights in the 2.5D height map, and unexplored stairwells (a way down, maybe)
    height_map: true
    every: 4  # [steps] between searches (every step while the camera looks down)
    window: 12.0  # [m] searched around the agent
    floor_band: 0.1  # [m]
    max_rise: 0.25  # [m] per tread (habitat climbs 0.2 m)
    min_rise: 0.7  # [m] a flight climbs at least this (about 4 treads)
    min_cells: 60
    min_steadiness: 0.8  # share of height variance a plane explains
    min_slope: 0.4  # [m/m]
    max_slope: 1.2  # [m/m]
    gap_cells: 3  # [cells] unknown gaps filled before the search (as in the 2.5D map)
    landing: 0.35  # [m] a flight's floor end lies this far off its first tread
    well_min_width: 0.8  # [m] unexplored stairwells are at least this wide (a flight: 0.8 m or more)
    well_min_area: 1.5  # [m^2] (a storey's flight: about 1 x 3 m)
    well_max_area: 10.0  # [m^2] more is a room not explored yet
    across_openings: false  # true: openings looked across beside rooms not entered yet are stairwells too, and a stairwell that grew after a look is looked into again
target:  # policy 3: goal objects
  min_confidence: 0.0
  stop_distance: 0.6  # [m] from the object's box; habitat view points lie within 1.0 m
  max_stop_distance: 0.9  # [m] STOP this far too when the approach has stalled (tight rooms)
  approach_patience: 10  # [steps] without getting closer: a stalled approach
  retry_steps: 40  # [steps] an unreachable goal object is tried again after this
  inspect_undecided: true  # walk toward candidates the verifier left undecided, to see them again
frontier:  # policy 5: exploration
  min_size: 5  # [cells]
  reached: 0.5  # [m]
  patience: 80  # [steps]
  blacklist_radius: 0.5  # [m]
  retries: 1  # times per floor the given-up frontiers are tried again before the floor counts as explored
  exploitation:  # S_s: the best score in the local subgraph of a frontier (authors' code: 1.6 m, else nearest region in 3.2 m)
    radius: 1.6  # [m] objects and regions
    predicted_radius: 3.2  # [m] predicted regions and their objects (paper: a larger radius; the authors' code: 1.6)
    fallback_radius: 3.2  # [m]
    levels: [object, region, floor]  # the hierarchy table: [object], [object, floor], [region, floor], all
    combine: max  # max (paper) or mean, within and across levels
    stair_radius: 2.0  # [m] a stair this close makes the floor it leads to part of the subgraph
  exploration:  # S_g: unknown space seen along the planned path
    max_points: 12  # waypoints, both ends included
    num_rays: 20
    ray_length: 4.8  # [m]
    gamma: 0.95  # discount per waypoint (paper form; the paper gives no value)
    normaliser: paper  # paper: sum gamma^(i-1) |A_i| / (n pi r^2); code: unique cells / ((2r)^2 n)
escape:  # policy 7: when no other has a goal, out of an obstacle's clearance zone (a graze boxes the agent in) before stopping
  max_escapes: 3  # per episode (0: stop at once)
  radius: 0.15  # [m] a heading is judged by the obstacle cells this near the point 0.3 m along it
stuck:  # stuck when the agent moved less than distance over window
  window: 40  # [steps]
  distance: 0.3  # [m]
prediction:  # when the predictor imagines (paper: every 20 steps or on a region event; code: 10 from step 30, on change)
  interval: 20  # [steps]
  start_step: 0
  on_region_event: true
  only_when_changed: false
  mode: auto  # async: a worker thread, the agent keeps moving; sync: in the step (reproducible); auto: async for a model
  frontier_min_size: 5  # [cells]
  bev_scale: 2  # [pixels per cell] of the BEV image sent with the prompt
  saved_rounds: 3  # rounds whose image and prediction the episode's artifacts keep
  unknown:  # unknown regions (authors' code): 600 rays of 3.2 m, 5% of the window, merged within 1 m
    num_rays: 600
    ray_length: 3.2  # [m]
    min_area_fraction: 0.05
    merge_distance: 1.0  # [m]
    nearby_radius: 4.0  # [m]
    max_nearby: 3
