# PPO hyperparameters of the plain-PPO curriculum variant of scripts/learning.py (no expert),
# rl-baselines3-zoo layout; keys as in hyperparams/ppo.yml.
#
# Differences from ppo.yml: log_std_init -2.5 (exploration noise of 0.08 of the speed limit per
# step; at the default std 1 the crush guard ends most exploratory episodes within a few steps,
# `python -m scripts.learning diagnose`), VecNormalize on observations and rewards, shorter
# rollouts (8 x 128 steps for 40-step episodes).
grasp_env/SensorlessGrasp-v0: &grasp-defaults
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  n_envs: 8
  normalize: true
  n_steps: 128
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  ent_coef: 0.0
  policy_kwargs: "dict(log_std_init=-2.5)"

grasp_env/SensorlessGraspEasy-v0:
  <<: *grasp-defaults
