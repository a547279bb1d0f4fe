# @package _global_
# The offline predictors side by side on row d) (imagination + both gains): the commonsense tables, the model
# learned from train houses, and the ground truth (the ceiling). `sgnav report --parent ...` compares them;
# `predicted_accuracy@1/@2` says how often each imagined the right room type.
#   sgnav +ablation=predictors_offline env.split=test env.seed=0,1
defaults:
  - override /experiment: imagine_explore
name: predictors_offline
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      predictor: cooccurrence,learned,oracle
