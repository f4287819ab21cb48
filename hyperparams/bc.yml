# Behaviour-cloning learner settings per environment id (the rl-baselines3-zoo layout of hyperparams/ALGO.yml).
#
# Read by `certgrasp train --algo bc` and scripts/train_all.py (agents/learn/hyperparams.py,
# load_imitation_hyperparams); `--hyperparams FILE` reads another file. The budgets (demonstrations,
# epochs) are command-line flags. Keys: history (stacked observations; `--history` > 1 overrides),
# hidden (MLP widths), min_updates (gradient steps per fit at least), batch_size, learning_rate,
# normalize (standardise inputs and targets on the training data), action ("target": the network
# predicts the fingers' next commanded positions, turned into the delta action from the sensed
# fingers; "delta": it predicts the delta action). Why these values (normalize is what matters;
# delta measured at least as well as target): docs/train_summary.md.
grasp_env/SensorlessGrasp-v0: &imitation-defaults
  history: 4
  hidden: [128, 128]
  min_updates: 3000
  batch_size: 256
  learning_rate: !!float 1e-3
  normalize: true
  action: delta

grasp_env/SensorlessGraspEasy-v0:
  <<: *imitation-defaults

grasp_env/SensorlessGraspCertified-v0:
  <<: *imitation-defaults
