"""Asymmetric actor-critic PPO: the critic sees privileged observations, the actor only proprio.

In training the environment gives the privileged ``"state"`` observation (proprio followed by the
object's pose, :mod:`grasp_env.env`); the value function reads all of it, the policy only the
proprio part, so the trained policy is sensorless like the certified expert while its advantage
estimates can use the object's pose. At test time the policy runs on proprio observations: they are
padded with NaN to the training size (:func:`pad_privileged`, :class:`PadPrivileged`), which the
actor's input mask (:class:`ActorMask`) replaces by zeros, so a policy that read any privileged
entry would act NaN and the environment would refuse the action.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor


@dataclass(frozen=True)
class AsymmetricDefaults:
    """The observation the critic sees in training (the actor's is always ``"proprio"``)."""

    critic_obs: str = "state"


ASYMMETRIC = AsymmetricDefaults()
#: Critic observations :class:`~agents.learn.train.TrainSpec` accepts.
CRITIC_OBS_TYPES = (ASYMMETRIC.critic_obs,)


class ActorMask(BaseFeaturesExtractor):
    """The flat observation with its last ``privileged_dims`` entries set to 0 (NaN-safe)."""

    def __init__(self, observation_space: gym.spaces.Box, privileged_dims: int) -> None:
        """``observation_space``: the flat privileged Box; the actor keeps all but its last entries."""
        dim = int(np.prod(observation_space.shape))
        if not 0 < privileged_dims < dim:
            raise ValueError(f"privileged_dims must be in [1, {dim - 1}], got {privileged_dims}")
        super().__init__(observation_space, dim)
        keep = th.zeros(dim, dtype=th.bool)
        keep[: dim - privileged_dims] = True
        self.register_buffer("keep", keep, persistent=False)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        """Flattened observations, privileged entries replaced by zeros."""
        flat = th.flatten(observations, start_dim=1)
        return th.where(self.keep, flat, th.zeros_like(flat))


class AsymmetricActorCriticPolicy(ActorCriticPolicy):
    """SB3's ``MlpPolicy`` with separate feature extractors: the actor's masks the last
    ``privileged_dims`` observation entries (:class:`ActorMask`), the critic's sees them all."""

    def __init__(self, *args: Any, privileged_dims: int, **kwargs: Any) -> None:
        """Arguments of ``ActorCriticPolicy`` (its feature extractor not shared) and the number of
        privileged entries at the end of the observation."""
        kwargs["share_features_extractor"] = False
        self.privileged_dims = int(privileged_dims)
        super().__init__(*args, **kwargs)
        # the mask has no parameters, so the optimizer built by the parent is unaffected
        mask = ActorMask(self.observation_space, self.privileged_dims)
        self.features_extractor = self.pi_features_extractor = mask

    def _get_constructor_parameters(self) -> dict[str, Any]:
        """Saved with the model, so that loading rebuilds the mask."""
        return {**super()._get_constructor_parameters(), "privileged_dims": self.privileged_dims}


def pad_privileged(observation: np.ndarray, privileged_dims: int) -> np.ndarray:
    """``observation`` (proprio, 1-D or a batch) followed by ``privileged_dims`` NaN entries."""
    obs = np.asarray(observation, np.float32)
    pad = np.full((*obs.shape[:-1], privileged_dims), np.nan, np.float32)
    return np.concatenate([obs, pad], axis=-1)


class PadPrivileged(gym.ObservationWrapper):
    """A proprio environment whose observations carry NaN in place of the privileged entries, in the
    observation space of the privileged environment the policy trained on."""

    def __init__(self, env: gym.Env, privileged_space: gym.spaces.Box) -> None:
        """``privileged_space``: the training observation space (proprio entries first)."""
        super().__init__(env)
        n_env, n_priv = env.observation_space.shape[-1], privileged_space.shape[-1]
        if n_priv <= n_env:
            raise ValueError(f"privileged space ({n_priv} entries) must be larger than the "
                             f"environment's ({n_env})")
        self.privileged_dims = n_priv - n_env
        self.observation_space = privileged_space

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """The observation padded with NaN."""
        return pad_privileged(observation, self.privileged_dims)
