# @package _global_
# Score-function table: row d) with score=text_embedding.
name: score_text_embedding
defaults:
  - imagine_explore
  - override /score: text_embedding
  - _self_
