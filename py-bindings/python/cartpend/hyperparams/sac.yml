# SAC recipes for the cartpend tasks, read by `cartpend train --algo sac`.
# Keys: those of stable_baselines3.SAC (policy_kwargs as a mapping), plus n_envs,
# n_timesteps, normalize, env_kwargs, eval, by_actuation and randomized as in ppo.yml.
# TASK is the task's default recipe; TASK@NAME a named one (`cartpend train --algo sac --recipe NAME`).
# Override any key with `--set key=value`.
# format: 1


# The default: 16 envs, two gradient steps a vector step (one per 8 env-steps), a constant rate,
# and early stopping on the selection evaluation (three evaluations of 21 held-out runs in a row
# that balance every start end the training; that model is the final one). At a constant rate
# without it the final models fell (0/21, 0/21; their best checkpoints 21/21), and a linear decay
# at this update ratio learned late (7/21, 0/21); docs/baselines.md, "SAC".
balance:
  n_envs: 16
  # a budget: the runs so far stopped at 275-325 k steps
  n_timesteps: 400000
  normalize: true
  env_kwargs:
    # as PPO's recipe: the EKF's estimate, long episodes, the protocol's start box
    observation: estimate
    episode_length_s: 30.0
    initial_state: [[-0.1, -0.1, -0.2, -0.2], [0.1, 0.1, 0.2, 0.2]]
  policy: MlpPolicy
  learning_rate: 7.3e-4
  buffer_size: 400000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.02
  train_freq: 1
  gradient_steps: 2
  ent_coef: auto
  use_sde: true
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -3.0
  eval:
    every_steps: 25000
    starts: 20
    seconds: 30.0
    stop_after: 3
  by_actuation:
    voltage:
      # on the estimate every SAC recipe tried learned a near bang-bang command (25 V rms, 6x the
      # LQR's); on the last 8 readings and commands at 1.5e-4 it balances near the LQR's voltage
      learning_rate: 1.5e-4
      env_kwargs:
        observation: history
        history_length: 8

# The recipe before 2026-12-24 (`--recipe classic`): 4 envs, a rate decayed linearly to 0.
balance@classic:
  n_envs: 4
  n_timesteps: 300000
  normalize: true
  env_kwargs:
    # as PPO's recipe: the EKF's estimate, long episodes, the protocol's start box
    observation: estimate
    episode_length_s: 30.0
    initial_state: [[-0.1, -0.1, -0.2, -0.2], [0.1, 0.1, 0.2, 0.2]]
  policy: MlpPolicy
  # decayed to 0: at a constant rate SAC balanced 10/11 at 225 k steps and lost it by 300 k
  learning_rate: lin_7.3e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.02
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  use_sde: true
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -3.0
  eval:
    every_steps: 25000
    starts: 10
    seconds: 30.0
  by_actuation:
    voltage:
      # at lin_7.3e-4 the voltage drive's selection evaluations swung 11/11 -> 1/11 -> 7/11 over the
      # last 50 k steps (final 11/21); at lin_3e-4 they held 10-11/11 from 175 k steps on (seed 0,
      # final 16/21; seed 1 final 12/21): better, and still short of the 95 % target.
      # On the estimate every SAC recipe tried learned a near bang-bang command (25 V rms, 6x the
      # LQR's) and lost 4-9 of 21 runs to it. On the last 8 readings and commands at lin_3e-4:
      # seed 0 final 21/21 at 8.6 V rms, seed 1 swung after 125 k steps and ended 15/21; at
      # lin_1.5e-4 both end 21/21 near the LQR's voltage (3.8 / 4.0 V rms), holding 11/11 in
      # every selection evaluation from 100 k (seed 0) and 175 k (seed 1) steps
      learning_rate: lin_1.5e-4
      env_kwargs:
        observation: history
        history_length: 8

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
