"""Reference methods: d3rlpy offline RL (true rewards) and the BC-Clean oracle (noise flags).

Every reference runs end to end through the harness runner in the smoke profile on tiny
datasets (N = 300) with a handful of gradient steps, so the file stays around a minute.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from bench.harness import runner
from bench.harness.access import method_input
from bench.harness.methods import (
    METHODS,
    FitResult,
    Info,
    MethodInput,
    Pairs,
    get_method,
    load_methods,
)
from bench.harness.records import read_records
from bench.harness.suites import PROFILES, SUITES, Suite, Variant

REPO = Path(__file__).resolve().parent.parent
FEW = (("grad_steps", 5),)  # d3rlpy steps per cell: plumbing, not learning
N_PAIRS = 300
HOPPER_READY = (REPO / "datasets" / "experts" / "Hopper-v4" / "card.json").exists()
needs_hopper = pytest.mark.skipif(
    not HOPPER_READY, reason="the Hopper-v4 expert has no card.json yet (still training), so "
                             "no Hopper dataset can be built; rerun once it is exported")


def _args(suite: str, results: Path) -> runner.RunOptions:
    return runner.RunOptions(suite=suite, profile=None, executor="local", jobs=1,
                             ray_address=None, filter=None, results=str(results),
                             dry_run=False)


class _SpyBCND:
    """Stands in for ``bcnd.BCND`` inside ``baselines.bc``: records what it trains on."""

    seen: list[tuple[np.ndarray, np.ndarray]] = []

    def __init__(self, config, action_space=None):
        from bcnd import BCND

        self._real = BCND(config, action_space=action_space)

    def fit_many(self, datasets, *, seeds=None, **kw):
        _SpyBCND.seen.extend((np.array(o), np.array(a)) for o, a in datasets)
        return self._real.fit_many(datasets, seeds=seeds, **kw)


def _run_suite(suite: Suite, results: Path) -> dict[str, object]:
    """Register ``suite``, run it with the BC family's trainer spied on, return records by label."""
    import baselines.bc as bc

    load_methods()
    SUITES.register(suite.name, suite)
    _SpyBCND.seen = []
    try:
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(bc, "BCND", _SpyBCND)
            runner.main(_args(suite.name, results))
    finally:
        SUITES.unregister(suite.name)
    return {r.label: r for r in read_records(results)}


def _dataset(task: str, noise: str, eps: float):
    """The (cached) dataset a smoke cell of the suites below trains on."""
    from bench.data.datasets import DatasetSpec, build

    return build(DatasetSpec(task=task, noise=noise, eps=eps, n_pairs=N_PAIRS, seed=0))


@pytest.fixture(scope="module")
def discrete_records(tmp_path_factory):
    suite = Suite("test-refs-discrete", "discrete references",
                  (Variant("discrete-bc", "DiscreteBC", FEW),
                   Variant("discrete-cql", "DiscreteCQL", FEW),
                   Variant("bc-clean", "BC-Clean"), Variant("bc-single", "BC-Single")),
                  ("CartPole-v1",), eps=(0.3,), n_pairs=(N_PAIRS,), default_profile="smoke")
    recs = _run_suite(suite, tmp_path_factory.mktemp("refs-discrete"))
    return recs, list(_SpyBCND.seen)


@pytest.fixture(scope="module")
def box_records(tmp_path_factory):
    if not HOPPER_READY:
        pytest.skip("the Hopper-v4 expert has no card.json yet (still training)")
    suite = Suite("test-refs-box", "Box references",
                  (Variant("td3bc", "TD3+BC", FEW), Variant("iql", "IQL", FEW),
                   Variant("cql", "CQL", (("grad_steps", 3),)),
                   Variant("d3rlpy-bc", "d3rlpy-BC", FEW), Variant("bc-clean", "BC-Clean"),
                   Variant("bc-single", "BC-Single")),
                  ("Hopper-v4",), eps=(0.3,), n_pairs=(N_PAIRS,), default_profile="smoke")
    recs = _run_suite(suite, tmp_path_factory.mktemp("refs-box"))
    return recs, list(_SpyBCND.seen)


def _check_ok(rec, grad_steps: int | None) -> None:
    assert rec.status == "ok", rec.error
    assert len(rec.returns) == PROFILES.spec("smoke").eval_episodes
    assert all(np.isfinite(rec.returns))
    if grad_steps is not None:
        assert rec.compute["grad_steps"] == grad_steps and rec.config["grad_steps"] == grad_steps


def test_registered_references_declare_their_information():
    load_methods()
    rewards = {"td3bc", "iql", "cql", "discrete-cql"}
    for name in rewards | {"d3rlpy-bc", "discrete-bc"}:
        cls = get_method(name)
        assert cls.kind == "reference"
        assert set(cls.needs) == ({Info.PAIRS, Info.REWARDS} if name in rewards
                                  else {Info.PAIRS})
    assert get_method("bc-clean").kind == "oracle"
    assert set(get_method("bc-clean").needs) == {Info.PAIRS, Info.NOISE_FLAGS}
    for suite in ("fig2-references", "fig3-references"):
        assert all(v.method in METHODS for v in SUITES.spec(suite).variants)


def test_profiles_set_the_gradient_steps():
    load_methods()
    for profile in ("paper", "quick", "smoke"):
        p = PROFILES.spec(profile)
        for name in ("td3bc", "iql", "cql", "d3rlpy-bc", "discrete-bc", "discrete-cql"):
            cfg = get_method(name).configure(p, {})
            assert cfg.grad_steps == p.offline_steps
        assert get_method("bc-clean").configure(p, {}).epochs == p.epochs
    cfg = get_method("td3bc").configure(PROFILES.spec("paper"), {"grad_steps": 7})
    assert cfg.grad_steps == 7 and cfg.alpha == 2.5
    iql = get_method("iql").Config()
    assert (iql.expectile, iql.weight_temp) == (0.7, 3.0)
    assert type(cfg).from_dict(cfg.to_dict()) == cfg  # the record's config round-trips


def test_settings_are_d3rlpys_config_fields_with_the_scripts_values():
    import d3rlpy.algos

    from baselines.offline_rl import SPECS, settings_class

    load_methods()
    for name in ("td3bc", "iql", "cql", "d3rlpy-bc", "discrete-bc", "discrete-cql"):
        cls = get_method(name)
        settings = cls.Config
        spec = SPECS[settings.__name__]
        assert settings is settings_class(spec.name) and spec.algo_config == cls.algo_config
        algo = getattr(d3rlpy.algos, spec.algo_config)
        theirs = {f.name: f for f in dataclasses.fields(algo)}
        mine = settings()
        for field in spec.fields:
            want = spec.script.get(field, theirs[field].default)
            assert getattr(mine, field) == want, (name, field)
            assert type(getattr(mine, field)) is type(want), (name, field)
        # the record holds the base fields, the d3rlpy ones in order, then the project's own
        base = [f.name for f in dataclasses.fields(settings)][:3]
        assert base == ["grad_steps", "hidden_units", "device"]
        rest = [f.name for f in dataclasses.fields(settings)][3:]
        assert rest == list(spec.fields) + [n for n, _, _ in spec.own if n not in base]
    assert get_method("cql").Config().alpha_learning_rate == 0.0  # the script's, not d3rlpy's
    assert d3rlpy.algos.CQLConfig().alpha_learning_rate == 1e-4


def test_listing_the_methods_does_not_import_d3rlpy():
    import subprocess
    import sys

    code = ("import sys; from bench.harness.methods import load_methods; reg = load_methods(); "
            "[reg.spec(n) for n in reg]; print('d3rlpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "False"


def test_discrete_references_end_to_end(discrete_records):
    recs, _ = discrete_records
    _check_ok(recs["DiscreteBC"], 5)
    _check_ok(recs["DiscreteCQL"], 5)
    _check_ok(recs["BC-Clean"], None)
    assert recs["DiscreteCQL"].given == ["pairs", "rewards"]
    assert recs["DiscreteBC"].given == ["pairs"]
    assert recs["BC-Clean"].given == ["noise_flags", "pairs"] and recs["BC-Clean"].kind == "oracle"
    # the imitation method in the same run still gets pairs only
    assert recs["BC-Single"].given == ["pairs"] and recs["BC-Single"].kind == "imitation"
    assert recs["DiscreteCQL"].kind == "reference"


def test_bc_clean_trains_on_clean_pairs_only(discrete_records):
    recs, seen = discrete_records
    ds = _dataset("CartPole-v1", "uniform", 0.3)
    clean = ~ds.nonoptimal
    assert 0 < clean.sum() < ds.n_pairs  # the check below means something
    # one fit on all pairs (BC-Single), one on the clean pairs only (BC-Clean)
    assert sorted(len(o) for o, _ in seen) == [clean.sum(), ds.n_pairs]
    obs, acts = min(seen, key=lambda pair: len(pair[0]))
    assert len(obs) == clean.sum()
    np.testing.assert_array_equal(obs, ds.observations[clean].astype(np.float32))
    np.testing.assert_array_equal(acts, ds.actions[clean])
    smoke = PROFILES.spec("smoke")
    steps = smoke.epochs * int(np.ceil(clean.sum() / recs["BC-Clean"].config["batch_size"]))
    assert recs["BC-Clean"].compute["grad_steps"] == steps


def test_bc_clean_refuses_data_without_clean_pairs(cartpole_ds):
    cls = get_method("bc-clean")
    data = method_input(cartpole_ds, cls.needs, seed=0)
    data = dataclasses.replace(data, granted={**data.granted,
                                              Info.NOISE_FLAGS: np.ones(cartpole_ds.n_pairs, bool)})
    with pytest.raises(ValueError, match="no clean pair"):
        cls(cls.configure(PROFILES.spec("smoke"), {})).fit(data)


def test_wrong_action_space_is_refused_naming_the_right_method(cartpole_ds):
    load_methods()
    for name, other in [("td3bc", "discrete-cql"), ("iql", "discrete-cql"),
                        ("cql", "discrete-cql"), ("d3rlpy-bc", "discrete-bc")]:
        cls = get_method(name)
        with pytest.raises(ValueError, match=f"needs a Box action space.*use {other}"):
            cls(cls.Config(grad_steps=1)).fit(method_input(cartpole_ds, cls.needs, seed=0))


def test_same_seed_same_policy(cartpole_ds):
    cls = get_method("discrete-cql")
    data = method_input(cartpole_ds, cls.needs, seed=3)
    fits: list[FitResult] = [cls(cls.Config(grad_steps=4)).fit(data) for _ in range(2)]
    obs = cartpole_ds.observations[:64]
    a0, a1 = (f.policy.act(obs, deterministic=True) for f in fits)
    assert a0.dtype == np.int64 and a0.shape == (64,)
    np.testing.assert_array_equal(a0, a1)
    q0, q1 = (f.policy.algo.predict_value(obs.astype(np.float32), a0) for f in fits)
    np.testing.assert_array_equal(q0, q1)
    assert fits[0].grad_steps == 4


def test_steps_per_epoch_never_drops_steps():
    from baselines.offline_rl import steps_per_epoch

    for n in (1, 5, 200, 999, 1000, 10_007, 20_000, 500_000, 1009):
        k = steps_per_epoch(n)
        assert n % k == 0 and 1 <= k <= 10_000
    assert steps_per_epoch(500_000) == 10_000 and steps_per_epoch(200) == 200


def test_iql_reward_scale_with_one_episode():
    import gymnasium as gym

    from bench.data.convert import arrays_to_mdp_dataset

    space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    n = 50
    ds = arrays_to_mdp_dataset(np.zeros((n, 3)), np.zeros((n, 2)), np.ones(n),
                               np.zeros(n), np.eye(1, n, n - 1)[0], space)
    scaler = get_method("iql")().reward_scaler(ds)
    assert scaler.multiplier == 1.0 and scaler.return_max - scaler.return_min == 1.0


def _synthetic_box_input(needs, low: float, high: float, actions: str) -> MethodInput:
    """A Box dataset without any expert: 3 episodes of 40 steps, 5-d observations, 3-d actions.

    ``actions="zeros"`` makes every action the integer-valued 0.0.
    """
    import gymnasium as gym

    rng = np.random.default_rng(0)
    n, ep = 120, 40
    obs = rng.normal(size=(n + 1, 5)).astype(np.float32)
    acts = (np.zeros((n, 3), np.float32) if actions == "zeros"
            else rng.uniform(low, high, (n, 3)).astype(np.float32))
    ends = np.zeros(n, bool)
    ends[ep - 1::ep] = True
    space = gym.spaces.Box(low, high, (3,), np.float32)
    pairs = Pairs(observations=obs[:-1], actions=acts, episode_starts=np.arange(0, n, ep),
                  next_observations=obs[1:], terminations=ends & (np.arange(n) < ep),
                  truncations=ends & (np.arange(n) >= ep))
    available = {Info.PAIRS: pairs, Info.REWARDS: rng.normal(size=n)}
    return MethodInput(observation_space=gym.spaces.Box(-9, 9, (5,)), action_space=space,
                       seed=0, granted={k: v for k, v in available.items() if k in needs})


@pytest.mark.parametrize("name", ["td3bc", "iql", "cql", "d3rlpy-bc"])
def test_integer_valued_box_actions_stay_continuous(name):
    """All-zero Box actions (``zero`` noise at eps = 1) would make d3rlpy guess DISCRETE."""
    from d3rlpy.constants import ActionSpace

    cls = get_method(name)
    data = _synthetic_box_input(cls.needs, -1.0, 1.0, "zeros")
    fit = cls(cls.Config(grad_steps=2)).fit(data)
    assert fit.grad_steps == 2
    assert fit.policy.algo.get_action_type() == ActionSpace.CONTINUOUS
    acts = fit.policy.act(data.observations[:8], deterministic=True)
    assert acts.dtype == np.float32 and acts.shape == (8, 3) and np.all(np.abs(acts) <= 1)
    one = fit.policy.act(data.observations[0], deterministic=True)
    assert one.shape == (3,)
    if name == "iql":  # the actor's learning rate is cosine-annealed to zero over the run
        lr = fit.policy.algo.impl._modules.actor_optim.param_groups[0]["lr"]
        assert lr == pytest.approx(0.0, abs=1e-12)


def test_box_bounds_other_than_one_are_scaled_and_clipped():
    cls = get_method("td3bc")
    data = _synthetic_box_input(cls.needs, -2.0, 2.0, "uniform")
    fit = cls(cls.Config(grad_steps=2)).fit(data)
    assert fit.policy.algo.config.action_scaler is not None
    acts = fit.policy.act(data.observations * 100, deterministic=True)
    assert np.all(np.abs(acts) <= 2.0)


@needs_hopper
def test_box_references_end_to_end(box_records):
    recs, seen = box_records
    for label in ("TD3+BC", "IQL", "d3rlpy-BC"):
        _check_ok(recs[label], 5)
    _check_ok(recs["CQL"], 3)
    for label in ("TD3+BC", "IQL", "CQL"):
        assert recs[label].given == ["pairs", "rewards"] and recs[label].kind == "reference"
    assert recs["d3rlpy-BC"].given == ["pairs"]
    assert recs["BC-Single"].given == ["pairs"]
    ds = _dataset("Hopper-v4", "uniform", 0.3)
    assert sorted(len(o) for o, _ in seen) == [(~ds.nonoptimal).sum(), ds.n_pairs]


@needs_hopper
def test_box_with_integer_valued_actions_stays_continuous():
    """``zero`` noise at eps = 1: every action is 0.0, which d3rlpy alone would call DISCRETE."""
    from d3rlpy.constants import ActionSpace

    ds = _dataset("Hopper-v4", "zero", 1.0)
    assert np.all(ds.actions == 0)
    for name in ("td3bc", "d3rlpy-bc"):
        cls = get_method(name)
        fit = cls(cls.Config(grad_steps=2)).fit(method_input(ds, cls.needs, seed=0))
        assert fit.policy.algo.get_action_type() == ActionSpace.CONTINUOUS
        acts = fit.policy.act(ds.observations[:8], deterministic=True)
        assert acts.dtype == np.float32 and acts.shape == (8, 3)
        assert np.all(np.abs(acts) <= 1.0)
    cls = get_method("discrete-cql")
    with pytest.raises(ValueError, match="needs a Discrete action space.*use cql"):
        cls(cls.Config(grad_steps=1)).fit(method_input(ds, cls.needs, seed=0))
