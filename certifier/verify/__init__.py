"""Independent verifier of cages and certified-grasp plans (shares only geometry with the MIPs).

Three-valued: CERTIFIED is a proof (every approximation is conservative), REFUTED carries a real
witness (an escape path re-checked with the exact geometry), UNKNOWN reports the resolution reached
(or the :class:`VerificationLimit` of the call, when one was reached).
"""

from certifier.verify.cage import find_escape, is_caged_fast, verify_cage
from certifier.verify.crosscheck import (
    CrosscheckConfig,
    CrosscheckResult,
    crosscheck_plan,
    crosscheck_records,
)
from certifier.verify.exact import check_path, finger_clearances
from certifier.verify.limits import VerificationLimit
from certifier.verify.plan import ReachRecord, verify_plan
from certifier.verify.types import (
    CageResult,
    PlanResult,
    PropertyResult,
    StepSummary,
    Verdict,
    VerifierConfig,
)

__all__ = [
    "CageResult",
    "CrosscheckConfig",
    "CrosscheckResult",
    "PlanResult",
    "PropertyResult",
    "ReachRecord",
    "StepSummary",
    "Verdict",
    "VerificationLimit",
    "VerifierConfig",
    "check_path",
    "crosscheck_plan",
    "crosscheck_records",
    "find_escape",
    "finger_clearances",
    "is_caged_fast",
    "verify_cage",
    "verify_plan",
]
