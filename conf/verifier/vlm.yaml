# The paper's context-aware goal verifier: a VLM on the best frame with the box (`context: none`: the released
# code's image-only question). Swap the model: `llm@verifier.llm=gpt4o`.
defaults:
  - /llm@llm: gpt4o_mini
  - _self_

name: vlm
context: scene_graph  # scene_graph: region caption and nearby objects in the prompt; none: image only
min_detections: 3  # candidates with fewer detections are not asked yet
image_width: 480  # [pixels] the frame is scaled to this width before the box is drawn
