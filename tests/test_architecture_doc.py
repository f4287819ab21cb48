"""docs/architecture.md stays true: every module path it names exists, and the three places the
issue asks a reader to find (MIP non-penetration rows, the verifier's reachable-set step, the env's
reward) are defined where the map says."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = (ROOT / "docs" / "architecture.md").read_text()


def test_every_named_module_exists():
    paths = set(re.findall(r"`((?:certifier|grasp_env|agents|scripts|research)/[\w/]*\.py)`", DOC))
    assert len(paths) > 20
    missing = sorted(p for p in paths if "NAME" not in p and not (ROOT / p).is_file())
    assert missing == []


def test_the_three_places_are_where_the_map_says():
    for path, definition in [
        ("certifier/mip/grasp.py", "def _non_penetration("),
        ("certifier/mip/rows.py", "def arc_rows("),
        ("certifier/verify/plan.py", "def _advance("),
        ("certifier/verify/plan.py", "def window("),
        ("certifier/verify/cspace.py", "class SliceSpace"),
        ("grasp_env/rewards.py", "def builtin_reward("),
        ("grasp_env/env.py", "def _reward("),
    ]:
        assert definition in (ROOT / path).read_text(), (path, definition)
        assert path in DOC
