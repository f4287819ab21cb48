"""Random polygons certified on demand with the benchmark's spec; the stored verifier config (slow: MIPs)."""

from __future__ import annotations

import pytest

from certifier.certificate import Certificate
from certifier.geometry import get_shape
from scripts.bench import certify as bench
from scripts.cli import main as cli_main


@pytest.mark.slow
def test_random_polygon_certifies_and_the_written_certificate_reverifies(tmp_path, capsys):
    """random:1 (8 vertices) with the first random spec: CERTIFIED, written, and `certgrasp verify` agrees."""
    inst = bench.Instance(get_shape("random:1:8"), 4, bench.RANDOM_POLYGON_SPECS[:1])
    row = bench.run_instance(inst, n_check=50, seed=0, out=tmp_path)
    assert row["certified"] is True, row["reason"]
    assert row["check_failures"] == 0 and row["observable_check"] == "only goal"
    path = tmp_path / row["certificate"]
    cert = Certificate.from_json(path, require_certified=True)
    assert cert.shape.name == "random-1-8" and cert.n_fingers == 4
    assert cert.notes["plan_spec"]["n_steps"] == bench.RANDOM_POLYGON_SPECS[0].n_steps
    assert cli_main(["verify", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.count("CERTIFIED") >= 3


@pytest.mark.slow
def test_certificate_records_a_non_default_verifier_configuration():
    """The verdicts' verifier configuration is stored (and read back) when it is not the default one."""
    from dataclasses import replace

    from certifier.certify import CertifyOptions, certify, verifier_config_of
    from certifier.mip.grasp import GraspConfig
    from certifier.mip.solve import SolverOptions
    from certifier.verify import VerifierConfig

    opts = CertifyOptions(
        grasp=GraspConfig(n_fingers=4, n_steps=2), solver=SolverOptions(time_limit=60), max_refinements=1
    )
    square = get_shape("square")
    plain = certify(square, opts)
    assert plain.certified, plain.reason
    assert verifier_config_of(plain.certificate) is None
    cfg = VerifierConfig(plan_theta_intervals=1024)
    finer = certify(square, replace(opts, verifier_config=cfg))
    assert finer.certified, finer.reason
    assert verifier_config_of(finer.certificate) == cfg
    back = Certificate.from_json(finer.certificate.to_json())
    assert verifier_config_of(back) == cfg
    assert back.reverify(verifier_config_of(back)).is_certified
