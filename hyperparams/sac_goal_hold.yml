# SAC hyperparameters of the fourth SAC round on the goal-grasp task (`sac-goal-hold`,
# `sac-goal-hold-T` of scripts/learning.py), rl-baselines3-zoo layout; keys as in hyperparams/sac.yml.
#
# hyperparams/sac_goal_lowent.yml (fixed entropy coefficient 0.01) with one addition: hold_prob, an
# exploration scheme of agents/learn/hold.py (HoldStillSAC). With this probability per training
# step the sampled action is replaced by zero finger displacement (the hand holds still), executed
# and stored in the replay buffer. SAC's policy reaches the goal grasp pushing at nearly the speed
# limit and its critic never saw the stop tried there (docs/learning.md, "SAC's critic at the goal
# grasp"); the holds put that action into the replay buffer. No expert, plan or goal position enters
# the exploration: it is not a demonstration.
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
  ent_coef: 0.01
  hold_prob: 0.1
  policy_kwargs: "dict(net_arch=[64, 64])"

grasp_env/SensorlessGraspEasy-v0:
  <<: *grasp-defaults
