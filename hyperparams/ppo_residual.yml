# PPO hyperparameters of the residual variants of scripts/learning.py (a learned correction on top
# of the certified expert), rl-baselines3-zoo layout; keys as in hyperparams/ppo.yml.
#
# Differences from ppo.yml: log_std_init -1 (noise std 0.37 times the residual scale; at std 1
# the crush guard ends most exploratory episodes, `python -m scripts.learning diagnose`),
# VecNormalize on observations and rewards, shorter rollouts (8 x 128 steps for 40-step episodes).
grasp_env/SensorlessGrasp-v0: &grasp-defaults
  n_timesteps: !!float 3e4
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
