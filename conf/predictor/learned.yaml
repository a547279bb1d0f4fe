# Imagination by a small model trained on train houses: each unknown region's room type (top-2) and objects from
# its observed neighbourhood, the floor's rooms and its geometry. Needs torch (pip install 'sgnav[learned]').
# Retrain (the shipped checkpoint's commands): sgnav imagination-data --houses 120 --per-house 3 --out runs/imagination/train
#   && sgnav imagination-data --seed 1 --houses 60 --per-house 1 --out runs/imagination/train_s1
#   && sgnav imagination-data --seed 2 --houses 100 --per-house 1 --out runs/imagination/train_s2
#   && sgnav imagination-data --split val --allow-eval-split --houses 20 --per-house 2 --out runs/imagination/val
#   && sgnav imagination-train --out plugins/sgnav_plugins/data/imagination_learned.pt
name: learned
checkpoint: ""  # empty: the checkpoint shipped in the package (sgnav_plugins/data/imagination_learned.pt)
objects: 3  # objects imagined per region, most likely first
min_object_confidence: 0.05  # objects less likely than this are left out
