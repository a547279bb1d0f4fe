# @package _global_
# The score-function table (paper Table III c): row d) with each score function. CLIP-T / CLIP-V need local
# open_clip weights and LLM an API key: `+ablation=scores_offline` runs the ones available offline.
name: scores
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      experiment: score_distance,score_clip_visual,score_clip_text,score_llm
