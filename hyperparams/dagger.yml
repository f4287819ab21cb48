# DAgger learner settings per environment id (the rl-baselines3-zoo layout of hyperparams/ALGO.yml).
#
# Read by `certgrasp train --algo dagger` and scripts/train_all.py (agents/learn/hyperparams.py,
# load_imitation_hyperparams); `--hyperparams FILE` reads another file. The budgets (episodes,
# iterations, epochs) are command-line flags. The keys of hyperparams/bc.yml (the behaviour-cloning
# fit of every iteration) plus beta: iteration i executes the expert's action with probability
# beta ** i. Why these values: docs/train_summary.md.
grasp_env/SensorlessGrasp-v0: &imitation-defaults
  history: 4
  hidden: [128, 128]
  min_updates: 3000
  batch_size: 256
  learning_rate: !!float 1e-3
  normalize: true
  action: delta
  beta: 0.5

grasp_env/SensorlessGraspEasy-v0:
  <<: *imitation-defaults

grasp_env/SensorlessGraspCertified-v0:
  <<: *imitation-defaults
