# Offline imagination: each unknown region's room type from the observed rooms next to it and the agent's room
# adjacency commonsense, with the objects such a room typically holds. Deterministic; runs in CI.
name: cooccurrence
room_choices: paper  # paper: the 16 region types; code: the released code's six
priors: general  # general: the hand-written tables (sgnav/commonsense.py); learned: estimated from train houses (sgnav imagination-priors)
