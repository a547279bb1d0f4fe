# @package _global_
# The score-function table with the scores available offline: distance, the agent's commonsense, all-MiniLM-L6-v2.
name: scores_offline
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      experiment: score_distance,score_cooccurrence,score_text_embedding
