# Per-shape settings of the asymmetric actor-critic PPO variant (`python -m scripts.learning run
# --variants ppo-asym-SHAPE`: the shape's goal-grasp variant ppo-goal-SHAPE, its settings and
# hyperparams/ppo_goal.yml unchanged, with a value function that also sees the object's pose in
# training; the policy reads proprio only). shape -> TrainSpec fields, as in
# hyperparams/ppo_goal_shapes.yml; why each value: docs/learning.md.
