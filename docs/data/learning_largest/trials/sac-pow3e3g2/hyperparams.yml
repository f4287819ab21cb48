# trial sac-pow3e3g2: out/hp/sac_pow3.yml with a fixed entropy coefficient of 0.001 (for 0.01) and gradient_steps 2 (two gradient steps per environment step)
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
  gradient_steps: 2
  ent_coef: 0.001
  hold_prob: 0.1
  policy_kwargs: "dict(net_arch=[64, 64], action_power=3.0)"

grasp_env/SensorlessGraspEasy-v0:
  <<: *grasp-defaults
