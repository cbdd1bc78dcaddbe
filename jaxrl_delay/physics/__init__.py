"""Structures and their exact discretisation, ground motions (readers, synthetic), and the float64
reference simulation. SI units throughout. Knows nothing of reinforcement learning."""
