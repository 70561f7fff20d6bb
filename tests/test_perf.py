"""Smoke test of ``bench perf bcnd`` on a small synthetic dataset (numbers are not checked)."""

from __future__ import annotations

import math

from bench.perf import bcnd as perf_bcnd


def test_perf_bcnd_quick_runs_and_reports(capsys):
    r = perf_bcnd.run(quick=True, n_pairs=1000)
    out = capsys.readouterr().out
    for row in ("imitation bc.BC", "ratio total / imitation", "ratio script / eager"):
        assert row in out
    assert r["n_pairs"] == 1000 and r["rounds"] == 3
    for key in ("ratio_total_vs_imitation", "ratio_script_vs_eager"):
        q = r[key]
        assert 0 < q["min"] <= q["median"] <= q["max"] < math.inf
    assert r["paper_fit"]["extrapolated"] and r["paper_fit"]["wall_s"] > 0
