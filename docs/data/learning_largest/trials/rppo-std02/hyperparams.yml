# RecurrentPPO (sb3-contrib) hyperparameters of the goal-grasp variant of scripts/learning.py
# (`recurrentppo-goal`, `recurrentppo-goal-T`), rl-baselines3-zoo layout; keys as in
# hyperparams/recurrentppo.yml.
#
# Those of hyperparams/ppo_goal.yml (log_std_init -1, VecNormalize, 8 x 128-step rollouts, batch
# 256, 10 epochs) with an LSTM policy (64 hidden units, one 64-unit layer after it), so that the
# comparison with ppo-goal is the memory and nothing else. Untuned.
grasp_env/SensorlessGrasp-v0: &grasp-defaults
  n_timesteps: !!float 1e6
  policy: 'MlpLstmPolicy'
  n_envs: 8
  normalize: true
  n_steps: 128
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  ent_coef: 0.0
  policy_kwargs: "dict(log_std_init=-1.6, lstm_hidden_size=64, net_arch=[64])"

grasp_env/SensorlessGraspEasy-v0:
  <<: *grasp-defaults
