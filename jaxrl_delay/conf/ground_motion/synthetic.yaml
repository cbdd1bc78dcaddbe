# A fresh Clough-Penzien draw every episode; the reward normalisers come from the draw with this seed.
source: synthetic
seed: 1992
