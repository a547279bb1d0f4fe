# @package _global_
# The scene-graph hierarchy table (paper Table III b): row d) with the exploitation gain over object / object+floor /
# region+floor / all levels.
name: hierarchy
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      experiment: hierarchy_object,hierarchy_object_floor,hierarchy_region_floor,hierarchy_all
