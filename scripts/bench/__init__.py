"""Benchmarks and validation studies, each run one way: ``python -m scripts.bench.NAME [OPTIONS]``
(or ``certgrasp bench NAME [OPTIONS]``).

Every module here defines ``main(argv: list[str] | None = None) -> int`` and writes its tables under
``out/``; the measured numbers they produce live in ``docs/bench_*.md`` and the docs named in each
module's docstring.
"""

#: The benchmark modules of this package, by the NAME of ``python -m scripts.bench.NAME``.
BENCHMARKS = {
    "env": "environment steps/s against raw pymunk stepping of the same scene",
    "physics": "finger penetration, pass-throughs and crushes under random and adversarial actions",
    "cage": "caging MIP on random polygons and the library (thesis Fig. 2-13)",
    "certify": "time to a verified certificate per shape and finger count",
    "crosscheck": "sampled motions of every shipped certificate against the verifier's reachable sets",
    "crush": "cost and statistics of the verifier's crush proof on the shipped certificates",
    "oracle": "reward oracle cost and agreement with the verifier",
    "orient": "every-orientation closings: a pushing screen at every orientation, then the verifier",
    "validate": "simulated episodes per shipped certificate inside and outside its set (Fig. 3-8/3-9)",
    "fidelity": "physics settings on certified episodes that -v0 stops with the crush guard; their cost",
    "executor": "library-build speed-up of 2 workers over 1, per-task overhead of Ray vs the process pool",
    "sets": "largest certified initial sets found by the search, per shape and finger count",
    "cagefirst": "start cages holding a requested box, connected to the shipped plans (cage first)",
    "climb": "the volume climb: a plan's start walked outward one verifier-judged finger move at a time",
    "turning": "box scales beyond which every start holding the box lets the object turn freely",
    "verify": "time of the independent verifier on the shipped certificates, by phase",
    "warmstart": "time to a verified certificate with and without warm starts from the corpus, held out",
}
