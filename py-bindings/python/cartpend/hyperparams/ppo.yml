# PPO recipes for the cartpend tasks, read by `cartpend train --algo ppo`.
# Keys: those of stable_baselines3.PPO (policy_kwargs as a mapping), plus
#   n_envs, n_timesteps     parallel envs and training env-steps
#   normalize               VecNormalize on observations and rewards (saved with the model)
#   env_kwargs              environment keywords for training (observation option, episode length, ...)
#   eval                    the evaluation callback: every_steps, starts, seconds (keeps the best model)
#   by_actuation            values for one drive (current or voltage) that replace the task's own
#                           when training on it, nested mappings merged key by key
#   randomized              values that replace the task's own with --randomize (merged the same way)
# "lin_X" as a learning rate is a linear decay from X to 0 (as rl-zoo3); a mapping
#   {adaptive: X, desired_kl: K, max_rate: M} is a rate that starts at X and follows the KL of each
#   update (cartpend/adaptive_rate.py): it does not stretch with n_timesteps.
# TASK is the task's default recipe; TASK@NAME a named one (`cartpend train --recipe NAME`).
# Override any key with `--set key=value` (dotted for nested: --set env_kwargs.history_length=8).
# format: 1


# The default recipes: many envs, short rollouts, a few epochs of large minibatches, and a
# learning rate that follows the updates' KL (legged_gym's way: "learning to walk in minutes").
# What made them learn and hold (docs/baselines.md, "The fast recipes: what it took"):
# - episodes short enough that every env resets several times in a training: 1024 envs on
#   30 s episodes never reset in 3 M steps, so the starts were seen only while the policy was
#   still random, and the final model fell from them within 3 s (0/21);
# - envs out of lockstep (stagger_starts): reset together, every rollout is one slice of the
#   episode (the same kick, the same phase of the reference);
# - a rate capped at 1e-3: at 1e-2 (legged_gym's cap) nothing balanced by 1 M steps;
# - a horizon long enough to see the cart drift into the soft limit (Balance: gamma 0.995).
balance:
  n_envs: 256
  # every env's first episode cut at a random step: episodes out of lockstep (training.StaggeredStarts)
  stagger_starts: true
  # every protocol start by about 1.5-2 M steps in most seeds; the slowest seen needed over 2 M
  n_timesteps: 3000000
  normalize: true
  env_kwargs:
    observation: estimate
    # shorter than the protocol's 30 s, so every env resets several times; the 30 s runs are
    # held all the same, since the value bootstraps over the time limit and the observation
    # has no clock
    episode_length_s: 20.0
    initial_state: [[-0.1, -0.1, -0.2, -0.2], [0.1, 0.1, 0.2, 0.2]]
  policy: MlpPolicy
  n_steps: 64                 # 16 k env-steps a rollout
  batch_size: 4096            # 4 minibatches
  n_epochs: 5
  # a 1 s horizon (gamma 0.995, lambda 0.98): at 0.99 / 0.95 the policy lost the cart's slow drift
  # into the soft limit, which takes 5-10 s, in 2 of 4 seeds by 4 M steps (docs/baselines.md)
  gamma: 0.995
  gae_lambda: 0.98
  learning_rate: {adaptive: 1.0e-3, desired_kl: 0.01, max_rate: 1.0e-3}
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 1.0
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.0
  eval:
    every_steps: 500000
    # 20 held-out starts and the report's (protocol seed 1)
    starts: 20
    seconds: 30.0
    # early stopping: three evaluations in a row that balance every start end the training, and
    # that model is the final one. Without it the models tightened their control as their action
    # noise shrank (0.3 -> 0.04) and some lost the cart's drift again: 55/63 at 6 M steps (2x),
    # against 102/105 at 3 M (docs/baselines.md, "Stable at any step count")
    stop_after: 3
  randomized:
    # with --randomize: the last 8 readings and commands, not the estimate (see balance@classic)
    n_timesteps: 3000000
    env_kwargs:
      observation: history
      history_length: 8

# The recipes before 2026-12-24 (`--recipe classic`): 16 envs x 512 steps, 10 epochs, a linear decay.

balance@classic:
  n_envs: 16
  # learns to balance every protocol start by about 500 k steps; trained to 2.4x that, stable
  n_timesteps: 1200000
  normalize: true
  env_kwargs:
    # the EKF's state estimate from the measured x and theta and the command sent: the raw
    # readings (x_dot from encoder differences, the filtered theta_dot) make PPO collapse
    # after it has learned (see docs/baselines.md)
    observation: estimate
    episode_length_s: 30.0    # long episodes: a policy must hold the cart near the centre
    # starts as wide as the evaluation protocol's box
    initial_state: [[-0.1, -0.1, -0.2, -0.2], [0.1, 0.1, 0.2, 0.2]]
  policy: MlpPolicy
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_1.0e-4
  clip_range: 0.1             # 0.2 learns the same but drifts on one start in three of 21 late in training
  target_kl: 0.02
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.0
  eval:
    every_steps: 100000
    starts: 10
    seconds: 30.0
  randomized:
    # with --randomize: the last 8 readings and commands, not the estimate. The estimate's
    # observer runs on the nominal model (as a deployed one does), so on a drawn rig it is
    # wrong where the policy cannot see it: trained so, PPO fell on the +50 % friction rig. From
    # a history it infers the rig, and holds it (docs/baselines.md, the transfer check).
    # Learns every selection start by 600 k steps and keeps them all to 2 M (3.3x)
    n_timesteps: 2000000
    env_kwargs:
      observation: history
      history_length: 8

track@classic: &track_classic
  n_envs: 16
  # follows the reference to the LQI's error by about 1.5 M steps (docs/baselines.md)
  n_timesteps: 3000000
  normalize: true
  env_kwargs:
    # as Balance: the EKF's estimate, then x_ref and its rate
    observation: estimate
    episode_length_s: 30.0
    initial_state: [[-0.1, -0.1, -0.2, -0.2], [0.1, 0.1, 0.2, 0.2]]
  policy: MlpPolicy
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  # a long horizon (2.5 s): the cart must start moving before the reference does
  gamma: 0.998
  gae_lambda: 0.98
  learning_rate: lin_1.0e-4
  clip_range: 0.1
  target_kl: 0.02
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.0
  eval:
    every_steps: 100000
    starts: 10
    seconds: 30.0

swingup@classic: &swingup_classic
  n_envs: 16
  # learns the catch by about 1.8 M steps and keeps it from 3.2 M on (docs/baselines.md)
  n_timesteps: 5000000
  normalize: true
  env_kwargs:
    # the EKF holds over the whole circle (it relinearizes every period)
    observation: estimate
    # as long as the protocol's runs: up within 10 s, then held
    episode_length_s: 15.0
  policy: MlpPolicy
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: lin_3.0e-4
  # as Balance's: 0.2 / 0.03 learned the catch but lost and found it again every few 100 k steps
  clip_range: 0.1
  target_kl: 0.02
  policy_kwargs:
    net_arch: [64, 64]
  eval:
    every_steps: 200000
    starts: 12
    seconds: 15.0

# SwingUp's default: the classic recipe with early stopping (three selection evaluations in a row
# that swung up and held every start end the training, and that model is the final one), so the
# final model does not depend on the budget (seed 0: stopped at 2.4 M of 5 M steps; docs/baselines.md)
swingup:
  <<: *swingup_classic
  eval:
    every_steps: 200000
    starts: 12
    seconds: 15.0
    stop_after: 3

# (SwingUp's fast recipe, swingup@fast at the end, does not catch yet: 0/20 in 8 M steps, and the
# classic one on 64 envs 0/20 in 5 M; docs/baselines.md, "The fast recipes: what it took".)

# Track's default: many envs out of lockstep, an adaptive rate, early stopping on the tracking
# error, and the selection's best as the final model (the classic 16-env recipe is track@classic;
# track@fast names this one too, as before). Balance's fast recipe (256 envs, minibatches of 4096)
# balanced every start but did not follow the reference (0.19 m rms in 6 M steps, the LQI 0.030):
# Track needs more, smaller updates per sample. 64 envs x 128 steps, 5 epochs of 16 minibatches of
# 512 and a rate capped at 3e-4 follow it to the LQI's error; with Track's reward before its wide
# error term, one seed in five balanced and never followed (0.13-0.20 m: the reward was flat beyond
# 5 cm of error); with it, every seed of five on each drive follows within 0.031 m (docs/baselines.md,
# "Track, the default recipe"). At a rate cap of 1e-3 the final models lost 1-2 of 21 starts, the cart
# overshooting into the soft limit within 0.7 s.
track: &track_fast
  n_envs: 64
  stagger_starts: true
  # an upper bound: early stopping ends a training that tracks within 3 cm (7 of 10 seed trainings,
  # five a drive, stopped at 2.0-5.0 M)
  n_timesteps: 5000000
  normalize: true
  env_kwargs:
    # as Balance: the EKF's estimate, then x_ref and its rate
    observation: estimate
    # two periods of the 8 s reference
    episode_length_s: 16.0
    initial_state: [[-0.1, -0.1, -0.2, -0.2], [0.1, 0.1, 0.2, 0.2]]
  policy: MlpPolicy
  n_steps: 128                # 8 k env-steps a rollout
  batch_size: 512             # 16 minibatches
  n_epochs: 5
  # a long horizon (2.5 s): the cart must start moving before the reference does
  gamma: 0.998
  gae_lambda: 0.98
  learning_rate: {adaptive: 3.0e-4, desired_kl: 0.01, max_rate: 3.0e-4}
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 1.0
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.0
  eval:
    every_steps: 500000
    starts: 10
    seconds: 30.0
    # early stopping once three selection evaluations in a row balanced every start and followed
    # the reference within 3 cm rms (the current LQI's 0.030 m): balancing alone comes first, at
    # 0.1 m rms, so a streak on it would stop a policy that does not track yet
    stop_after: 3
    stop_figure_max: 0.03
    # the final model is the selection's best: some trainings reach the LQI's error by 1-1.5 M steps,
    # never meet the stopping rule, and drift from it for the rest of any budget (0.029 m at 1 M,
    # 0.10 m at 5 M, 0.07 m at 20 M)
    final: best
    # and such a training ends 2 M steps after its best (4 evaluations without a new one): over the
    # 19 trainings of the 1x, 2x and 4x runs it stops 2 of them at 3.0 and 3.5 M (not 5, 10 or 20 M)
    # and changes no final model (docs/baselines.md, "Stable at any step count")
    stop_patience: 4
track@fast: *track_fast

swingup@fast:
  n_envs: 256
  # every env's first episode cut at a random step: episodes out of lockstep (training.StaggeredStarts)
  stagger_starts: true
  n_timesteps: 8000000
  normalize: true
  env_kwargs:
    observation: estimate
    episode_length_s: 10.0
  policy: MlpPolicy
  n_steps: 64
  batch_size: 4096
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: {adaptive: 1.0e-3, desired_kl: 0.01, max_rate: 1.0e-3}
  clip_range: 0.2
  max_grad_norm: 1.0
  policy_kwargs:
    net_arch: [64, 64]
  eval:
    every_steps: 1000000
    starts: 12
    seconds: 15.0
