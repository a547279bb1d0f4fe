# CLIP-V: CLIP similarity of the node's image crops and the target text (needs local open_clip weights).
name: clip_visual
model: ViT-B-32
pretrained: laion2b_s34b_b79k  # an open_clip tag in the local cache, a checkpoint path, or null (random: tests only)
template: "a photo of a {label}."
device: cpu
