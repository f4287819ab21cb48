# PPO hyperparameters per environment id, in the rl-baselines3-zoo layout (hyperparams/ALGO.yml).
#
# Read by `certgrasp train --algo ppo` (agents/learn/hyperparams.py): `n_timesteps` is the default
# of --steps, `policy`, `n_envs` and `normalize` build the model and its vectorised environment,
# every other key is a stable_baselines3.PPO argument. rl_zoo3 reads the same file, e.g.
#   python -m rl_zoo3.train --algo ppo --env grasp_env/SensorlessGraspEasy-v0 \
#       --gym-packages grasp_env --conf-file hyperparams/ppo.yml
# (certgrasp train starts every episode from the shape's certified plan; rl_zoo3 makes the
# registered environment as it is, pass the certificate with --env-kwargs to do the same).
grasp_env/SensorlessGrasp-v0: &grasp-defaults
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_envs: 8
  normalize: false
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  ent_coef: 0.0

grasp_env/SensorlessGraspEasy-v0:
  <<: *grasp-defaults
