# @package _global_
# The module ablation table (paper Table II): rows a) to f) on the same episodes, offline plugins.
#   sgnav +ablation=modules                       # one MLflow parent, six children; `sgnav report --parent ...`
#   sgnav +ablation=modules hydra/launcher=joblib hydra.launcher.n_jobs=2
name: modules
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      experiment: baseline,exploit,imagine,imagine_explore,sgimaginenav,gt_graph
