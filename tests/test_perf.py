"""Smoke test of ``bench perf bcnd`` on a small synthetic dataset (numbers are not checked)."""

from __future__ import annotations

import math

import pytest

from bench.perf import bcnd as perf_bcnd


def test_perf_bcnd_quick_runs_and_reports(capsys):
    r = perf_bcnd.run(quick=True, n_pairs=1000)
    out = capsys.readouterr().out
    for row in ("imitation bc.BC", "ratio total / imitation", "ratio script / eager"):
        assert row in out
    last = out.strip().splitlines()[-1]
    assert last.startswith("fit: ") and last.endswith(" s") and float(last.split()[1]) > 0
    assert r["n_pairs"] == 1000 and r["rounds"] == 3
    for key in ("ratio_total_vs_imitation", "ratio_script_vs_eager"):
        q = r[key]
        assert 0 < q["min"] <= q["median"] <= q["max"] < math.inf
    assert r["paper_fit"]["extrapolated"] and r["paper_fit"]["wall_s"] > 0


def test_perf_data_and_eval_end_with_their_ratios(capsys):
    from bench.perf import rates

    rates.run(task="CartPole-v1", pairs=300, n_envs=4)
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("build ratio to raw: ") and float(last.rsplit(" ", 1)[1]) > 0
    rates.run_eval(task="CartPole-v1", episodes=2, n_envs=2)
    last = capsys.readouterr().out.strip().splitlines()[-1]
    words = last.replace(",", "").split()
    assert last.startswith("eval ratio to raw: expert ") and float(words[5]) > 0
    assert words[6] == "ensemble" and float(words[7]) > 0


def test_perf_interaction_runs_and_ends_with_its_two_lines(capsys):
    from bench.perf import interaction

    r = interaction.run(task="Hopper-v4", quick=True, n_envs=2, rollout=256, pairs=400)
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-2].startswith("speedup: ") and lines[-1].startswith("ratio to raw: ")
    assert float(lines[-2].split()[1]) == pytest.approx(r["speedup"], abs=0.005)
    assert r["env_steps"] == 1024 and r["one_env_steps_per_s"] > 0 and r["split_steps_per_s"] > 0
