# @package _global_
# Score-function table: row d) with score=cooccurrence.
name: score_cooccurrence
defaults:
  - imagine_explore
  - override /score: cooccurrence
  - _self_
