"""Model-based controllers to compare learners against (LQR with a delay predictor). Knows nothing
of learners."""
