# @package _global_
# The prediction table's backends: row d) with the VLM predictor (`-m llm@predictor.llm=gpt4o_mini,gpt4o`).
name: imagine_vlm
defaults:
  - imagine_explore
  - override /predictor: vlm
  - _self_
