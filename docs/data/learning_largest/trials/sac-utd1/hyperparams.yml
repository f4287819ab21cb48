# trial sac-utd1: hyperparams/sac_goal_hold.yml with train_freq 1 (one gradient step per environment step, SAC's default update-to-data ratio, 4x the rounds before)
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
  train_freq: 1
  gradient_steps: 1
  ent_coef: 0.01
  hold_prob: 0.1
  policy_kwargs: "dict(net_arch=[64, 64])"

grasp_env/SensorlessGraspEasy-v0:
  <<: *grasp-defaults
