name: sim_semantic
noise: "on"  # "off": ground-truth detections
min_area: 30  # [pixels]
miss_base: 0.05
miss_distance: 1.5  # [m]
miss_per_metre: 0.08
miss_small: 0.6
small_area: 300.0  # [pixels]
confidence_noise: 0.1
confusion_rate: 0.05
confusion_confidence: 0.8
confusions:
  chair: [sofa]
  sofa: [chair, bed]
  bed: [sofa]
  tv_monitor: []
  plant: []
  toilet: []
lookalike_rate: 0.04
lookalike_confidence: 0.55
spurious_rate: 0.01
spurious_confidence: 0.4
ignore_categories: [wall, floor, ceiling, door, window]
goal_categories: [chair, bed, plant, toilet, tv_monitor, sofa]
