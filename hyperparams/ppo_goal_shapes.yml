# Per-shape settings of the goal-grasp PPO variant (`python -m scripts.learning run --variants
# ppo-goal-SHAPE`) where the shared ones of scripts/learning.py's GOAL_SPEC (15-step episodes, goal
# cost 0.1, failure penalty 2, shaping 1, 300 k steps, hyperparams/ppo_goal.yml) fail.
# shape -> TrainSpec fields (episode_steps, steps, eval_freq, goal_cost, failure_penalty, shaping,
# hyperparams: another rl-baselines3-zoo file for the PPO arguments). These are settings of the
# training environment's wrappers and episode length, which the zoo's per-env-id entries cannot
# express (every shape is the one id grasp_env/SensorlessGrasp-v0 with another `shape`); why each
# value: docs/learning.md.
hourglass:
  # its farthest finger's straight way to the goal grasp takes 19.8 control steps at the speed limit:
  # with the shared 15 steps it times out 24 mm short; with 25 the policy crushes after reaching
  # the grasp (failure penalty 2 or 5), as the square does with 40 (trials hg25, hg25p5, hg20)
  episode_steps: 20
cross:
  # with the shared settings (log_std_init -1 of ppo_goal.yml) seeds 0 and 2 reach its ray-ring goal
  # grasp and crush every episode: seed 0 passes it at half the speed limit and crushes in the next
  # step with a finger 0.35 mm past its goal position, seed 2 drifts past it (100/300; `approach`
  # in docs/learning.md); with log_std_init -1.6 (noise std 0.20) 291/300 over 3 seeds (trial
  # cross-std16)
  hyperparams: hyperparams/ppo_goal_lowstd.yml
