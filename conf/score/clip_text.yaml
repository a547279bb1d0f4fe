# CLIP-T: CLIP text similarity of the node's label and the target (needs local open_clip weights).
name: clip_text
model: ViT-B-32
pretrained: laion2b_s34b_b79k  # an open_clip tag in the local cache, a checkpoint path, or null (random: tests only)
template: "a photo of a {label}."
device: cpu
