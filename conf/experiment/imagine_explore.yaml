# @package _global_
# Module ablation row d): generation + exploitation + exploration gain, fused by the threshold fallback
# (lambda 0.3). The base of the score and hierarchy presets.
name: imagine_explore
agent:
  build_scene_graph: true
defaults:
  - override /agent: sgnav
  - override /fusion: fallback
  - override /score: cooccurrence
  - override /verifier: none
  - override /predictor: none
