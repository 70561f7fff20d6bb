"""Harness: registry, suites, information access, runner, resume, executors, bad input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from bench.core.errors import InputError
from bench.core.registry import DuplicateNameError, Registry, UnknownNameError
from bench.harness import runner
from bench.harness.access import confidence_labels, episode_ranking, method_input
from bench.harness.methods import (
    METHODS,
    FitResult,
    Info,
    InformationNotGranted,
    Method,
    MethodConfig,
    load_methods,
    register_method,
)
from bench.harness.records import read_records
from bench.harness.suites import PROFILES, SUITES, Suite, Variant

REPO = Path(__file__).resolve().parent.parent


def _args(**kw) -> runner.RunOptions:
    base = dict(suite="smoke", profile=None, executor="local", jobs=1, ray_address=None,
                filter=None, results=None, dry_run=False)
    base.update(kw)
    return runner.RunOptions(**base)


def _cli(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "bench.cli", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=REPO, env=os.environ.copy())


def test_registry_refuses_duplicates_and_names_known():
    reg: Registry[int] = Registry("widget")
    reg.register("a", 1)
    with pytest.raises(DuplicateNameError):
        reg.register("a", 2)
    with pytest.raises(UnknownNameError, match="known: a"):
        reg.spec("b")
    reg.register("lazy", "bench.harness.suites:PROFILES")
    assert reg.spec("lazy") is PROFILES


@pytest.mark.parametrize("suite", sorted(SUITES))
@pytest.mark.parametrize("profile", ["paper", "quick", "smoke"])
def test_every_suite_resolves(suite, profile):
    s = SUITES.spec(suite)
    cells = s.cells(PROFILES.spec(profile))
    seeds = s.seeds if (s.seeds and profile == "paper") else PROFILES.spec(profile).seeds
    cap = PROFILES.spec(profile).max_pairs
    sizes = {min(n, cap) if cap else n for n in s.n_pairs}
    expected = len(s.variants) * len(s.tasks) * len(s.noises) * len(s.eps) * len(sizes) * seeds
    assert len(cells) == expected
    assert len({c.cell_id for c in cells}) == len(cells)  # ids are unique


def test_paper_suite_shapes():
    fig2 = SUITES.spec("fig2").cells(PROFILES.spec("paper"))
    assert {c.noise for c in fig2} == {"uniform", "gaussian", "zero"}
    assert sorted({c.eps for c in fig2}) == [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
    assert {c.n_pairs for c in fig2} == {50_000} and {c.seed for c in fig2} == set(range(5))
    t1 = SUITES.spec("table1").cells(PROFILES.spec("paper"))
    assert {c.label for c in t1} == {"IC-GAIL", "2IWIL", "T-REX", "GAIL", "GAIL(imitation)",
                                     "DRIL", "BCND"}
    assert all(c.eps is None for c in t1)
    t2 = SUITES.spec("table2").cells(PROFILES.spec("paper"))
    assert {c.seed for c in t2} == {0, 1, 2}


def test_list_methods_prints_descriptions():
    out = _cli("list", "methods")
    assert out.returncode == 0
    for name in ("bc-single", "bc-ensemble", "bcnd"):
        assert name in out.stdout
    assert "needs pairs" in out.stdout


class SpyConfig(MethodConfig):
    pass


SEEN: dict = {}


def _spy_class(name: str, needs: frozenset[str]):
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Cfg(MethodConfig):
        scale: float = 0.0

    class Spy(Method):
        description = "records what it was given"
        Config: ClassVar[type] = Cfg

        def fit(self, data):
            seen = {}
            for attr in ("observations", "rewards", "noise_flags", "confidence", "ranking"):
                try:
                    getattr(data, attr)
                    seen[attr] = True
                except InformationNotGranted:
                    seen[attr] = False
            SEEN[name] = seen
            n_act = data.action_space.n

            class Constant:
                def act(self, obs, deterministic=True, rng=None):
                    return np.zeros(len(obs), dtype=np.int64) % n_act

            return FitResult(Constant(), grad_steps=0)

    Spy.name = name
    Spy.needs = needs
    return Spy


@pytest.fixture(scope="module")
def spy_suite():
    load_methods()
    pairs = register_method(_spy_class("spy-pairs", frozenset({Info.PAIRS})))
    rewards = register_method(_spy_class("spy-rewards",
                                         frozenset({Info.PAIRS, Info.REWARDS, Info.CONFIDENCE})))
    suite = Suite("test-spy", "spies", (Variant("spy-pairs", "SpyPairs"),
                                        Variant("spy-rewards", "SpyRewards")),
                  ("CartPole-v1",), eps=(0.2,), n_pairs=(300,), default_profile="smoke")
    SUITES.register(suite.name, suite)
    yield suite
    SUITES.unregister(suite.name)
    METHODS.unregister(pairs.name)
    METHODS.unregister(rewards.name)


def test_methods_get_only_what_they_declare(spy_suite, tmp_path):
    runner.main(_args(suite="test-spy", results=str(tmp_path)))
    assert SEEN["spy-pairs"] == {"observations": True, "rewards": False, "noise_flags": False,
                                 "confidence": False, "ranking": False}
    assert SEEN["spy-rewards"] == {"observations": True, "rewards": True, "noise_flags": False,
                                   "confidence": True, "ranking": False}
    recs = {r.method: r for r in read_records(tmp_path)}
    assert recs["spy-pairs"].given == ["pairs"]
    assert recs["spy-rewards"].given == ["confidence", "pairs", "rewards"]
    rec = recs["spy-pairs"]
    assert rec.status == "ok" and len(rec.returns) == PROFILES.spec("smoke").eval_episodes
    assert rec.dataset["checksum"] and rec.config == {"scale": 0.0}
    assert rec.versions["gymnasium"] == "0.29.1"


def test_annotations_from_dataset(cartpole_ds):
    from bench.data.datasets import TABLE1_EPS, DatasetSpec, build

    pooled = build(DatasetSpec("CartPole-v1", "uniform", n_pairs=40, seed=3,
                               eps_levels=TABLE1_EPS))
    conf, labelled = confidence_labels(pooled, 0.5, np.random.default_rng(0))
    assert 0.35 < labelled.mean() < 0.65
    np.testing.assert_array_equal(conf[labelled], (pooled.eps[labelled] == 0).astype(float))
    assert np.isnan(conf[~labelled]).all()
    ranks = episode_ranking(pooled)
    eps_ep = pooled.eps[pooled.episode_starts]
    for i in range(len(ranks)):
        for j in range(len(ranks)):
            if eps_ep[i] < eps_ep[j]:
                assert ranks[i] < ranks[j]
    inp = method_input(cartpole_ds, frozenset({Info.PAIRS}), seed=0)
    with pytest.raises(InformationNotGranted, match="rewards"):
        _ = inp.rewards
    with pytest.raises(InformationNotGranted):
        inp.make_env()


def test_method_input_grants_by_info_and_checks_what_it_holds():
    import gymnasium as gym

    from bench.harness.methods import ConfidenceLabels, MethodInput, Pairs

    obs, acts = np.zeros((4, 2), np.float32), np.zeros(4, np.int64)
    ends = np.array([False, True, False, True])
    pairs = Pairs(obs, acts, np.array([0, 2]), obs, ends, ~ends)
    space = gym.spaces.Discrete(2)
    conf = ConfidenceLabels(np.array([1.0, np.nan, 0.0, np.nan]), np.array([1, 0, 1, 0], bool))
    data = MethodInput(space, space, seed=3,
                       granted={Info.PAIRS: pairs, Info.CONFIDENCE: conf})
    assert data.given == {Info.PAIRS, Info.CONFIDENCE}
    assert data.observations is obs and data.actions is acts and data.truncations[0]
    assert data.labelled.sum() == 2 and data.seed == 3 and data.env_step_budget == 0
    for attr, info in [("rewards", "REWARDS"), ("ranking", "RANKING"),
                       ("noise_flags", "NOISE_FLAGS"), ("noise_level", "NOISE_LEVEL")]:
        with pytest.raises(InformationNotGranted,
                           match=f"so {attr} is withheld; add Info.{info} to its `needs`"):
            getattr(data, attr)
    with pytest.raises(TypeError):
        data.granted[Info.REWARDS] = np.zeros(4)  # read-only
    with pytest.raises(TypeError, match="pairs must be granted as Pairs"):
        MethodInput(space, space, seed=0, granted={Info.PAIRS: obs})
    with pytest.raises(ValueError, match="unknown information"):
        MethodInput(space, space, seed=0, granted={"gossip": obs})
    with pytest.raises(ValueError, match="differ in length"):
        Pairs(obs, acts[:3], np.array([0]), obs, ends, ends)


def test_smoke_suite_end_to_end_and_resume(tmp_path):
    t0 = time.time()
    from bench.cli import write_suite_report

    write_suite_report(runner.main(_args(results=str(tmp_path))).results)
    recs = read_records(tmp_path)
    assert len(recs) == 3 and all(r.status == "ok" for r in recs)
    assert {r.label for r in recs} == {"BC-Single", "BC-Ensemble", "BCND"}
    bcnd = next(r for r in recs if r.method == "bcnd")
    assert bcnd.compute["grad_steps"] > 0 and bcnd.config["n_iterations"] == 5
    assert bcnd.config["epochs"] == PROFILES.spec("smoke").epochs
    stats = bcnd.fit_info["iterations"]  # the per-iteration hook reaches the record
    assert [s["iteration"] for s in stats] == [1, 2, 3, 4, 5]
    assert all(0 < s["ess"] <= 1 for s in stats)
    assert (tmp_path / "report").exists()
    from bench.harness.jobs import rebuild_cell, rebuild_method

    rebuilt = rebuild_method(bcnd)
    assert rebuilt.config.to_dict() == bcnd.config and rebuilt.name == "bcnd"
    assert rebuild_cell(bcnd).cell_id == bcnd.cell_id
    mtimes = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "records").glob("*.json")}
    runner.main(_args(results=str(tmp_path)))  # everything done: nothing recomputed
    assert {p.name: p.stat().st_mtime_ns for p in (tmp_path / "records").glob("*.json")} == mtimes
    assert time.time() - t0 < 600


def test_a_cells_method_is_built_once_per_cell_in_a_run(tmp_path, monkeypatch):
    """Its definition, its fit and its record all read the one method object of a cell: the
    smoke suite's run calls each cell's ``configure`` once, as does its resume (the check
    that the stored records still stand)."""
    from collections import Counter

    from bench.harness.methods import get_method

    cells = SUITES.spec("smoke").cells(PROFILES.spec("smoke"))
    classes = {c.method: get_method(c.method) for c in cells}
    assert len(classes) == len(cells)  # one cell per method: a count per method is per cell
    real = {name: cls.configure.__func__ for name, cls in classes.items()}
    built: Counter[str] = Counter()

    def counting(name):
        def configure(cls, profile, overrides):
            built[name] += 1
            return real[name](cls, profile, overrides)
        return classmethod(configure)

    for name, cls in classes.items():
        monkeypatch.setattr(cls, "configure", counting(name))
    runner.main(_args(results=str(tmp_path)))
    assert all(r.status == "ok" for r in read_records(tmp_path))
    assert built == Counter({c.method: 1 for c in cells})
    built.clear()
    runner.main(_args(results=str(tmp_path)))  # all done: only the stale check builds them
    assert built == Counter({c.method: 1 for c in cells})


def test_kill_minus_nine_then_resume(tmp_path):
    """A run killed with SIGKILL after its first record resumes without loss or duplicates."""
    cmd = [sys.executable, "-m", "bench.cli", "run", "--suite", "smoke", "--no-report",
           "--results", str(tmp_path), "--profile", "smoke"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while time.time() < deadline and not list((tmp_path / "records").glob("*.json")):
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = {p.name for p in (tmp_path / "records").glob("*.json")}
    assert 1 <= len(before) <= 3
    lock = (tmp_path / ".lock").read_text()
    held = bool(lock) and json.loads(lock)["pid"] == proc.pid  # False if it finished first
    out = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert f"{len(before)} already done" in out.stdout
    if held:  # the killed run's lock is taken over, and said so
        assert f"removed the stale lock of pid {proc.pid}" in out.stdout
    after = sorted(p.name for p in (tmp_path / "records").glob("*.json"))
    assert len(after) == 3 and before <= set(after)
    ids = [json.loads((tmp_path / "records" / n).read_text())["cell_id"] for n in after]
    assert len(set(ids)) == 3


def test_failing_cell_is_recorded_and_suite_goes_on(tmp_path, monkeypatch):
    from bench.harness import jobs as cellwork

    real = cellwork.make_method

    def flaky(cell, profile):
        if cell.method == "bc-ensemble":
            raise RuntimeError("synthetic failure")
        return real(cell, profile)

    monkeypatch.setattr(cellwork, "make_method", flaky)
    runner.main(_args(results=str(tmp_path)))
    recs = {r.method: r for r in read_records(tmp_path)}
    assert recs["bc-ensemble"].status == "failed"
    assert "synthetic failure" in recs["bc-ensemble"].error["traceback"]
    assert recs["bcnd"].status == "ok" and recs["bc-single"].status == "ok"


def test_dry_run_lists_cells_and_estimate():
    out = _cli("run", "--suite", "fig2", "--dry-run")
    assert out.returncode == 0, out.stderr
    assert "suite fig2, profile paper: 1080 cells, " in out.stdout
    assert "to run" in out.stdout and "estimate of the " in out.stdout


def test_dry_run_rates_come_from_the_named_source(monkeypatch):
    """'machine' divides the BC family's FLOPs by this machine's probe (x the fit/probe
    factor), 'development' by the development machine's constant; the note says which."""
    import baselines.bc as bc
    from bench.harness.cost_rates import RATE_SOURCES

    monkeypatch.setattr(bc, "probe_train_flops", lambda: 29e9)
    opts = dict(suite="fig2", profile="paper", dry_run=True,
                filter="task=Hopper-v4,eps=0.3,seed=0,noise=uniform")
    dev = runner.main(_args(rates="development", **opts))
    here = runner.main(_args(rates="machine", **opts))
    assert here.estimate.train_hours / dev.estimate.train_hours == pytest.approx(
        bc.TRAIN_FLOPS_PER_S / (29e9 * bc.FIT_OVER_PROBE))
    assert "this machine now" in here.rates and "development machine's" in dev.rates
    assert "this machine now" not in dev.rates
    assert RATE_SOURCES == ("machine", "development")  # the CLI's --rates choices
    with pytest.raises(InputError, match="unknown rate source 'fast'"):
        _args(rates="fast")


def _paper_cell_plans(cell_filter: str) -> tuple[runner.RunPlan, runner.RunPlan]:
    """The dry-run plans of table1's paper cells ``cell_filter`` under the development
    machine's rates and under this machine's."""
    opts = dict(suite="table1", profile="paper", dry_run=True, filter=cell_filter)
    return (runner.main(_args(rates="development", **opts)),
            runner.main(_args(rates="machine", **opts)))


def test_dril_estimate_probes_its_ensemble_under_machine_rates(monkeypatch):
    """'machine' replaces DRIL's pre-training constant by its ensemble's FLOPs at its own
    probe plus the warm start's BC steps; 'development' keeps the constant; RL is the same."""
    import baselines.dril as dril
    from bcnd.networks import train_flops_per_sample

    monkeypatch.setattr(dril, "probe_ensemble_flops", lambda: 50e9)
    dev, here = _paper_cell_plans("task=HalfCheetah-v4,seed=0,method=DRIL")
    pairs = 21 * 10_000
    ensemble = 5 * pairs * 100 * train_flops_per_sample((17, 512, 512, 6)) / 50e9
    warm = 100 * (pairs // 100) * dril.WARM_START_STEP_SECONDS
    assert (here.estimate.train_hours - dev.estimate.train_hours) * 3600 == pytest.approx(
        ensemble + warm - dril.DRIL.pretrain_seconds)
    assert "50 GFLOP/s" in here.rates and "ensemble" in here.rates
    assert "35.8 min pre-training" in dev.rates and "GFLOP/s" not in dev.rates


def test_trex_estimate_probes_its_reward_learning_under_machine_rates(monkeypatch):
    """'machine' prices T-REX's reward steps at its own probe's FLOP/s; 'development' at the
    constant; the RL share is the same."""
    import baselines.trex as trex
    from bcnd.networks import train_flops_per_sample

    monkeypatch.setattr(trex, "probe_reward_flops", lambda: 40e9)
    dev, here = _paper_cell_plans("task=HalfCheetah-v4,seed=0,method=T-REX")
    steps = 5 * 10_000
    step_flops = 64 * 2 * 40 * train_flops_per_sample((17, 256, 256, 1))
    assert (here.estimate.train_hours - dev.estimate.train_hours) * 3600 == pytest.approx(
        steps * (step_flops / 40e9 - trex.TREX.REWARD_STEP_S))
    assert "reward learning at 40 GFLOP/s" in here.rates
    assert "reward learning 30 ms per step" in dev.rates


def test_the_trex_reward_probe_measures_a_rate():
    import baselines.trex as trex

    trex.probe_reward_flops.cache_clear()
    assert 1e8 < trex.probe_reward_flops() < 1e13


def test_the_dril_ensemble_probe_measures_a_rate():
    import baselines.dril as dril

    dril.probe_ensemble_flops.cache_clear()
    assert 1e8 < dril.probe_ensemble_flops() < 1e13


def test_best_seconds_warms_up_once_times_the_shortest_and_restores_threads(monkeypatch):
    import torch

    from bench.harness import cost_rates

    clock = iter([0.0, 5.0, 10.0, 12.0, 20.0, 24.0])  # runs of 5, 2 and 4 s
    monkeypatch.setattr(cost_rates.time, "perf_counter", lambda: next(clock))
    calls, seen = [], []

    def run():
        calls.append("run")
        seen.append(torch.get_num_threads())

    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        best = cost_rates.best_seconds(run, repeats=3, warm_up=lambda: calls.append("warm"))
        assert best == 2.0
        assert calls == ["warm", "run", "run", "run"] and seen == [1, 1, 1]
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_the_trainer_probe_measures_a_rate():
    import baselines.bc as bc

    bc.probe_train_flops.cache_clear()
    rate = bc.probe_train_flops()
    assert 1e8 < rate < 1e13  # FLOP/s of one core, not seconds or samples


@pytest.mark.parametrize("args, needle", [
    (["run", "--suite", "nope"], "unknown suite"),
    (["run", "--suite", "smoke", "--profile", "huge"], "unknown profile"),
    (["run", "--suite", "smoke", "--filter", "task=Ant-v4"], "matches none"),
    (["run", "--suite", "smoke", "--filter", "colour=red"], "unknown filter key"),
    (["run", "--suite", "smoke", "--results", "/proc/forbidden"], "not writable"),
])
def test_run_bad_input(args, needle):
    out = _cli(*args)
    assert out.returncode == 2, out.stdout + out.stderr
    errors = [ln for ln in out.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and needle in errors[0], out.stderr


def test_unregistered_method_refused(tmp_path):
    from bench.core.errors import BenchError

    suite = Suite("test-missing", "names a method nobody registered",
                  (Variant("no-such-method", "Nobody"),), ("CartPole-v1",), eps=(0.1,),
                  n_pairs=(100,), default_profile="smoke")
    SUITES.register(suite.name, suite)
    try:
        with pytest.raises(BenchError, match="not registered"):
            runner.main(_args(suite="test-missing", results=str(tmp_path)))
    finally:
        SUITES.unregister(suite.name)


def test_corrupted_record_is_named(tmp_path):
    rec_dir = tmp_path / "records"
    rec_dir.mkdir()
    (rec_dir / "broken.json").write_text("{not json")
    out = _cli("run", "--suite", "smoke", "--results", str(tmp_path))
    assert out.returncode == 2
    assert "broken.json" in out.stderr and "corrupted" in out.stderr
