# @package _global_
# Score-function table: row d) with score=clip_text.
name: score_clip_text
defaults:
  - imagine_explore
  - override /score: clip_text
  - _self_
