# Per-shape settings of the waypoint-cost PPO variant (`python -m scripts.learning run --variants
# ppo-waypoints-SHAPE`; scripts/learning.py's WAYPOINT_SPEC: the goal-grasp variant's
# hyperparams/ppo_goal.yml, sparse reward, failure penalty 10, no goal-grasp cost or shaping, a cost
# 0.1 per step towards the certified plan's reference finger positions at the same control step,
# 300 k steps). shape -> TrainSpec fields, as in hyperparams/ppo_goal_shapes.yml. Episodes are the
# certified plan's control steps (grasp_env.reference at the expert's speed fraction) plus 3; why
# each value: docs/learning.md.
I-beam:
  episode_steps: 26  # plan: 23 control steps
