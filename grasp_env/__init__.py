"""Gymnasium environments for certified sensorless grasping; importing this registers them.

Ids (namespace ``grasp_env``, string entry points), each as ``-v0`` and ``-v1``:

* ``grasp_env/SensorlessGrasp-v1``: the default T with 4 fingers (as its shipped certificate) and a
  ±1 cm, ±0.1 rad pose box.
* ``grasp_env/SensorlessGraspEasy-v1``: a debugging variant — the 6 cm square, 4 fingers, a
  ±5 mm, ±0.05 rad pose box and 100-step episodes.
* ``grasp_env/SensorlessGraspCertified-v1``: a library shape on its shipped certified plan
  (keywords ``shape``, default the T, and ``plan``: ``"largest"``, the default, the largest
  certified set shipped, or ``"mip"``, the MIP plan). Initial poses are drawn from the certified
  initial set and the fingers start at the plan's first waypoints, so the certified expert
  succeeds by construction. Built by :class:`agents.certified_env.CertifiedGraspEnv` (the plan
  library owns the shipped certificates); registered here by its entry-point string only.

**Versions.** ``-v1`` and ``-v0`` ids have the same tasks and differ only in the physics options of
:data:`grasp_env.config.PHYSICS_V1` / :data:`~grasp_env.config.PHYSICS_V0` (``substep_growth``:
``-v1`` limits the growth of consecutive pymunk step lengths, which removes crush-guard stops of
certified plans caused by Chipmunk's warm start; ``docs/environment.md``, "Versions"). The ``-v0``
ids keep the old physics for the results recorded on them (training hyperparameters, learning
results, Minari datasets); :class:`grasp_env.config.EnvConfig`'s own defaults are the ``-v0`` physics.

The first two tasks use no certificate (their pose boxes are not certified sets); pass
``certificate=`` to use one.

``gym.make("grasp_env:grasp_env/SensorlessGrasp-v1")`` imports the package first (useful in
subprocesses). Every keyword of :class:`grasp_env.config.EnvConfig` can be overridden in ``gym.make``.

Each id registers ``max_episode_steps`` equal to its ``episode_steps``, the step at which the
environment truncates itself, so the ``TimeLimit`` of ``gym.make`` and the environment agree (and
Minari stores the limit). To change the episode length pass both:
``gym.make(ID, episode_steps=K, max_episode_steps=K)``.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from grasp_env.config import PHYSICS_V0, PHYSICS_V1, EnvConfig, PhysicsVersion

ENTRY_POINT = "grasp_env.env:SensorlessGraspEnv"
#: The environment id training, demonstrations and the hyperparameter files use (``-v0``: their
#: recorded results were measured on it).
ENV_ID = "grasp_env/SensorlessGrasp-v0"
#: The current physics version of every id and the newcomer's default id (demo, ``certgrasp
#: simulate``, ``certgrasp evaluate``, ``agents.expert_env``).
LATEST_VERSION = "v1"
#: Version suffix -> the physics options its ids pass to :class:`EnvConfig`.
PHYSICS_VERSIONS: dict[str, PhysicsVersion] = {"v0": PHYSICS_V0, "v1": PHYSICS_V1}

#: ``-v0`` id -> keyword arguments of the task variants (all JSON-serialisable; the ``-v1`` ids add
#: the physics of :data:`PHYSICS_VERSIONS`).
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


def physics_of(version: str) -> PhysicsVersion:
    """The physics options of environment version ``version`` (``"v0"``, ``"v1"``); ``ValueError``
    naming the known versions otherwise."""
    if version not in PHYSICS_VERSIONS:
        raise ValueError(f"unknown environment version {version!r}; known: {sorted(PHYSICS_VERSIONS)}")
    return PHYSICS_VERSIONS[version]


def version_of(config: EnvConfig) -> str | None:
    """The environment version whose physics options ``config`` has (None: those of no version)."""
    for version, physics in PHYSICS_VERSIONS.items():
        if all(getattr(config, k) == v for k, v in physics.overrides().items()):
            return version
    return None


def versioned(env_id: str, version: str = LATEST_VERSION) -> str:
    """``env_id`` (any registered version) with the version suffix ``version`` (``"v0"``, ``"v1"``)."""
    physics_of(version)
    base, sep, old = env_id.rpartition("-")
    if not sep or old not in PHYSICS_VERSIONS:
        raise ValueError(f"{env_id!r} does not end in a known version suffix {sorted(PHYSICS_VERSIONS)}")
    return f"{base}-{version}"


#: The newcomer's default ids: :data:`ENV_ID` and :data:`CERTIFIED_ENV_ID` at :data:`LATEST_VERSION`.
LATEST_ENV_ID = versioned(ENV_ID)
LATEST_CERTIFIED_ENV_ID = versioned(CERTIFIED_ENV_ID)
_TASKS: dict[str, tuple[str, dict]] = {
    **{i: (ENTRY_POINT, kw) for i, kw in VARIANTS.items()},
    CERTIFIED_ENV_ID: (CERTIFIED_ENTRY_POINT, {"shape": "T", "plan": "largest"}),
}
#: id -> (entry point, keyword arguments) of every registered id (the ``-v0`` ids' keywords are
#: those of their task alone, as before ``-v1`` existed, so recorded specs replay unchanged).
_REGISTERED: dict[str, tuple[str, dict]] = {
    versioned(i, version): (entry, kw if version == "v0" else {**kw, **physics.overrides()})
    for version, physics in PHYSICS_VERSIONS.items()
    for i, (entry, kw) in _TASKS.items()
}

#: Every registered id, ``-v0`` ids first.
REGISTERED_IDS: tuple[str, ...] = tuple(_REGISTERED)
#: The task variants without a certificate plan (:data:`VARIANTS`) at every version.
VARIANT_IDS: tuple[str, ...] = tuple(i for i in REGISTERED_IDS if _REGISTERED[i][0] == ENTRY_POINT)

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
    "LATEST_CERTIFIED_ENV_ID",
    "LATEST_ENV_ID",
    "LATEST_VERSION",
    "PHYSICS_VERSIONS",
    "REGISTERED_IDS",
    "VARIANTS",
    "VARIANT_IDS",
    "EnvConfig",
    "SensorlessGraspEnv",
    "physics_of",
    "version_of",
    "versioned",
]
