# @package _global_
# Score-function table: row d) with score=clip_visual.
name: score_clip_visual
defaults:
  - imagine_explore
  - override /score: clip_visual
  - _self_
