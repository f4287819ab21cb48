# PPO hyperparameters of hyperparams/ppo_goal.yml with one change: log_std_init -1.6 instead of -1
# (initial exploration noise std 0.20 of the speed limit per step instead of 0.37), the change that
# let RecurrentPPO learn the stop at the goal grasp (hyperparams/recurrentppo_goal_lowstd.yml);
# tried with the asymmetric actor-critic on the I-beam and the U; the cross's goal-grasp variant's
# setting (hyperparams/ppo_goal_shapes.yml, docs/learning.md).
grasp_env/SensorlessGrasp-v0: &grasp-defaults
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_envs: 8
  normalize: true
  n_steps: 128
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  ent_coef: 0.0
  policy_kwargs: "dict(log_std_init=-1.6)"

grasp_env/SensorlessGraspEasy-v0:
  <<: *grasp-defaults
