# PPO arguments of trial 7 of the Optuna sweep on the hourglass
# (python -m scripts.learning_tune; docs/bench_tune.md), objective 0.0048.
# Not a default: at 300 k steps on seeds 0-2 it scored 46/300, below the untuned 82/300
# (docs/learning.md, trial hg-tuned).
grasp_env/SensorlessGrasp-v0:
  n_timesteps: 1000000.0
  policy: MlpPolicy
  n_envs: 8
  normalize: true
  n_steps: 128
  batch_size: 128
  n_epochs: 10
  learning_rate: 0.0004856737965045243
  gamma: 0.99
  ent_coef: 0.0
  policy_kwargs: dict(log_std_init=-0.5867046098567728, net_arch=[256, 256])
  gae_lambda: 0.95
  clip_range: 0.2
