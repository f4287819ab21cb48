# SAC hyperparameters of the second SAC round on the goal-grasp task (`sac-goal-lowent`,
# `sac-goal-lowent-T` of scripts/learning.py), rl-baselines3-zoo layout; keys as in hyperparams/sac.yml.
#
# hyperparams/sac_goal.yml with one change: a fixed entropy coefficient of 0.01 instead of 'auto'
# (which starts at 1.0). The per-step rewards of this task are a few tenths; at a coefficient near 1
# SAC's entropy bonus (several nats per step for the 8-dimensional action) outweighs them and acts as
# a bonus for staying alive, and an episode that crushes forfeits it: the policy learned to keep the
# fingers away from the object (docs/learning.md, "SAC: why it learned the wrong direction").
grasp_env/SensorlessGrasp-v0: &grasp-defaults
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  n_envs: 1
  normalize: false
  learning_rate: !!float 3e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.99
  tau: 0.005
  train_freq: 4
  gradient_steps: 1
  ent_coef: 'auto_0.01'
  target_entropy: 0.0
  policy_kwargs: "dict(net_arch=[64, 64])"

grasp_env/SensorlessGraspEasy-v0:
  <<: *grasp-defaults
