"""The issue-#15 study (research.cage_column) runs and reports the expert's episode as never flagged."""

from __future__ import annotations

import pytest

from research.cage_column import main, replay, tally


def test_expert_episode_stays_on_the_certificate():
    episodes = replay("rectangle", ["expert"], 1, "out/models")
    assert all(r["by_cert"] and r["caged"] for r in episodes[0]["rows"])
    assert "flagged by the oracle alone {'expert': 0}" in tally("rectangle", episodes)


def test_rejects_no_episodes():
    with pytest.raises(SystemExit):
        main(["rectangle", "--episodes", "0"])
