# The argmax of the exploration gain alone.
name: explore
keep_margin: 0.0  # keep the pursued frontier unless another beats it by this much
