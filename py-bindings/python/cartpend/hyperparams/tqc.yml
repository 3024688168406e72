# TQC recipes (sb3-contrib) for the cartpend tasks, read by `cartpend train --algo tqc`.
# Keys: those of sb3_contrib.TQC (policy_kwargs as a mapping), plus n_envs,
# n_timesteps, normalize, env_kwargs, eval, by_actuation and randomized as in ppo.yml.
# Override any key with `--set key=value`.
# format: 1

balance:
  # SAC's balance recipe (sac.yml, its voltage learning rate) with TQC's distributional
  # critics, tried against SAC's near bang-bang voltage command (the top quantiles dropped
  # curb over-estimation). NOT a working recipe: on the voltage drive (seed 0) it balanced
  # 0/11 in every selection evaluation to 200 k steps, where SAC's balanced 10-11/11 from
  # 175 k, and it ran at 75 steps/s beside one other job (SAC about 160 alone); stopped there.
  # Kept so that `--algo tqc` starts from SAC's values; docs/baselines.md has the row.
  n_envs: 4
  n_timesteps: 300000
  normalize: true
  env_kwargs:
    observation: estimate
    episode_length_s: 30.0
    initial_state: [[-0.1, -0.1, -0.2, -0.2], [0.1, 0.1, 0.2, 0.2]]
  policy: MlpPolicy
  learning_rate: lin_3.0e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.02
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  top_quantiles_to_drop_per_net: 2
  use_sde: true
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -3.0
    n_quantiles: 25
    n_critics: 2
  eval:
    every_steps: 25000
    starts: 10
    seconds: 30.0
