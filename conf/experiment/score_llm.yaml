# @package _global_
# Score-function table: row d) with score=llm.
name: score_llm
defaults:
  - imagine_explore
  - override /score: llm
  - _self_
