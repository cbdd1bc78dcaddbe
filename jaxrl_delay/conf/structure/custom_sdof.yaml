# A custom SDOF from mass [kg], period [s] and damping ratio [-]; override the values.
preset: null
mass: 2000.0
period: 0.3
damping_ratio: 0.02
