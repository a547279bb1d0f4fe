# @package _global_
# Module ablation row c) with learned imagination: generation + prediction + the exploitation gain, the predictor a small model trained on train
# houses (predictor=learned, the shipped checkpoint; needs torch) instead of the offline commonsense.
name: imagine_learned
defaults:
  - imagine
  - override /predictor: learned
  - _self_
