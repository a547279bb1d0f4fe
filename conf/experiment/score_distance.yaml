# @package _global_
# Score-function table: row d) with score=distance.
name: score_distance
defaults:
  - imagine_explore
  - override /score: distance
  - _self_
