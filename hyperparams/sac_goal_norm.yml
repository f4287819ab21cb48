# SAC hyperparameters of the third SAC round on the goal-grasp task (`sac-goal-norm`, `sac-goal-norm-T`
# of scripts/learning.py), rl-baselines3-zoo layout; keys as in hyperparams/sac.yml.
#
# hyperparams/sac_goal_lowent.yml (fixed entropy coefficient 0.01) with one change: VecNormalize on
# the observations (not the rewards, so that the coefficient keeps its scale against them), as PPO
# and RecurrentPPO have it. The finger positions are divided by the workspace half-width (150 mm),
# so the 0.3 mm between the goal grasp and a crush is 0.002 in observation units; normalised
# by their running standard deviation they span more of the networks' input (the hypothesis this
# round tested). Of the one-seed settings trials of 50 k steps (docs/learning.md, "Per-shape
# settings tried"; none succeeded) the only one whose periodic evaluations, once crushing, stopped
# crushing for a while (40 k steps). The variant runs 50 k steps (scripts/learning.py), not
# n_timesteps.
grasp_env/SensorlessGrasp-v0: &grasp-defaults
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  n_envs: 1
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: !!float 3e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.99
  tau: 0.005
  train_freq: 4
  gradient_steps: 1
  ent_coef: 0.01
  policy_kwargs: "dict(net_arch=[64, 64])"

grasp_env/SensorlessGraspEasy-v0:
  <<: *grasp-defaults
