# No semantics: nearer nodes score higher (the paper's Distance row).
name: distance
scale: 10.0  # [m] a node this far from the agent scores 0
