# @package _global_
# Only multi-floor houses and only cross-floor episodes (the nearest goal on another floor than the start), for
# the multi-floor figures: `sgnav +split=multi_floor`, with any experiment (`experiment=baseline`) and env.seed.
env:
  min_floors: 2
  multi_floor_share: 1.0
  cross_floor_share: 1.0
