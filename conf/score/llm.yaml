# The paper's LLM score function. Swap the model: `llm@score.llm=gpt4o` (a preset of conf/llm/), or one
# field: `score.llm.model=openai/gpt-4.1-mini`.
defaults:
  - /llm@llm: gpt4o_mini
  - _self_

name: llm
labels_per_request: 40  # more new labels than this go in several requests, so each answer fits max_tokens
