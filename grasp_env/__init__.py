"""Gymnasium environments for certified sensorless grasping; importing this registers them.

Ids (namespace ``grasp_env``, string entry points):

* ``grasp_env/SensorlessGrasp-v0``: the default T with 4 fingers (as its shipped certificate) and a
  ±1 cm, ±0.1 rad pose box.
* ``grasp_env/SensorlessGraspEasy-v0``: a debugging variant — the 6 cm square, 4 fingers, a
  ±5 mm, ±0.05 rad pose box and 100-step episodes.
* ``grasp_env/SensorlessGraspCertified-v0``: a library shape on its shipped certified plan
  (keywords ``shape``, default the T, and ``plan``: ``"largest"``, the default, the largest
  certified set shipped, or ``"mip"``, the MIP plan). Initial poses are drawn from the certified
  initial set and the fingers start at the plan's first waypoints, so the certified expert
  succeeds by construction. Built by :class:`agents.certified_env.CertifiedGraspEnv` (the plan
  library owns the shipped certificates); registered here by its entry-point string only.

The first two ids use no certificate (their pose boxes are not certified sets); pass
``certificate=`` to use one.

``gym.make("grasp_env:grasp_env/SensorlessGrasp-v0")`` imports the package first (useful in
subprocesses). Every keyword of :class:`grasp_env.config.EnvConfig` can be overridden in ``gym.make``.

Each id registers ``max_episode_steps`` equal to its ``episode_steps``, the step at which the
environment truncates itself, so the ``TimeLimit`` of ``gym.make`` and the environment agree (and
Minari stores the limit). To change the episode length pass both:
``gym.make(ID, episode_steps=K, max_episode_steps=K)``.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from grasp_env.config import EnvConfig

ENTRY_POINT = "grasp_env.env:SensorlessGraspEnv"
#: The default environment id (the one training, demonstrations and the hyperparameter files use).
ENV_ID = "grasp_env/SensorlessGrasp-v0"

#: id -> keyword arguments of the registered variants (all JSON-serialisable).
VARIANTS: dict[str, dict] = {
    ENV_ID: {},
    "grasp_env/SensorlessGraspEasy-v0": {
        "shape": "square",
        "n_fingers": 4,
        "init_pose_set": {"kind": "box", "half_widths": [0.005, 0.005, 0.05], "center": [0.0, 0.0, 0.0]},
        "episode_steps": 100,
    },
}

#: The id of the environment on a shipped certified plan, and its entry point (in ``agents``).
CERTIFIED_ENV_ID = "grasp_env/SensorlessGraspCertified-v0"
CERTIFIED_ENTRY_POINT = "agents.certified_env:CertifiedGraspEnv"
#: id -> (entry point, keyword arguments) of every registered id.
_REGISTERED: dict[str, tuple[str, dict]] = {
    **{i: (ENTRY_POINT, kw) for i, kw in VARIANTS.items()},
    CERTIFIED_ENV_ID: (CERTIFIED_ENTRY_POINT, {"shape": "T", "plan": "largest"}),
}

for _id, (_entry, _kwargs) in _REGISTERED.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point=_entry,
            kwargs=dict(_kwargs),
            nondeterministic=False,
            max_episode_steps=int(_kwargs.get("episode_steps", EnvConfig.episode_steps)),
        )


def __getattr__(name: str):
    # Lazy: ``import grasp_env`` stays cheap (pymunk loads only when an environment is built).
    if name == "SensorlessGraspEnv":
        from grasp_env.env import SensorlessGraspEnv

        return SensorlessGraspEnv
    raise AttributeError(name)


__all__ = [
    "CERTIFIED_ENTRY_POINT",
    "CERTIFIED_ENV_ID",
    "ENTRY_POINT",
    "ENV_ID",
    "VARIANTS",
    "EnvConfig",
    "SensorlessGraspEnv",
]
