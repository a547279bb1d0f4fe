# @package _global_
# The paper's vanilla baseline (module ablation row a): geometric, greedy nearest frontier, no scene-graph
# reasoning, no imagination, no goal verification.
name: baseline
agent:
  build_scene_graph: false  # the geometric baseline chooses frontiers without the scene graph
  stairs:
    strategy: exhaust  # the appendix's stair procedure; floor_score rates floors by the scene graph's floor level
defaults:
  - override /agent: sgnav
  - override /detector: sim_semantic
  - override /fusion: nearest
  - override /verifier: none
  - override /predictor: none
  - override /planner: fmm
