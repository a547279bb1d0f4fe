# @package _global_
# Module ablation row e), the full method offline: row d) + goal verification (the offline `confidence`
# verifier; `verifier=vlm` is the paper's context-aware VLM verifier).
name: sgimaginenav
defaults:
  - imagine_explore
  - override /verifier: confidence
  - _self_
