"""Certified sensorless grasping: geometry, MIP planners, the independent verifier, certificates.

The public API, imported on first use (``import certifier`` loads nothing heavy)::

    from certifier import Shape, certify, CertifyOptions, Certificate, verify_plan, VerifierConfig

Everything else is imported from its module (``certifier.geometry``, ``certifier.mip.grasp``,
``certifier.verify``, ...); docs/architecture.md maps the modules.
"""

from certifier._lazy import lazy_package

lazy_package(__name__, {
    "Shape": "certifier.geometry.shape",
    "get_shape": "certifier.geometry.library",
    "GraspConfig": "certifier.mip.grasp",
    "certify": "certifier.certify",
    "CertifyOptions": "certifier.certify",
    "CertifyResult": "certifier.certify",
    "Certificate": "certifier.certificate",
    "verify_plan": "certifier.verify.plan",
    "VerifierConfig": "certifier.verify.types",
    "Verdict": "certifier.verify.types",
})
