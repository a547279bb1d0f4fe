# The true rooms and objects of the unknown regions (an upper bound; reads the env's ground truth).
name: oracle
objects: 3  # true objects listed per region, goal-category ones first
