# The paper's VLM predictor: the BEV image with the unknown-region centres and the paper's prompt.
# Swap the model: `llm@predictor.llm=gpt4o`.
defaults:
  - /llm@llm: gpt4o_mini
  - _self_

name: vlm
include_image: true  # false: the prompt alone (an ablation the paper does not have)
room_choices: paper  # paper: the 16 region types; code: the released code's six
hints: plain  # plain: the paper's layout hints; percentages: with typicality, as the released code
tries: 3  # attempts per round before it imagines nothing
