"""The environment on a shipped certified plan: ``grasp_env/SensorlessGraspCertified-v1`` (and -v0).

``gym.make("grasp_env/SensorlessGraspCertified-v1", shape="T", plan="largest")`` builds a
:class:`grasp_env.env.SensorlessGraspEnv` whose initial poses are drawn from the certified initial
set of a library shape's shipped certificate and whose fingers start at its first waypoints, so the
certified expert (:class:`agents.expert.CertifiedExpert`) succeeds on every episode by construction
and learners are compared on the same uncertainty. ``plan`` picks the certificate
(:data:`agents.plan_library.PLAN_CHOICES`): ``"largest"`` (the default), the largest certified set
the search found (``agents/plans/largest/``), or ``"mip"``, the trajectory MIP's plan
(``agents/plans/``; smaller sets, shorter verification and rollouts). Every other keyword is an
:class:`grasp_env.config.EnvConfig` option; the shape, finger count and finger radius come from the
certificate. The id's keyword arguments stay plain JSON (``shape``, ``plan``), so Minari stores
them and a dataset rebuilds the same environment from the same shipped file.

The class lives here, not in ``grasp_env``, because the plan library (``agents.plan_library``)
owns the shipped certificates; ``grasp_env`` registers the id by its entry-point string only.
"""

from __future__ import annotations

from typing import Any

from grasp_env.env import SensorlessGraspEnv


class CertifiedGraspEnv(SensorlessGraspEnv):
    """:class:`SensorlessGraspEnv` on the shipped certificate ``plan`` of library shape ``shape``."""

    def __init__(self, shape: str = "T", plan: str = "largest", render_mode: str | None = None,
                 **kwargs: Any) -> None:
        """``shape``: a library shape name; ``plan``: ``"largest"`` or ``"mip"``; ``kwargs``: other
        :class:`~grasp_env.config.EnvConfig` options (not ``certificate``: the plan names it)."""
        from agents.plan_library import library_plan, plan_env_kwargs

        if "certificate" in kwargs:
            raise ValueError("SensorlessGraspCertified takes its certificate from plan=; pass a certificate "
                             "to grasp_env/SensorlessGrasp-v1 instead")
        if not isinstance(shape, str):
            raise ValueError(f"shape must be a library shape name (see 'certgrasp shapes'), got {shape!r}")
        cert = library_plan(shape, plan)
        self.plan = plan
        self.plan_certificate = cert
        super().__init__(render_mode=render_mode, certificate=cert, **{**plan_env_kwargs(cert), **kwargs})
