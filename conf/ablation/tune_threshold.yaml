# @package _global_
# Tune lambda for SR with Optuna (pip install 'sgnav[tune]'): 12 trials of row d) on the configured episodes.
# In-memory storage: Optuna 2.10's sqlite storage breaks beside MLflow's SQLAlchemy 2.x.
defaults:
  - override /experiment: imagine_explore
  - override /hydra/sweeper: optuna
  - override /hydra/sweeper/sampler: tpe
name: tune_threshold
hydra:
  mode: MULTIRUN
  sweeper:
    direction: maximize
    study_name: tune_threshold
    storage: null
    n_trials: 12
    n_jobs: 1
    sampler:
      seed: 0
    params:
      fusion.threshold: interval(0.05, 1.0)
