# A weighted sum: w_s * S_s + w_g * S_g + w_d * (1 - d / d_max).
name: weighted
w_s: 0.5
w_g: 0.3
w_d: 0.2
d_max: 20.0  # [m]
keep_margin: 0.0
