# Shortest-path oracle: walks the geodesic path to the nearest goal view point and stops (uses env ground truth).
name: oracle
stop_margin: 0.02  # [m] stop this much inside the success distance
max_expansions: 5000  # A* budget per plan
