# @package _global_
# Module ablation row f): the ground-truth scene graph (true rooms, ground-truth detections) and ground-truth
# imagination (the true rooms and objects beyond the frontiers), both gains, no verifier: the ceiling.
name: gt_graph
agent:
  build_scene_graph: true
  ground_truth_graph: true
detector:
  noise: "off"
defaults:
  - override /agent: sgnav
  - override /detector: sim_semantic
  - override /fusion: fallback
  - override /score: cooccurrence
  - override /verifier: none
  - override /predictor: oracle
