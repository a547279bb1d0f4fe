# @package _global_
# The threshold sensitivity table (paper appendix): row d) with lambda from 0.1 to 1.0.
defaults:
  - override /experiment: imagine_explore
name: threshold
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      fusion.threshold: 0.1,0.2,0.3,0.4,0.5,0.6,0.8,1.0
