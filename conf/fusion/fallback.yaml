# The paper's threshold fusion: the exploitation argmax when the semantic cue is strong, else the exploration argmax.
name: fallback
threshold: 0.3  # lambda (paper: 0.3)
mode: global  # global: the best S_s over all frontiers decides (appendix, authors' code); per_frontier: the main text's equation
keep_margin: 0.0  # keep the pursued frontier unless another beats it by this much (0: re-decide freely)
