# @package _global_
# Module ablation row c): generation + prediction (the offline commonsense imagination) + the exploitation gain.
name: imagine
agent:
  build_scene_graph: true
defaults:
  - override /agent: sgnav
  - override /fusion: exploit
  - override /score: cooccurrence
  - override /verifier: none
  - override /predictor: cooccurrence
