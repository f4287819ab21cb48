"""scripts.learning report: Wilson-interval tables and the learning-curve figure from training logs."""

from __future__ import annotations

import json

import numpy as np

from scripts import learning


def _fake_logs(out):
    for seed, wins in ((0, 100), (1, 90), (2, 95)):
        d = out / "models" / "residual" / f"seed{seed}" / "square" / "ppo-dense-residual"
        d.mkdir(parents=True)
        succ = np.array([[1.0] * 20, [1.0] * 19 + [0.0]])
        np.savez(d / "evaluations.npz", timesteps=np.array([4000, 8000]), successes=succ,
                 results=np.zeros((2, 20)), ep_lengths=np.full((2, 20), 20))
        row = {"variant": "residual", "seed": seed, "agent": "ppo-dense-residual", "env_steps": 8192,
               "train_seconds": 10.0, "total_seconds": 12.0, "final_success": wins / 100, "episodes": 100}
        with open(out / "runs.jsonl", "a") as fh:
            fh.write(json.dumps(row) + "\n")
    (out / "expert.jsonl").write_text(json.dumps({"variant": "residual", "successes": 100, "episodes": 100}))


def test_report_pools_seeds_with_wilson_intervals_and_draws_the_curves(tmp_path):
    _fake_logs(tmp_path)
    t, s = learning.curves(tmp_path, "residual")
    assert list(t) == [4000, 8000] and s.shape == (3, 2) and s[0, 1] == 0.95
    fig = tmp_path / "curves.png"
    text = learning.report(tmp_path, tmp_path / "learning.md", fig)
    assert "| residual | 3 | 285/300 = 95% [92, 97] | 95% | 100/100 [96, 100] |" in text
    assert "| residual | 1 | ppo-dense-residual | 8192 | 10 | 90/100 [83, 94] | 100/100 [96, 100] |" in text
    assert fig.is_file() and fig.stat().st_size > 1000
