# Domain-randomization ranges `cartpend train --randomize` uses when the
# training profile has no [randomize] table of its own; `cartpend bench
# --robustness` draws held-out profiles from them (seeds training never used).
# Each is {dotted parameter path: [low, high]}, drawn uniformly at every reset.
# Around report-rig: masses +-10 %, rail friction +-30 % (Coulomb below the
# breakaway force in every draw), a second of command delay is not drawn (it
# is a whole-sample count).
# format: 1

ranges:
  rig.cart_mass_kg: [1.17, 1.43]
  rig.pendulum_mass_kg: [0.25, 0.30]
  effects.viscous.rail_viscous_n_s_per_m: [3.6, 6.7]
  effects.coulomb.coulomb_n: [3.7, 5.3]
  effects.stiction.breakaway_n: [5.72, 7.4]
  effects.sensor_noise.noise_theta_rad: [0.0003, 0.001]
