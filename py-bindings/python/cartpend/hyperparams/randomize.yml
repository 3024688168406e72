# Domain-randomization ranges `cartpend train --randomize` uses when the
# training profile has no [randomize] table of its own; `cartpend bench
# --robustness` draws held-out profiles from them (seeds training never used).
# `ranges`: {dotted parameter path: [low, high]}, each drawn uniformly at every
# reset. `scales`: {group: {factor: [low, high], paths: [...]}}, one factor drawn
# at every reset multiplies every path's profile value (a profile's
# [randomize.scale.GROUP]).
# Around report-rig: masses +-10 %, the angle noise, and the rail's friction
# x 0.3 to x 1.9 as one factor on viscous, Coulomb and breakaway (they rise and
# fall together on a real rail, and one factor keeps breakaway above Coulomb;
# drawn apart, ranges this wide would not). The range is wide on purpose: over
# x 0.7 to x 1.6 the randomized PPO held that range and lost the pendulum just
# outside it (x 0.3: 0/21 protocol runs, x 1.8: 1/21); over x 0.3 to x 1.9 it
# holds 20/21 and 18/21 there (docs/baselines.md, the friction sweep). Command
# delay is not drawn (it is a whole-sample count).
# format: 2

ranges:
  rig.cart_mass_kg: [1.17, 1.43]
  rig.pendulum_mass_kg: [0.25, 0.30]
  effects.sensor_noise.noise_theta_rad: [0.0003, 0.001]
scales:
  rail_friction:
    factor: [0.3, 1.9]
    paths:
      - effects.viscous.rail_viscous_n_s_per_m
      - effects.coulomb.coulomb_n
      - effects.stiction.breakaway_n
