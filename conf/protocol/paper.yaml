# @package _global_
# The paper's size: 400 episodes per variant (the module ablation of the paper uses 400), on one fixed house
# set: 80 houses of env.seed 0, 5 episodes each, all of them (no limit, no id list). Given after an ablation
# preset, it sets the episodes of every variant of the sweep alike, so every variant runs the same 400 episodes:
#   sgnav +ablation=modules +protocol=paper hydra/launcher=joblib hydra.launcher.n_jobs=2
# The split stays the preset's (val by default: choosing and tuning); `env.split=test` reports on the held-out
# houses. The 95% intervals of a 400-episode SR are about +-4.9 points at SR 0.5 (+-9.8 at 100 episodes).
env:
  seed: 0
  num_houses: 80
  episodes_per_house: 5
  episodes_path: ""
episodes:
  limit: null
  shard: "0/1"
  ids: []
