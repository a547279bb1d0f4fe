# open_clip similarity between a region's top-3 frames and "a photo of a <room>." (the paper's captioner).
# Needs real weights for meaningful captions: in the local open_clip/HF cache, or a checkpoint path.
name: clip
top_k: 3  # answers kept per region
model: ViT-B-32
pretrained: laion2b_s34b_b79k  # open_clip tag or checkpoint path; null = random weights (tests only)
temperature: 0.01  # CLIP's logit scale of 100
unknown_similarity: 0.2
room_template: "a photo of a {room}."
device: cpu
