"""Forged certificates: a re-verified certificate whose stored initial set or final error bound claims
more than the verifier proves is rejected, even when its SHA-256 was recomputed (issue 14, item 2)."""

from __future__ import annotations

from dataclasses import replace

import pytest
import shapely.affinity
from helpers_certificates import square_certificate

from certifier.certificate import Certificate
from certifier.errors import FormatError
from certifier.pose_set import PoseSlice, SlicedPoseSet
from scripts.cli import main


def _inflated_set(cert: Certificate, factor: float) -> SlicedPoseSet:
    """The stored initial set with every translation polygon scaled by ``factor`` about its centroid."""
    init = cert.initial_set
    slices = tuple(PoseSlice(s.theta_lo, s.theta_hi, shapely.affinity.scale(s.polygon, factor, factor,
                                                                           origin="centroid"))
                   for s in init.slices)
    return SlicedPoseSet(slices, init.inscribed_box.scaled(factor) if init.inscribed_box else None)


def _every_other_slice(cert: Certificate) -> SlicedPoseSet:
    """A strict subset of the stored initial set: every second slice."""
    return SlicedPoseSet(cert.initial_set.slices[::2], cert.initial_set.inscribed_box)


@pytest.fixture(scope="module")
def forged(tmp_path_factory):
    """Certificate files, by name: genuine, inflated 10x, 1 nm bound, and a strictly smaller claim.

    ``to_json`` recomputes the hash, exactly what a forger does, so every file passes the hash check.
    """
    d = tmp_path_factory.mktemp("forged")
    cert = square_certificate()
    variants = {
        "genuine": cert,
        "inflated": replace(cert, initial_set=_inflated_set(cert, 10.0)),
        "tiny_bound": replace(cert, final_error_bound=(1e-9, 1e-9)),
        "modest": replace(cert, initial_set=_every_other_slice(cert)),
    }
    paths = {}
    for name, c in variants.items():
        paths[name] = d / f"{name}.json"
        c.to_json(paths[name])
        assert Certificate.from_json(paths[name]).is_certified  # the hash and verdicts look fine
    return paths


def test_genuine_certificate_matches_its_reverification():
    cert = square_certificate()
    result = cert.reverify()
    assert result.is_certified and cert.mismatch(result) is None


@pytest.mark.parametrize("name, fragment", [
    ("inflated", "stored initial set is not what the verifier certifies"),
    ("tiny_bound", "stored final error bound is not what the verifier"),
])
def test_reverify_rejects_a_forged_claim(forged, name, fragment):
    cert = Certificate.from_json(forged[name])
    with pytest.raises(FormatError, match=fragment):
        cert.reverify()


@pytest.mark.parametrize("name", ["inflated", "tiny_bound"])
def test_cli_verify_rejects_a_forged_claim(forged, name, capsys):
    rc = main(["verify", str(forged[name]), "--wedge-poses", "0"])
    out, err = capsys.readouterr()
    assert rc == 2
    assert "CERTIFIED (re-verified" not in out
    assert "is not what the verifier certifies" in err and "hint:" in err


def test_cli_verify_accepts_genuine_and_smaller_claims(forged, capsys):
    for name in ("genuine", "modest"):
        assert main(["verify", str(forged[name]), "--wedge-poses", "0"]) == 0, name
        assert "CERTIFIED (re-verified" in capsys.readouterr().out


def test_plan_library_loader_rejects_a_forged_claim(forged):
    from agents.plan_library import load_checked

    with pytest.raises(FormatError, match="stored initial set is not what the verifier certifies"):
        load_checked(forged["inflated"], reverify=True)
    assert load_checked(forged["genuine"], reverify=True).is_certified


def test_demo_rejects_forged_and_writes_the_reverified_set(forged, tmp_path, capsys):
    args = ["demo", "--shape", "square", "--fingers", "4", "--episodes", "1", "--animated", "0", "--quiet"]
    rc = main(args + ["--certificate", str(forged["inflated"]), "--out", str(tmp_path / "bad")])
    assert rc == 2 and "stored initial set is not what the verifier certifies" in capsys.readouterr().err
    assert not (tmp_path / "bad" / "certificate.json").exists()
    # a certificate that claims less than is proved runs, and the demo reports and writes the proved set
    assert main(args + ["--certificate", str(forged["modest"]), "--out", str(tmp_path / "ok")]) == 0
    written = Certificate.from_json(tmp_path / "ok" / "certificate.json")
    proved = square_certificate().initial_set
    assert written.initial_set.to_dict() == proved.to_dict()
    assert written.initial_set.to_dict() != Certificate.from_json(forged["modest"]).initial_set.to_dict()


def test_cli_verify_reissue_replaces_the_claims_with_the_reverified_ones(forged, tmp_path, capsys):
    """``--reissue`` writes the plan with the verifier's own set and bound: an inflated claim (or one
    made by another verifier version) comes back as exactly what the verifier proves."""
    out = tmp_path / "reissued.json"
    assert main(["verify", str(forged["inflated"]), "--wedge-poses", "0", "--reissue", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    reissued = Certificate.from_json(out)
    original = Certificate.from_json(forged["genuine"])
    assert (reissued.waypoints == original.waypoints).all()
    assert reissued.mismatch(reissued.reverify(compare=False)) is None
    assert main(["verify", str(out), "--wedge-poses", "0"]) == 0


def test_cli_verify_reissue_needs_the_rerun(forged, tmp_path, capsys):
    rc = main(["verify", str(forged["genuine"]), "--no-rerun", "--reissue", str(tmp_path / "x.json")])
    assert rc == 2 and "--reissue needs the verifier's re-run" in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()
