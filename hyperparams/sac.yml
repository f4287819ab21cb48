# SAC hyperparameters per environment id, in the rl-baselines3-zoo layout (hyperparams/ALGO.yml).
#
# Read by `certgrasp train --algo sac` (agents/learn/hyperparams.py); keys as in hyperparams/ppo.yml.
# SAC makes one gradient step per environment step, several times slower per step than PPO on one
# core; the budget is small accordingly. (SAC's action noise is an output of its actor, not
# log_std_init, which applies only with use_sde.)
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
  policy_kwargs: "dict(net_arch=[64, 64])"

grasp_env/SensorlessGraspEasy-v0:
  <<: *grasp-defaults
