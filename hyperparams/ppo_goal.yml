# PPO hyperparameters of the plain-PPO goal-grasp variant of scripts/learning.py (no expert, no
# demonstrations), rl-baselines3-zoo layout; keys as in hyperparams/ppo.yml.
#
# Differences from ppo.yml: log_std_init -1 (exploration noise std 0.37 of the speed limit per
# step; SB3's default std 1 ends many exploratory episodes in the crush guard, and the smaller
# -2.5 of ppo_aided.yml learned more slowly in pilot runs not kept), VecNormalize on observations and
# rewards, shorter rollouts (8 x 128 steps for 15-step episodes).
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
  policy_kwargs: "dict(log_std_init=-1.0)"

grasp_env/SensorlessGraspEasy-v0:
  <<: *grasp-defaults
