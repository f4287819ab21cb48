# RecurrentPPO (sb3-contrib) hyperparameters of the third round on the goal-grasp task
# (`recurrentppo-goal-lowstd` of scripts/learning.py), rl-baselines3-zoo layout; keys as in
# hyperparams/recurrentppo.yml.
#
# hyperparams/recurrentppo_goal.yml with one change: log_std_init -1.6 instead of -1 (initial
# exploration noise std 0.20 of the speed limit per step instead of 0.37). At the goal grasp a
# finger pushed 0.3 mm (0.06 of the speed limit) too far inwards ends the episode in the crush
# guard, so with std 0.37 nearly every sampled action there crushes; in the 300 k-step runs of
# recurrentppo_goal.yml the learned std fell from 0.34 to 0.13-0.15 and one seed of three learned the stop
# (docs/learning.md).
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
