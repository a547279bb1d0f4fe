# The agent's own commonsense (sgnav/commonsense.py): how typical the target is near the node's label. Offline.
name: cooccurrence
