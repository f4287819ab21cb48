# PPO hyperparameters of the goal-grasp variant on pixel observations (scripts/learning.py's
# ppo-goal-pixels-SHAPE: obs_type pixels_proprio, a rendered frame beside the proprio vector),
# rl-baselines3-zoo layout; keys as in hyperparams/ppo_goal.yml, which it follows except:
# MultiInputPolicy (SB3's NatureCNN on the frame, an MLP on the proprio vector), and VecNormalize
# on the proprio key only (SB3 scales images itself, /255).
grasp_env/SensorlessGrasp-v0: &grasp-defaults
  n_timesteps: !!float 1e5
  policy: 'MultiInputPolicy'
  n_envs: 8
  normalize: "dict(norm_obs_keys=['agent_pos'])"
  n_steps: 128
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  ent_coef: 0.0
  policy_kwargs: "dict(log_std_init=-1.0)"

grasp_env/SensorlessGraspEasy-v0:
  <<: *grasp-defaults
