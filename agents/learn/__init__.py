"""Learned agents: behaviour cloning, DAgger (certified expert as labeller), PPO (with history stacking)."""
