# @package _global_
# Module ablation row e) with learned imagination: row d + goal verification (the full method offline), the predictor a small model trained on train
# houses (predictor=learned, the shipped checkpoint; needs torch) instead of the offline commonsense.
name: sgimaginenav_learned
defaults:
  - sgimaginenav
  - override /predictor: learned
  - _self_
