# SAC hyperparameters of the goal-grasp variant of scripts/learning.py (`sac-goal`, `sac-goal-T`: no
# expert, no demonstrations, proprio observations), rl-baselines3-zoo layout; keys as in
# hyperparams/sac.yml. The reward wrappers and the 15-step episodes are those of ppo-goal.
#
# Untuned: SB3's SAC defaults except a smaller network (64 x 64, PPO's default size) and
# train_freq 4 / gradient_steps 1 (one gradient step per 4 environment steps, as in the zoo's
# entries for slow environments), which keeps SAC within the shared machine's budget
# (docs/learning.md); no VecNormalize (the observations are already in [-1, 1]).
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
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[64, 64])"

grasp_env/SensorlessGraspEasy-v0:
  <<: *grasp-defaults
