"""Scene-graph imagination: where the unknown space next to the frontiers lies, and what a predictor imagines
there (paper section "Symbolic world imagination")."""
