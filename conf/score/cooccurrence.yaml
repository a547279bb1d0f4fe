# The agent's own commonsense (sgnav/commonsense.py): how typical the target is near the node's label. Offline.
name: cooccurrence
priors: general  # general: the hand-written tables (sgnav/commonsense.py); learned: estimated from train houses (sgnav imagination-priors)
