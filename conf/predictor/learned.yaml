# Imagination by a small model trained on train houses: each unknown region's room type (top-2) and objects from
# its observed neighbourhood, the floor's rooms and its geometry. Needs torch (pip install 'sgnav[learned]').
# Retrain: sgnav imagination-data --out runs/imagination/train && sgnav imagination-train --data runs/imagination/train
name: learned
checkpoint: ""  # empty: the checkpoint shipped in the package (sgnav_plugins/data/imagination_learned.pt)
objects: 3  # objects imagined per region, most likely first
min_object_confidence: 0.05  # objects less likely than this are left out
