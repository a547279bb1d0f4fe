# @package _global_
# Module ablation row d): generation + prediction (offline commonsense imagination) + exploitation + exploration
# gain, fused by the threshold fallback (lambda 0.3). The base of the score, hierarchy and predictor presets.
name: imagine_explore
agent:
  build_scene_graph: true
defaults:
  - override /agent: sgnav
  - override /fusion: fallback
  - override /score: cooccurrence
  - override /verifier: none
  - override /predictor: cooccurrence
