"""Data layer: noise statistics, determinism, storage, converters, corruption, bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from bench.core.errors import InputError
from bench.data import datasets as D
from bench.data.convert import to_mdp_dataset, to_numpy, to_trajectories, to_transitions
from bench.data.noise import NOISE, REGION_DEFAULTS, NoiseSpec, make_noise
from bench.data.tasks import TASKS, get_task

REPO = Path(__file__).resolve().parent.parent


def binomial_ok(k: int, n: int, p: float, z: float = 4.5) -> bool:
    return abs(k - n * p) <= z * np.sqrt(n * p * (1 - p)) + 1


def test_flag_fraction_matches_eps(cartpole_ds):
    assert cartpole_ds.n_pairs == 3000
    assert binomial_ok(int(cartpole_ds.nonoptimal.sum()), 3000, 0.3)
    assert np.all(cartpole_ds.eps == 0.3)


def test_exact_pair_count_and_boundaries(hopper_ds):
    ds = hopper_ds
    assert ds.n_pairs == 1500
    bounds = ds.episode_bounds
    assert bounds[0][0] == 0 and bounds[-1][1] == 1500
    ends = np.array([e - 1 for _, e in bounds])
    # every episode ends in termination or truncation, and nowhere else
    assert np.all(ds.terminations[ends] | ds.truncations[ends])
    inner = np.setdiff1d(np.arange(1500), ends)
    assert not (ds.terminations[inner] | ds.truncations[inner]).any()
    # next observation of step t is the observation of step t+1 inside an episode
    s, e = bounds[0]
    np.testing.assert_array_equal(ds.next_observations[s:e - 1], ds.observations[s + 1:e])


@pytest.mark.parametrize("eps", [0.0, 0.5, 1.0])
def test_noise_model_rates(eps):
    space = gym.spaces.Box(-1, 1, (3,), np.float32)
    model = make_noise("uniform", eps, space)
    rng = np.random.default_rng(1)
    flags = [model.step(np.zeros(3), np.full(3, 0.5, np.float32), rng)[1] for _ in range(4000)]
    assert binomial_ok(int(np.sum(flags)), 4000, eps)


def test_gaussian_noise_centred_on_expert_action():
    space = gym.spaces.Box(-5, 5, (2,), np.float32)
    model = make_noise("gaussian", 1.0, space)
    rng = np.random.default_rng(0)
    a_star = np.array([0.7, -1.2], np.float32)
    acts = np.stack([model.step(np.zeros(2), a_star, rng)[0] for _ in range(5000)])
    np.testing.assert_allclose(acts.mean(0), a_star, atol=0.06)
    np.testing.assert_allclose(acts.std(0), [1.0, 1.0], atol=0.05)
    clipped = make_noise("gaussian", 1.0, gym.spaces.Box(-1, 1, (2,), np.float32))
    acts = np.stack([clipped.step(np.zeros(2), a_star.clip(-1, 1), rng)[0] for _ in range(500)])
    assert acts.min() >= -1 and acts.max() <= 1


def test_zero_and_discrete_uniform_noise():
    rng = np.random.default_rng(0)
    zero = make_noise("zero", 1.0, gym.spaces.Box(-1, 1, (3,), np.float32))
    np.testing.assert_array_equal(zero.step(np.zeros(3), np.ones(3, np.float32), rng)[0], 0)
    disc = make_noise("uniform", 1.0, gym.spaces.Discrete(4))
    counts = np.bincount([int(disc.step(np.zeros(2), np.array(0), rng)[0]) for _ in range(4000)],
                         minlength=4)
    assert all(binomial_ok(c, 4000, 0.25) for c in counts)


def test_state_dependent_noise_only_in_region():
    model = make_noise("region-uniform", 1.0, gym.spaces.Discrete(2), dim=0, threshold=0.0)
    rng = np.random.default_rng(0)
    assert all(model.step(np.array([0.5, 0.0]), np.array(0), rng)[1] for _ in range(50))
    assert not any(model.step(np.array([-0.5, 0.0]), np.array(0), rng)[1] for _ in range(50))
    assert "region-uniform" in NOISE


def test_build_is_deterministic_and_cached(cartpole_ds):
    spec = D.DatasetSpec("CartPole-v1", "uniform", 0.3, 3000, seed=0)
    again = D.build(spec)  # cache hit
    assert again.checksum == cartpole_ds.checksum
    rebuilt = D.build(spec, force=True, n_envs=3)  # different vector width, same data
    assert rebuilt.checksum == cartpole_ds.checksum
    np.testing.assert_array_equal(rebuilt.actions, cartpole_ds.actions)
    other = D.build(D.DatasetSpec("CartPole-v1", "uniform", 0.3, 3000, seed=1))
    assert other.checksum != cartpole_ds.checksum
    assert other.dataset_id != cartpole_ds.dataset_id


def test_dataset_id_is_minari_valid_and_stable():
    from minari.dataset.minari_dataset import parse_dataset_id

    spec = D.DatasetSpec("Hopper-v4", "uniform", 0.3, 50_000, seed=0)
    ds_id = spec.dataset_id("ab" * 32)
    assert ds_id == spec.dataset_id("ab" * 32)
    assert "." not in ds_id
    assert parse_dataset_id(ds_id)[0] == "noisyil"


def test_converters_round_trip(hopper_ds):
    view = to_numpy(hopper_ds)
    np.testing.assert_array_equal(view.actions, hopper_ds.actions)
    trajs = to_trajectories(hopper_ds)
    assert sum(len(t) for t in trajs) == hopper_ds.n_pairs
    np.testing.assert_allclose(np.concatenate([t.obs[:-1] for t in trajs]),
                               hopper_ds.observations.astype(np.float32))
    np.testing.assert_array_equal(np.concatenate([t.acts for t in trajs]), hopper_ds.actions)
    trans = to_transitions(hopper_ds)
    assert len(trans) == hopper_ds.n_pairs
    mdp = to_mdp_dataset(hopper_ds)
    assert mdp.transition_count + len(mdp.episodes) >= hopper_ds.n_pairs - len(mdp.episodes)
    assert sum(ep.size() for ep in mdp.episodes) == hopper_ds.n_pairs


def test_d3rlpy_keeps_box_with_integer_valued_actions():
    from d3rlpy.constants import ActionSpace

    ds = D.build(D.DatasetSpec("Hopper-v4", "zero", 1.0, 200, seed=0))
    assert np.all(ds.actions == 0)  # every action is the integer-valued 0.0
    assert to_mdp_dataset(ds).dataset_info.action_space == ActionSpace.CONTINUOUS


def test_plain_minari_load_in_fresh_process(cartpole_ds):
    code = ("import minari, sys; d = minari.load_dataset(sys.argv[1]); "
            "print(d.total_steps, d.total_episodes)")
    env = {**os.environ, "MINARI_DATASETS_PATH": str(D.store_path())}
    out = subprocess.run([sys.executable, "-c", code, cartpole_ds.dataset_id], env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    steps, episodes = map(int, out.stdout.split())
    assert steps == 3000 and episodes == len(cartpole_ds.episode_starts)


def _fresh_copy(seed: int) -> D.NoisyDataset:
    return D.build(D.DatasetSpec("CartPole-v1", "uniform", 0.1, 400, seed=seed))


def test_corrupted_data_detected():
    ds = _fresh_copy(11)
    h5 = next((D.dataset_dir(ds.dataset_id) / "data").glob("*.hdf5"))
    import h5py

    with h5py.File(h5, "r+") as f:  # change one stored action: file stays readable
        key = sorted(k for k in f.keys() if k.startswith("episode"))[0]
        acts = f[key]["actions"][...]
        acts[0] = 1 - acts[0]
        f[key]["actions"][...] = acts
    with pytest.raises(D.DatasetError, match="checksum"):
        D.load(ds.dataset_id)


def test_truncated_file_detected():
    ds = _fresh_copy(12)
    h5 = next((D.dataset_dir(ds.dataset_id) / "data").glob("*.hdf5"))
    size = h5.stat().st_size
    with open(h5, "r+b") as fh:
        fh.truncate(size // 2)
    with pytest.raises(D.DatasetError, match="truncated or damaged"):
        D.load(ds.dataset_id)


def test_failed_write_leaves_nothing(monkeypatch):
    import minari

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(minari, "create_dataset_from_buffers", boom)
    spec = D.DatasetSpec("CartPole-v1", "uniform", 0.2, 100, seed=99)
    with pytest.raises(RuntimeError):
        D.build(spec)
    ids = [m["dataset_id"] for m in D.list_datasets()]
    assert not any("s99-" in i for i in ids)
    assert not list(D.store_path().glob(".tmp-*"))


def test_table1_pooled_levels():
    spec = D.DatasetSpec("CartPole-v1", "uniform", n_pairs=60, seed=0, eps_levels=D.TABLE1_EPS)
    ds = D.build(spec)
    assert ds.n_pairs == 60 * 21
    levels, counts = np.unique(ds.eps, return_counts=True)
    np.testing.assert_allclose(levels, D.TABLE1_EPS)
    assert np.all(counts == 60)
    assert not ds.nonoptimal[ds.eps == 0].any()
    assert ds.nonoptimal[ds.eps == 1.0].all()


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "bench.cli", *args], capture_output=True,
                          text=True, timeout=120, cwd=REPO, env={**os.environ, **(env or {})})


@pytest.mark.parametrize("args, needle", [
    (["data", "build", "Nope-v1"], "unknown task"),
    (["data", "build", "CartPole-v1", "--noise", "pink"], "unknown noise model"),
    (["data", "build", "CartPole-v1", "--eps", "1.5"], "eps must lie in [0, 1]"),
    (["data", "build", "CartPole-v1", "--eps", "nan"], "eps must lie in [0, 1]"),
    (["data", "build", "CartPole-v1", "--pairs", "0"], "positive integer"),
    (["data", "build", "Hopper-v4", "--noise", "gaussian", "--eps", "0.1", "--pairs", "-5"],
     "positive integer"),
    (["data", "info", "noisyil/nothing-here-v0"], "no dataset"),
    (["data", "build", "Hopper-v4", "--noise", "region-uniform:dm=1"], "no parameter 'dm'"),
    (["data", "build", "Hopper-v4", "--noise", "region-uniform:dim=one"], "not a number"),
    (["data", "build", "Hopper-v4", "--noise", "region-uniform:dim=1.5"], "must be an integer"),
    (["data", "build", "Hopper-v4", "--noise", "region-uniform:dim=11"], "pick a dim in 0-10"),
    (["data", "build", "CartPole-v1", "--noise", "region-uniform"], "no default region"),
    (["data", "build", "Hopper-v4", "--noise", "uniform:dim=1"], "use plain 'uniform'"),
])
def test_bad_input_one_line_errors(args, needle):
    out = _cli(*args)
    assert out.returncode == 2
    lines = [ln for ln in out.stderr.strip().splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and needle in lines[0], out.stderr


def test_missing_expert_error(tmp_path):
    out = _cli("data", "build", "Hopper-v4", "--pairs", "10",
               env={"NOISYIL_EXPERTS": str(tmp_path)})
    assert out.returncode == 2
    assert "bench experts train Hopper-v4" in out.stderr


@pytest.mark.parametrize("name", sorted(TASKS))
def test_shipped_expert_card_has_references(name):
    task = get_task(name)
    if not (task.expert_dir / "card.json").exists():
        pytest.skip(f"no expert shipped for {name} yet (see the README's expert table)")
    card = task.card()
    refs = card["references"]
    assert card["evaluation"]["episodes"] >= 100
    assert refs["expert"]["mean"] > refs["random"]["mean"]
    from bench.data.experts import file_sha256

    for fname, digest in card["files"].items():  # the card describes the shipped weights
        assert file_sha256(task.expert_dir / fname) == digest


def test_patched_acrobot_matches_upstream_dynamics(monkeypatch):
    from gymnasium.envs.classic_control.acrobot import AcrobotEnv

    from bench.data.acrobot import PatchedAcrobotEnv

    monkeypatch.setattr(np, "float_", np.float64, raising=False)  # let upstream run here
    ours, upstream = PatchedAcrobotEnv(), AcrobotEnv()
    o1, _ = ours.reset(seed=3)
    o2, _ = upstream.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(200):
        a = int(rng.integers(3))
        o1, r1, t1, *_ = ours.step(a)
        o2, r2, t2, *_ = upstream.step(a)
        np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-12)
        assert (r1, t1) == (r2, t2)


def test_data_list_and_info_cli(cartpole_ds):
    out = _cli("data", "list")
    assert cartpole_ds.dataset_id in out.stdout
    out = _cli("data", "info", cartpole_ds.dataset_id)
    assert out.returncode == 0 and json.loads(out.stdout)["checksum"] == cartpole_ds.checksum


@pytest.mark.parametrize("name", ["Hopper-v4", "CartPole-v1"])
def test_expert_numpy_forward_matches_sb3(name):
    import torch

    from bench.data.experts import load_expert

    expert = load_expert(get_task(name))
    obs = np.random.default_rng(0).normal(size=(7, expert.policy.observation_space.shape[0]))
    a, b = expert.dist_params(obs)
    with torch.no_grad():
        dist = expert.policy.get_distribution(torch.as_tensor(expert.normalize_obs(obs)))
    if expert.discrete:
        np.testing.assert_allclose(a, dist.distribution.probs.numpy(), atol=1e-5)
    else:
        np.testing.assert_allclose(a, dist.distribution.mean.numpy(), atol=1e-5)
        np.testing.assert_allclose(b, dist.distribution.stddev.numpy(), atol=1e-5)


def test_rollout_does_not_depend_on_vector_width():
    from bench.data.evaluation import evaluate, random_act

    task = get_task("Acrobot-v1")
    _, space = task.spaces()
    one = evaluate(task, random_act(space), 5, n_envs=1)
    many = evaluate(task, random_act(space), 5, n_envs=4)
    assert one.returns == many.returns and one.lengths == many.lengths


def test_prefix_sums_match_a_naive_sum():
    from bench.data.rollout import _PrefixSums

    rng = np.random.default_rng(5)
    sums, ref = _PrefixSums(), []
    for _ in range(3000):
        if not ref or rng.random() < 0.05:
            sums.append()
            ref.append(0)
        else:
            i = int(rng.integers(len(ref)))
            sums.add_one(i)
            ref[i] += 1
        q = int(rng.integers(len(ref) + 1))
        assert sums.prefix(q) == sum(ref[:q])


@pytest.mark.parametrize("budget", [1, 37, 400])
def test_pair_budget_rollout_does_not_depend_on_vector_width(budget):
    """With one env no episode is ever abandoned; wider vectors abandon and cut episodes, and
    must still return exactly the same pairs."""
    from bench.data.evaluation import random_act
    from bench.data.rollout import rollout

    task = get_task("CartPole-v1")
    act = random_act(task.spaces()[1])

    def step(obs, rngs):
        return act(obs, rngs), np.zeros(len(rngs), bool)

    runs = [rollout(task, step, base_seed=3, stream=0, pair_budget=budget, n_envs=n)
            for n in (1, 4, 16)]
    for eps in runs:
        assert sum(e.length for e in eps) == budget
        assert eps[-1].truncations[-1] or eps[-1].terminations[-1]
    for other in runs[1:]:
        assert [(e.index, e.seed, e.length) for e in other] == \
            [(e.index, e.seed, e.length) for e in runs[0]]
        for a, b in zip(runs[0], other):
            np.testing.assert_array_equal(np.asarray(a.actions), np.asarray(b.actions))
            np.testing.assert_array_equal(np.asarray(a.observations), np.asarray(b.observations))
            assert a.truncations == b.truncations and a.terminations == b.terminations


# ---- noise parameters -------------------------------------------------------------------

def test_noise_spec_canonical_text_round_trips():
    spec = NoiseSpec.parse(" region-uniform:threshold=0, dim=1 ,eps_outside=0.0")
    assert spec.params == (("dim", 1), ("threshold", 0.0))  # sorted, widened, default dropped
    assert str(spec) == "region-uniform:dim=1,threshold=0.0"
    assert NoiseSpec.parse(str(spec)) == spec
    table = NoiseSpec.of({"name": "region-uniform", "dim": 1, "threshold": 0.0})
    assert table == spec and NoiseSpec.of(spec) is spec
    assert str(NoiseSpec.parse("region-uniform:eps_outside=0.1")) == (
        "region-uniform:eps_outside=0.1")
    for name in ("uniform", "gaussian", "zero", "region-uniform"):  # today's noises: the name
        assert str(NoiseSpec.parse(name)) == name and NoiseSpec.parse(name).params == ()


@pytest.mark.parametrize("text, needle", [
    ("region-uniform:dm=1", "no parameter 'dm' (its parameters: dim, threshold, eps_outside)"),
    ("region-uniform:dim=1.5", "dim must be an integer"),
    ("region-uniform:threshold=x", "not a number"),
    ("region-uniform:threshold=nan", "finite number"),
    ("region-uniform:eps_outside=2", "eps_outside must lie in [0, 1]"),
    ("region-uniform:dim=-1", "non-negative observation index"),
    ("region-uniform:dim=1,dim=2", "given twice"),
    ("region-uniform:dim", "is not key=value"),
    ("region-uniform:", "nothing after ':'"),
    ("gaussian:sigma=2", "use plain 'gaussian'"),
])
def test_noise_spec_errors_are_one_line(text, needle):
    with pytest.raises(InputError) as err:
        NoiseSpec.parse(text)
    msg = str(err.value)
    assert needle in msg and "\n" not in msg


def test_noise_spec_checked_against_the_task():
    with pytest.raises(InputError, match=r"outside Hopper-v4's observations; pick a dim in 0-10"):
        D.DatasetSpec("Hopper-v4", "region-uniform:dim=11", 0.3)
    with pytest.raises(InputError, match="no default region on CartPole-v1; give one"):
        D.DatasetSpec("CartPole-v1", "region-uniform", 0.3)
    with pytest.raises(InputError, match="needs continuous actions"):
        D.DatasetSpec("CartPole-v1", "gaussian", 0.3)
    with pytest.raises(Exception, match="unknown noise model 'pink'"):
        D.DatasetSpec("Hopper-v4", "pink:dim=1", 0.3)


def test_todays_dataset_and_cell_ids_are_pinned():
    """Every published record names these ids: a change here makes them all stale."""
    from bench.harness.suites import PROFILES, SUITES

    sha = "ab" * 32
    for noise in ("uniform", "gaussian", "zero"):
        assert D.DatasetSpec("Hopper-v4", noise, 0.3, 50_000, seed=0).dataset_id(sha) == (
            f"noisyil/hopperv4-{noise}-eps0300-n50000-s0-xabababab-v0")
    assert D.DatasetSpec("CartPole-v1", "uniform", 0.3, 50_000).dataset_id(sha) == (
        "noisyil/cartpolev1-uniform-eps0300-n50000-s0-xabababab-v0")
    assert D.table1_spec("Hopper-v4").dataset_id(sha) == (
        "noisyil/hopperv4-uniform-pooled21xe7276d-n10000-s0-xabababab-v0")
    pinned = {
        ("fig2", "paper", "BC-Single", "Hopper-v4", "uniform", 0.3):
            "Hopper-v4-uniform-eps0300-n50000-BC_Single-s0-a1644597e39f",
        ("fig2", "quick", "BCND", "HalfCheetah-v4", "gaussian", 0.3):
            "HalfCheetah-v4-gaussian-eps0300-n50000-BCND-s0-cb0d58e7301c",
        ("fig2", "paper", "BCND", "Hopper-v4", "zero", 0.3):
            "Hopper-v4-zero-eps0300-n50000-BCND-s0-01aad90f1b2e",
        ("fig3", "paper", "BC-Single", "CartPole-v1", "uniform", 0.3):
            "CartPole-v1-uniform-eps0300-n50000-BC_Single-s0-5a42d62f449f",
        ("table1", "paper", "BCND", "Hopper-v4", "uniform", None):
            "Hopper-v4-uniform-pooled-n10000-BCND-s0-2ffb40f9a5d0",
    }
    for (suite, profile, label, task, noise, eps), cell_id in pinned.items():
        cells = [c for c in SUITES.spec(suite).cells(PROFILES.spec(profile))
                 if (c.label, c.task, c.noise, c.eps, c.seed) == (label, task, noise, eps, 0)]
        assert [c.cell_id for c in cells] == [cell_id]


def test_published_records_keep_their_cell_ids():
    from bench.harness.definition import record_cell
    from bench.harness.records import read_records

    folders = sorted(p for p in (REPO / "results" / "published").iterdir()
                     if (p / "records").is_dir())
    records = [r for folder in folders for r in read_records(folder)]
    assert records
    assert [r.cell_id for r in records] == [record_cell(r).cell_id for r in records]


def test_noise_params_reach_the_dataset_id():
    sha = "ab" * 32
    plain = D.DatasetSpec("Hopper-v4", "region-uniform", 0.3)
    region = REGION_DEFAULTS["Hopper-v4"]
    assert plain.noise == "region-uniform"
    assert dict(plain.noise_params) == {"dim": region.dim, "threshold": region.threshold,
                                        "eps_outside": 0.0}
    explicit = D.DatasetSpec("Hopper-v4", f"region-uniform:dim={region.dim},"
                                          f"threshold={region.threshold}", 0.3)
    assert explicit == plain and explicit.dataset_id(sha) == plain.dataset_id(sha)
    ids = {D.DatasetSpec("Hopper-v4", noise, 0.3).dataset_id(sha) for noise in (
        "region-uniform", "region-uniform:dim=1", "region-uniform:dim=1,threshold=0.5",
        "region-uniform:eps_outside=0.1")}
    assert len(ids) == 4
    assert all(i.startswith("noisyil/hopperv4-region-uniform-p") for i in ids)
    assert plain.noise_label == f"region-uniform:dim={region.dim},threshold={region.threshold}"
    # a dim given alone splits at 0; the spec survives its sidecar form
    one = D.DatasetSpec("Hopper-v4", "region-uniform:dim=1", 0.3)
    assert dict(one.noise_params)["threshold"] == 0.0
    assert D.DatasetSpec.from_dict(one.to_dict()) == one
    # a sidecar written before task defaults named no parameters: the field defaults built it
    legacy = {**plain.to_dict(), "noise_params": []}
    assert dict(D.DatasetSpec.from_dict(legacy).noise_params) == {
        "dim": 0, "threshold": 0.0, "eps_outside": 0.0}
    assert set(REGION_DEFAULTS) == {"Hopper-v4", "HalfCheetah-v4", "Walker2d-v4", "Ant-v4"}
    for task, reg in REGION_DEFAULTS.items():  # every default lies inside its observations
        assert 0 <= reg.dim < get_task(task).spaces()[0].shape[0]


@pytest.fixture(scope="module")
def region_ds():
    return D.build(D.DatasetSpec("Hopper-v4", "region-uniform", 1.0, 400, seed=0))


def test_region_noise_only_inside_the_region(region_ds):
    reg = REGION_DEFAULTS["Hopper-v4"]
    inside = region_ds.observations[:, reg.dim] > reg.threshold
    assert 0 < inside.sum() < region_ds.n_pairs  # both sides are visited
    # eps = 1 inside, eps_outside = 0: the noisy steps are exactly the states inside
    np.testing.assert_array_equal(region_ds.nonoptimal, inside)
    stats = D.noise_statistics(region_ds)
    assert stats["noisy_fraction"] == pytest.approx(inside.mean())
    assert stats["region"]["inside_fraction"] == pytest.approx(inside.mean())
    assert stats["region"]["noisy_fraction_inside"] == 1.0
    assert stats["region"]["noisy_fraction_outside"] == 0.0


def test_data_info_reports_noisy_and_region_fractions(region_ds, cartpole_ds):
    out = _cli("data", "info", region_ds.dataset_id)
    assert out.returncode == 0, out.stderr
    measured = json.loads(out.stdout)["measured"]
    assert measured["noise"] == region_ds.spec.noise_label
    assert measured["noisy_fraction"] == pytest.approx(region_ds.nonoptimal.mean())
    region = measured["region"]
    assert (region["dim"], region["threshold"]) == (REGION_DEFAULTS["Hopper-v4"].dim,
                                                    REGION_DEFAULTS["Hopper-v4"].threshold)
    assert region["inside_fraction"] == pytest.approx(region_ds.nonoptimal.mean())
    out = _cli("data", "info", cartpole_ds.dataset_id)  # uniform noise: no region
    measured = json.loads(out.stdout)["measured"]
    assert "region" not in measured
    assert measured["noisy_fraction"] == pytest.approx(cartpole_ds.nonoptimal.mean())
    out = _cli("data", "list")
    assert f"noise={region_ds.spec.noise_label}" in out.stdout
