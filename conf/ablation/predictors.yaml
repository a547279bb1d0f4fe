# @package _global_
# The scene-graph prediction table (paper Table III a): no prediction, and the VLM predictor with GPT-4o-mini and
# GPT-4o (needs OPENAI_API_KEY; any backend: `predictor.llm.model=...`). The offline imagination is
# `experiment=imagine_explore`.
defaults:
  - override /experiment: imagine_vlm
name: predictors
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      llm@predictor.llm: gpt4o_mini,gpt4o
