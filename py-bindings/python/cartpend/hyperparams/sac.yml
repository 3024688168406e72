# SAC recipes for the cartpend tasks, read by `cartpend train --algo sac`.
# Keys: those of stable_baselines3.SAC (policy_kwargs as a mapping), plus n_envs,
# n_timesteps, normalize, env_kwargs and eval as in ppo.yml.
# Override any key with `--set key=value`.
# format: 1

balance:
  n_envs: 8
  n_timesteps: 400000
  normalize: true
  env_kwargs:
    observation: history
    history_length: 4
    episode_length_s: 30.0
  policy: MlpPolicy
  learning_rate: 3.0e-4
  buffer_size: 400000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 2
  ent_coef: auto
  policy_kwargs:
    net_arch: [64, 64]
  eval:
    every_steps: 50000
    starts: 10
    seconds: 30.0

swingup:
  n_envs: 8
  n_timesteps: 600000
  normalize: true
  env_kwargs:
    observation: history
    history_length: 4
  policy: MlpPolicy
  learning_rate: 3.0e-4
  buffer_size: 600000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 2
  policy_kwargs:
    net_arch: [256, 256]
  eval:
    every_steps: 100000
    starts: 12
    seconds: 15.0
