# @package _global_
# Only multi-floor houses and only strict cross-floor episodes (no goal of the category on the start floor, so
# every success changed floors; each row's `goal_on_start_floor` says the kind), for the multi-floor figures:
# `sgnav +split=multi_floor`, with any experiment (`experiment=baseline`) and env.seed.
env:
  min_floors: 2
  multi_floor_share: 1.0
  cross_floor_share: 1.0
  strict_cross_floor: true
