# RecurrentPPO (sb3-contrib) hyperparameters per environment id, rl-baselines3-zoo layout.
#
# Read by `certgrasp train --algo recurrentppo`; keys as in hyperparams/ppo.yml. The LSTM carries
# the history the sensorless task needs (instead of --history stacking).
grasp_env/SensorlessGrasp-v0: &grasp-defaults
  n_timesteps: !!float 1e6
  policy: 'MlpLstmPolicy'
  n_envs: 8
  normalize: false
  n_steps: 128
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  ent_coef: 0.0
  policy_kwargs: "dict(lstm_hidden_size=64, net_arch=[64])"

grasp_env/SensorlessGraspEasy-v0:
  <<: *grasp-defaults
