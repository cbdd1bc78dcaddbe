# The embedded synthetic Clough-Penzien motion (seed 1992, PGA 0.725 g, 48 s): no files needed.
source: default
