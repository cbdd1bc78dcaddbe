"""Statistics, tables and figures, the study and sweep tables. Reads results files only: it never
imports jax or reaches into training."""
