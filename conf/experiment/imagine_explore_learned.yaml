# @package _global_
# Module ablation row d) with learned imagination: row c + the exploration gain (fallback fusion), the predictor a small model trained on train
# houses (predictor=learned, the shipped checkpoint; needs torch) instead of the offline commonsense.
name: imagine_explore_learned
defaults:
  - imagine_explore
  - override /predictor: learned
  - _self_
