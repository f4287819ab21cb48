"""Learned agents: behaviour cloning, DAgger (certified expert as labeller), PPO (with history stacking)."""


def single_threaded_torch() -> None:
    """Run torch on one thread (reproducible results, a fair share of the CPU); called by every
    function of this package that trains or runs a torch model, not at import."""
    import torch

    if torch.get_num_threads() != 1:
        torch.set_num_threads(1)
