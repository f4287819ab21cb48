# SAC hyperparameters per environment id, in the rl-baselines3-zoo layout (hyperparams/ALGO.yml).
#
# Read by `certgrasp train --algo sac` (agents/learn/hyperparams.py); keys as in hyperparams/ppo.yml.
# SAC makes one gradient step per environment step, about 5x slower per step than PPO on one core;
# the budget is small accordingly. log_std_init -3 starts with actions of about 0.05 of the speed
# limit: larger random motions make the crush guard end most episodes within a few steps.
grasp_env/SensorlessGrasp-v0: &grasp-defaults
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  n_envs: 1
  normalize: false
  learning_rate: !!float 3e-4
  buffer_size: 100000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: 'auto'
  policy_kwargs: "dict(log_std_init=-3, net_arch=[64, 64])"

grasp_env/SensorlessGraspEasy-v0:
  <<: *grasp-defaults
