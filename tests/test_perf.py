"""Smoke test of ``bench perf bcnd`` on a small synthetic dataset (numbers are not checked)."""

from __future__ import annotations

import math
import time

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


def test_ab_reads_the_closing_lines_of_every_perf_command():
    from bench.perf.ab import parse_figures

    assert parse_figures("fit: 131.2 s") == {"fit": 131.2}
    assert parse_figures("build ratio to raw: 0.781") == {"build ratio to raw": 0.781}
    assert parse_figures("eval ratio to raw: expert 0.893, ensemble 0.788") == {
        "eval ratio to raw expert": 0.893, "eval ratio to raw ensemble": 0.788}
    assert parse_figures("per-fit cost vs one fit: x2 0.970, x4 0.979, x8 1.027") == {
        "per-fit cost vs one fit x2": 0.97, "per-fit cost vs one fit x4": 0.979,
        "per-fit cost vs one fit x8": 1.027}
    assert parse_figures("no figures here") == {}
    assert parse_figures("Hopper-v4: raw env 13,029 steps/s (random actions) | build 0.8") == {}


def test_ab_refuses_a_bad_base_and_a_non_perf_command():
    from bench.core.errors import InputError
    from bench.perf.ab import compare

    with pytest.raises(InputError, match="is not a commit"):
        compare("no-such-revision-xyz", ["perf", "data"], 1)
    with pytest.raises(InputError, match="give a `bench perf"):
        compare("HEAD", ["run", "--suite", "smoke"], 1)


def test_perf_batching_quick_reports_every_batch_size(capsys):
    from bench.perf import batching

    r = batching.run(quick=True, sizes=(1, 2), n_pairs=500)
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("per-fit cost vs one fit: x2 ")
    assert r["sizes"][1]["ratio"] == 1.0 and r["sizes"][2]["per_fit_s"] > 0


def _busy(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        sum(range(100))


def _profiled_outer() -> None:
    _busy(0.15)
    _profiled_inner()


def _profiled_inner() -> None:
    _busy(0.15)


def test_stack_sampler_charges_each_sample_to_the_deepest_phase():
    from bench.perf.profile import OTHER, Phase, StackSampler

    phases = (Phase("outer", "tests/test_perf.py", "_profiled_outer"),
              Phase("inner", "tests/test_perf.py", "_profiled_inner"))
    with StackSampler(phases, interval=0.002) as sampler:
        _profiled_outer()
        _busy(0.05)  # in neither phase
    counts = sampler.counts
    assert counts["outer"] > 0 and counts["inner"] > 0 and counts[OTHER] > 0
    assert counts["outer"] + counts["inner"] > 2 * counts[OTHER]
    assert sum(counts.values()) == sampler.samples
    assert any("_busy" in where for where in sampler.other)
    # a fixed phase (a fit before the interaction) owns what it calls
    fixed = (Phase("outer", "tests/test_perf.py", "_profiled_outer", per_step=False),
             phases[1])
    with StackSampler(fixed, interval=0.002) as sampler:
        _profiled_outer()
    assert sampler.counts["outer"] > 0 and sampler.counts["inner"] == 0


def test_perf_profile_reads_a_suite_row_and_refuses_what_it_cannot_profile(tmp_path, capsys):
    from bench.core.errors import InputError
    from bench.perf import profile

    suite = tmp_path / "tiny.toml"
    suite.write_text('name = "tiny-profile"\ndescription = "x"\ntasks = ["CartPole-v1"]\n'
                     'eps = [0.2]\nn_pairs = [300]\nseeds = 1\n'
                     '[[variants]]\nmethod = "gail"\nlabel = "GAIL"\n'
                     '[[variants]]\nmethod = "bc-single"\nlabel = "BC-Single"\n')
    out = profile.run(suite=str(suite), label="GAIL", task="CartPole-v1", env_steps=2048)
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1].startswith("fit at budget: ") and lines[-1].endswith(" s")
    from bench.perf.ab import parse_figures

    assert parse_figures(lines[-1])["fit at budget"] == pytest.approx(out["at_budget_s"], abs=0.1)
    assert out["env_steps"] == 2048 and out["samples"] > 0
    assert sum(r["share"] for r in out["phases"]) == pytest.approx(1.0)
    assert {r["phase"] for r in out["phases"]} & {"environment steps (MuJoCo, wrappers)",
                                                  "policy update (PPO)"}
    assert profile.profile_cell(str(suite), "GAIL", "CartPole-v1", 2048,
                                sets=("gail.disc_epochs=2",))["cell"] != out["cell"]
    with pytest.raises(InputError, match="BC-Single does not interact"):
        profile.profile_cell(str(suite), "BC-Single", "CartPole-v1", 2048)
    with pytest.raises(InputError, match="no single row 'DRIL'.*GAIL"):
        profile.profile_cell(str(suite), "DRIL", "CartPole-v1", 2048)
    with pytest.raises(InputError, match="--env-steps must lie in"):
        profile.profile_cell(str(suite), "GAIL", "CartPole-v1", 10**9)
