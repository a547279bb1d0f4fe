# @package _global_
# Multi-floor search: the stair policy's floor-change strategies on multi-floor houses and cross-floor episodes
# only (the `+split=multi_floor` episodes), the method's other parts as in row e).
#   sgnav +ablation=multi_floor detector.noise=off env.seed=0      # one MLflow parent, four children
defaults:
  - /split: multi_floor
name: multi_floor
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      agent.stairs.strategy: exhaust,floor_score,budget,score_or_budget
