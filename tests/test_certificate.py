"""Certificate data type: round trip, tamper detection, version and format errors, the certified gate."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from shapely.geometry import box

from certifier.certificate import CERTIFICATE_VERSION, Certificate, unverified_verdicts
from certifier.errors import FormatError
from certifier.geometry import get_shape
from certifier.pose_set import PoseBox, PoseSlice, SlicedPoseSet


def _verdicts(value: str) -> dict:
    return {
        p: {"verdict": value, "reason": f"test {value}", "witness": None, "details": {"eps_mm": 0.4}}
        for p in ("invariance", "convergence", "observability")
    }


def _cert(verdicts: dict | None = None, with_set: bool = True) -> Certificate:
    init = SlicedPoseSet(
        (
            PoseSlice(-0.1, 0.0, box(-1e-3, -1e-3, 1e-3, 1e-3)),
            PoseSlice(0.0, 0.1, box(-2e-3, -1e-3, 1e-3, 2e-3)),
        ),
        PoseBox((1e-3, 1e-3, 0.1)),
    )
    wp = np.array(
        [
            [[0.04, 0.0], [0.0, 0.04], [-0.04, 0.0], [0.0, -0.04]],
            [[0.035, 0.01], [-0.01, 0.035], [-0.035, -0.01], [0.01, -0.035]],
        ]
    )
    return Certificate(
        shape=get_shape("square"),
        n_fingers=4,
        finger_radius=0.005,
        waypoints=wp,
        theta_schedule=(0.3,),
        goal_pose=(0.0, 0.0, 0.0),
        goal_contacts=((2, (0.035, 0.01)), (4, (-0.01, 0.035)), None, (0, (0.01, -0.035))),
        limit_rule="isolating",
        initial_set=init if with_set else None,
        verdicts=verdicts or _verdicts("CERTIFIED"),
        solver_stats={"status": "optimal", "gap": 0.0},
        final_error_bound=(4e-4, 0.012),
    )


def test_round_trip_preserves_everything(tmp_path):
    c = _cert()
    path = tmp_path / "c.json"
    c.to_json(path)
    d = Certificate.from_json(path)
    assert d.is_certified and d.digest() == c.digest()
    assert np.array_equal(d.waypoints, c.waypoints) and d.goal_contacts == c.goal_contacts
    assert (
        d.initial_set.theta_range == (-0.1, 0.1)
        and d.initial_set.inscribed_box == c.initial_set.inscribed_box
    )
    assert d.final_error_bound == c.final_error_bound and d.limit_rule == "isolating"
    assert Certificate.from_json(c.to_json()).digest() == c.digest()  # text works as well as a path


def test_tampered_waypoint_or_verdict_is_detected():
    doc = json.loads(_cert().to_json())
    doc["payload"]["waypoints"][1][0][0] += 1e-6
    with pytest.raises(FormatError, match="hash mismatch"):
        Certificate.from_json(json.dumps(doc))
    doc = json.loads(_cert(_verdicts("REFUTED")).to_json())
    for p in doc["payload"]["verdicts"].values():
        p["verdict"] = "CERTIFIED"
    with pytest.raises(FormatError, match="hash mismatch"):
        Certificate.from_json(json.dumps(doc))


def test_uncertified_certificate_cannot_be_loaded_as_certified():
    for v in ("UNKNOWN", "REFUTED"):
        text = _cert(_verdicts(v)).to_json()
        with pytest.raises(FormatError, match="not certified"):
            Certificate.from_json(text)
        c = Certificate.from_json(text, require_certified=False)
        assert not c.is_certified and set(c.failed_properties()) == {
            "invariance",
            "convergence",
            "observability",
        }
    # one property short is enough to refuse
    mixed = _verdicts("CERTIFIED")
    mixed["observability"] = {"verdict": "UNKNOWN", "reason": "budget"}
    with pytest.raises(FormatError, match="observability UNKNOWN"):
        Certificate.from_json(_cert(mixed).to_json())
    # CERTIFIED verdicts without a verifier-computed initial set are not a certificate either
    assert not _cert(with_set=False).is_certified
    with pytest.raises(FormatError):
        Certificate.from_json(_cert(with_set=False).to_json())


def test_unverified_verdicts_are_unknown():
    c = _cert(unverified_verdicts("verifier not run"))
    assert not c.is_certified
    assert all(v["verdict"] == "UNKNOWN" for v in c.verdicts.values())


def test_version_format_and_malformed_inputs(tmp_path):
    doc = json.loads(_cert().to_json())
    doc["version"] = CERTIFICATE_VERSION + 1
    with pytest.raises(FormatError, match="version"):
        Certificate.from_json(json.dumps(doc))
    with pytest.raises(FormatError, match="not a certgrasp certificate"):
        Certificate.from_json(json.dumps({"format": "other"}))
    with pytest.raises(FormatError, match="malformed JSON"):
        Certificate.from_json("{not json")
    with pytest.raises(FormatError, match="not found"):
        Certificate.from_json(tmp_path / "missing.json")
    # a consistent hash over a broken payload still fails with a field error
    doc = json.loads(_cert().to_json())
    del doc["payload"]["waypoints"]
    from certifier.certificate import _hash

    doc["sha256"] = _hash(doc["payload"])
    with pytest.raises(FormatError, match="malformed certificate field"):
        Certificate.from_json(json.dumps(doc))


def test_constructor_validates_fields():
    c = _cert()
    with pytest.raises(ValueError, match="shape"):
        replace(c, waypoints=np.zeros((2, 4)))
    with pytest.raises(ValueError, match="n_fingers"):
        replace(c, n_fingers=3)
    with pytest.raises(ValueError, match="limit_rule"):
        replace(c, limit_rule="magic")
    with pytest.raises(ValueError, match="verdicts"):
        replace(c, verdicts={"invariance": {"verdict": "CERTIFIED"}})
    assert not c.waypoints.flags.writeable


def test_reverify_uses_the_stored_verifier_configuration(monkeypatch):
    """A certificate proved at a finer resolution is re-checked at it; a malformed note is a FormatError."""
    from dataclasses import asdict, replace

    import certifier.verify as verify_pkg
    from certifier.certificate import VERIFIER_CONFIG_NOTE
    from certifier.errors import FormatError
    from certifier.verify import VerifierConfig

    cert = _cert()
    finer = replace(VerifierConfig(), plan_theta_intervals=2 * VerifierConfig().plan_theta_intervals)
    noted = replace(cert, notes={**cert.notes, VERIFIER_CONFIG_NOTE: asdict(finer)})
    seen = []
    monkeypatch.setattr(verify_pkg, "verify_plan", lambda *a, **k: seen.append(k.get("config")))
    noted.reverify(compare=False)  # the stub returns no result to compare
    cert.reverify(compare=False)
    assert seen == [finer, None]
    bad = replace(cert, notes={**cert.notes, VERIFIER_CONFIG_NOTE: {"no_such_option": 1}})
    with pytest.raises(FormatError, match="verifier configuration"):
        bad.reverify()
