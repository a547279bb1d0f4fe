# @package _global_
# The module ablation table (paper Table II) with learned imagination in rows c) to e) (predictor=learned);
# rows a), b) and f) as in +ablation=modules. Report on test houses:
#   sgnav +ablation=modules_learned env.split=test env.seed=0,1
name: modules_learned
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      experiment: baseline,exploit,imagine_learned,imagine_explore_learned,sgimaginenav_learned,gt_graph
