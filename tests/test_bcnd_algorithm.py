"""Behavioural tests of BCND: the paper's toy, a state-dependent task, equivalences, batching."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from gymnasium import spaces

from bcnd import BCND, BCNDConfig, EnsemblePolicy, IterationStats
from bcnd.preprocessing import ObsStandardizer

torch.set_num_threads(1)

BOX1 = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
SMALL = {"hidden_sizes": (32, 32), "learning_rate": 3e-3}


def _figure1_data(n: int = 1000, eps: float = 0.4, seed: int = 0):
    """Section 5.2's toy: one state; a = U(-1, 1) w.p. eps, else N(0.5, 0.1^2)."""
    rng = np.random.default_rng(seed)
    clean = rng.random(n) >= eps
    acts = np.where(clean, rng.normal(0.5, 0.1, n), rng.uniform(-1, 1, n))
    return np.zeros((n, 1)), np.clip(acts, -1, 1)[:, None]


def _sine_data(n: int = 3000, eps: float = 0.3, seed: int = 0):
    """Clean policy a* = 0.8 sin(s); with probability eps the action is U(-1, 1) instead."""
    rng = np.random.default_rng(seed)
    s = rng.uniform(-3, 3, (n, 1))
    clean = np.clip(0.8 * np.sin(s) + rng.normal(0, 0.05, (n, 1)), -1, 1)
    noisy = rng.random((n, 1)) < eps
    return s, np.where(noisy, rng.uniform(-1, 1, (n, 1)), clean)


def test_figure1_toy_mode_seeking():
    obs, acts = _figure1_data()
    seen: list[IterationStats] = []
    bcnd = BCND(BCNDConfig(epochs=250, **SMALL), BOX1).fit(obs, acts, callback=seen.append)
    bc = BCND(BCNDConfig.bc_single(epochs=60, **SMALL), BOX1).fit(obs, acts)
    a_bcnd = float(bcnd.act(obs[:1])[0, 0])
    a_bc = float(bc.act(obs[:1])[0, 0])
    # BC fits the mixture's mean 0.6 * 0.5 + 0.4 * 0 = 0.3; BCND climbs to the clean mode.
    assert abs(a_bc - 0.3) < 0.06
    assert abs(a_bcnd - 0.5) < 0.04
    assert abs(a_bcnd - 0.5) < abs(a_bc - 0.5) - 0.1
    # Callback: once per iteration, iteration 1 unweighted, then weights concentrate.
    assert [s.iteration for s in seen] == [1, 2, 3, 4, 5]
    assert (seen[0].weight_mean, seen[0].ess) == (1.0, 1.0)
    assert all(s.ess < 1.0 for s in seen[1:])
    assert seen[-1].ess < seen[1].ess
    assert tuple(seen) == bcnd.training_stats
    per_iter = 250 * 2  # 200 pairs per member in minibatches of 128 -> 2 steps per epoch
    assert all(s.grad_steps == per_iter and s.member_grad_steps == 5 * per_iter for s in seen)
    assert bcnd.total_grad_steps == 5 * per_iter


def test_state_dependent_task_beats_bc():
    obs, acts = _sine_data()
    grid = np.linspace(-3, 3, 201)[:, None]
    target = 0.8 * np.sin(grid)
    bcnd = BCND(BCNDConfig(epochs=80, n_iterations=3, **SMALL), BOX1).fit(obs, acts)
    bc = BCND(BCNDConfig.bc_single(epochs=40, **SMALL), BOX1).fit(obs, acts)
    err_bcnd = float(np.abs(bcnd.act(grid) - target).mean())
    err_bc = float(np.abs(bc.act(grid) - target).mean())
    assert err_bc > 0.1  # BC is pulled toward the noise's mean 0 by about 30%
    assert err_bcnd < 0.6 * err_bc


def test_discrete_policy_fits_and_acts():
    rng = np.random.default_rng(0)
    n = 2000
    obs = rng.uniform(-1, 1, (n, 2))
    clean = np.argmax(np.stack([obs[:, 0], obs[:, 1], -obs[:, 0] - obs[:, 1]], 1), 1)
    noisy = rng.random(n) < 0.3
    acts = np.where(noisy, rng.integers(0, 3, n), clean) + 1  # Discrete(3, start=1)
    space = spaces.Discrete(3, start=1)
    cfg = BCNDConfig(n_members=3, n_iterations=2, epochs=40, **SMALL)
    seen: list[IterationStats] = []
    policy = BCND(cfg, space).fit(obs, acts, callback=seen.append)
    test = rng.uniform(-1, 1, (500, 2))
    truth = np.argmax(np.stack([test[:, 0], test[:, 1], -test[:, 0] - test[:, 1]], 1), 1) + 1
    pred = policy.act(test)
    assert pred.dtype == np.int64 and set(np.unique(pred)) <= {1, 2, 3}
    assert (pred == truth).mean() > 0.9
    sampled = policy.act(test, deterministic=False, rng=np.random.default_rng(1))
    assert set(np.unique(sampled)) <= {1, 2, 3}
    assert np.all(policy.log_prob(test, truth) <= 0.0)
    # Each member's density is at most its density at its own mode, so eta weights are <= 1.
    assert 0.0 < seen[1].ess < 1.0 and seen[1].weight_max <= 1.0 + 1e-6
    assert policy.act(test[0]).shape == ()


def test_k1_m1_disjoint_equals_bc_single():
    obs, acts = _sine_data(n=300)
    base = {"epochs": 3, "batch_size": 64, "hidden_sizes": (16,), "seed": 5}
    a = BCND(BCNDConfig(n_members=1, n_iterations=1, split="disjoint", **base), BOX1).fit(obs, acts)
    b = BCND(BCNDConfig.bc_single(**base), BOX1).fit(obs, acts)
    assert torch.equal(a.params, b.params)


@pytest.mark.parametrize("split, passes", [("disjoint", 3), ("full", 1), ("bootstrap", 1)])
def test_an_epoch_over_the_dataset_is_k_passes_over_a_split(split, passes):
    """epoch_over="dataset" gives each of K members on disjoint splits K passes of its split
    per epoch (BC's steps); members on all of D or on resamples of it are unaffected."""
    obs, acts = _sine_data(n=300)
    base = {"n_members": 3, "n_iterations": 2, "batch_size": 64, "hidden_sizes": (16,),
            "seed": 5, "split": split}
    over_d = BCND(BCNDConfig(epochs=2, epoch_over="dataset", **base), BOX1).fit(obs, acts)
    passes_of_dk = BCND(BCNDConfig(epochs=2 * passes, **base), BOX1).fit(obs, acts)
    assert torch.equal(over_d.params, passes_of_dk.params)
    steps = over_d.training_stats[0].member_grad_steps
    bc = BCND(BCNDConfig.bc_single(epochs=2, batch_size=64, hidden_sizes=(16,)), BOX1).fit(obs,
                                                                                         acts)
    per_member_bc = bc.training_stats[0].member_grad_steps
    assert steps == 3 * 2 * passes * math.ceil((300 if passes == 1 else 100) / 64)
    if split == "disjoint":  # 3 x ceil(100/64) = 6 steps per epoch against BC's ceil(300/64) = 5
        assert per_member_bc <= steps / 3 <= per_member_bc * 1.25


def test_bc_single_equals_plain_autograd_bc():
    """BC-Single reproduces a textbook autograd + torch.optim.Adam BC loop step for step."""
    obs, acts = _sine_data(n=300)
    cfg = BCNDConfig.bc_single(epochs=3, batch_size=64, hidden_sizes=(16, 16), seed=3)
    policy = BCND(cfg, BOX1).fit(obs, acts)

    # The same random protocol, written out: split draw, Glorot init per layer, epoch perms.
    gen = torch.Generator().manual_seed(3)
    torch.randperm(300, generator=gen)
    sizes = (1, 16, 16, 1)
    layers = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
        bound = math.sqrt(6.0 / (fan_in + fan_out))
        w = torch.rand((1, fan_in, fan_out), generator=gen).mul_(2 * bound).sub_(bound)[0]
        layers.append([w.requires_grad_(True), torch.zeros(fan_out, requires_grad=True)])
    log_std = torch.zeros(1, requires_grad=True)
    params = [p for layer in layers for p in layer] + [log_std]
    opt = torch.optim.Adam(params, lr=1e-4)
    x_all = torch.as_tensor(ObsStandardizer.fit(obs).apply(obs))
    a_all = torch.as_tensor(acts, dtype=torch.float32)
    for _ in range(3):
        order = torch.randperm(300, generator=gen)
        for start in range(0, 300, 64):
            idx = order[start : start + 64]
            h = x_all[idx]
            for i, (w, b) in enumerate(layers):
                h = h @ w + b
                if i < len(layers) - 1:
                    h = torch.tanh(h)
            loss = -torch.distributions.Normal(h, log_std.exp()).log_prob(a_all[idx]).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    expected = torch.cat([p.detach().reshape(-1) for p in params])
    torch.testing.assert_close(policy.params[0], expected, rtol=1e-4, atol=1e-6)


def test_fit_many_matches_separate_fits():
    # Sizes chosen so splits are uneven and, with batch 32, members take 3 or 2 steps an epoch.
    data = [_sine_data(n=193, seed=1), _sine_data(n=250, seed=2)]
    cfg = BCNDConfig(n_members=3, n_iterations=2, epochs=3, batch_size=32, hidden_sizes=(8,))
    seen: list[IterationStats] = []
    many = BCND(cfg, BOX1).fit_many(data, seeds=[7, 11], callback=seen.append)
    assert sorted((s.fit_index, s.iteration) for s in seen) == [(0, 1), (0, 2), (1, 1), (1, 2)]
    for policy, (obs, acts), seed in zip(many, data, [7, 11]):
        alone = BCND(cfg.replace(seed=seed), BOX1).fit(obs, acts)
        assert policy.config.seed == seed
        torch.testing.assert_close(policy.params, alone.params, rtol=1e-5, atol=1e-6)
        for s_many, s_alone in zip(policy.training_stats, alone.training_stats):
            assert s_many.grad_steps == s_alone.grad_steps
            assert s_many.ess == pytest.approx(s_alone.ess, rel=1e-4)
    # 193 pairs / 3 members = 65, 64, 64 -> 3, 2, 2 steps of 32 per epoch.
    assert many[0].training_stats[0].grad_steps == 3 * 3
    assert many[0].training_stats[0].member_grad_steps == 3 * (3 + 2 + 2)
    # Default seeds are config.seed + i.
    default = BCND(cfg.replace(n_iterations=1), BOX1).fit_many(data)
    assert [p.config.seed for p in default] == [0, 1]


@pytest.mark.parametrize("activation", ["tanh", "relu"])
@pytest.mark.parametrize("discrete", [False, True])
def test_scripted_epoch_equals_python_loop(activation, discrete, monkeypatch):
    """program="script" (one TorchScript call per epoch) and "eager" give identical fits."""
    import bcnd.trainer
    from bcnd import program

    compiled = program.scripted_epoch_shared()
    assert compiled is not None
    calls: list[int] = []

    def counted(*args):
        calls.append(1)
        return compiled(*args)

    monkeypatch.setattr(bcnd.trainer, "scripted_epoch_shared", lambda: counted)
    if discrete:
        rng = np.random.default_rng(3)
        obs, acts, space = rng.normal(size=(256, 2)), rng.integers(0, 3, 256), spaces.Discrete(3)
    else:
        (obs, acts), space = _sine_data(n=256), BOX1
    # 256 pairs / 2 members, batch 32: every member takes 4 steps, so the shared path runs.
    cfg = BCNDConfig(
        n_members=2, n_iterations=2, epochs=3, batch_size=32, hidden_sizes=(8, 8),
        activation=activation, learning_rate=1e-2,
    )  # fmt: skip
    scripted = BCND(cfg, space).fit(obs, acts)
    assert len(calls) == 2 * 3  # one scripted call per epoch of each iteration
    eager = BCND(cfg.replace(program="eager"), space).fit(obs, acts)
    assert len(calls) == 2 * 3
    assert torch.equal(scripted.params, eager.params)
    assert [s.loss for s in scripted.training_stats] == [s.loss for s in eager.training_stats]
    shorter = BCND(cfg.replace(epochs=2), space).fit(obs, acts)
    assert not torch.equal(scripted.params, shorter.params)  # equality is not vacuous


def test_program_falls_back_to_python_when_scripting_fails(monkeypatch):
    from bcnd import program

    def refuse(fn):
        raise RuntimeError("no TorchScript here")

    monkeypatch.setattr(program, "_SCRIPTED", {})
    monkeypatch.setattr(torch.jit, "script", refuse)
    obs, acts = _sine_data(n=128)
    cfg = BCNDConfig(n_members=2, n_iterations=1, epochs=2, batch_size=32, hidden_sizes=(8,))
    with pytest.warns(RuntimeWarning, match="no TorchScript here"):
        fallback = BCND(cfg, BOX1).fit(obs, acts)
    eager = BCND(cfg.replace(program="eager"), BOX1).fit(obs, acts)
    assert torch.equal(fallback.params, eager.params)


@pytest.mark.parametrize("flush", [True, False])
def test_fit_flushes_subnormals_only_while_it_runs(flush):
    from bcnd.subnormals import flushing_subnormals

    obs, acts = _sine_data(n=128)
    cfg = BCNDConfig(n_members=2, n_iterations=2, epochs=1, hidden_sizes=(8,))
    during: list[bool] = []
    BCND(cfg.replace(flush_denormals=flush), BOX1).fit(
        obs, acts, callback=lambda _: during.append(flushing_subnormals())
    )
    assert during == [flush, flush]
    assert not flushing_subnormals()


def test_trainer_weights_equal_policy_pair_weights():
    """Iteration 2's weight statistics are those of the iteration-1 ensemble's pair_weights."""
    obs, acts = _figure1_data(n=400)
    base = BCNDConfig(n_members=4, n_old_members=2, epochs=5, hidden_sizes=(8,), seed=4)
    first = BCND(base.replace(n_iterations=1), BOX1).fit(obs, acts)
    stats = BCND(base.replace(n_iterations=2), BOX1).fit(obs, acts).training_stats[1]
    w = first.pair_weights(obs, acts, n_old_members=2, weight_norm="eta")
    assert stats.weight_mean == pytest.approx(w.mean(), rel=1e-4)
    assert stats.weight_max == pytest.approx(w.max(), rel=1e-4)
    assert stats.ess == pytest.approx(w.sum() ** 2 / (w.size * (w**2).sum()), rel=1e-4)


@pytest.mark.parametrize("weight_norm", ["none", "batch_mean", "eta_lr"])
def test_weight_norm_variants_run(weight_norm):
    obs, acts = _figure1_data(n=400)
    cfg = BCNDConfig(
        n_members=2, n_iterations=2, epochs=5, hidden_sizes=(8,), weight_norm=weight_norm
    )
    policy = BCND(cfg, BOX1).fit(obs, acts)
    stats = policy.training_stats[1]
    assert math.isfinite(stats.loss) and 0.0 < stats.ess <= 1.0
    if weight_norm == "eta_lr":
        # eta_bar = K_old / sum_k density at own mean; iteration 1's std is near e^0 = 1.
        assert stats.lr_scale != 1.0 and 1.0 < stats.lr_scale < 4.0
    else:
        assert stats.lr_scale == 1.0


def test_eta_is_a_constant_rescale_for_gaussians():
    """With a state-independent std, eta is the same everywhere; under Adam the rescale is
    (almost) a no-op, so "eta" and "none" train to nearly the same Box policy."""
    obs, acts = _sine_data(n=400)
    cfg = BCNDConfig(n_members=2, n_iterations=2, epochs=5, hidden_sizes=(8,))
    p_eta = BCND(cfg, BOX1).fit(obs, acts)
    p_none = BCND(cfg.replace(weight_norm="none"), BOX1).fit(obs, acts)
    torch.testing.assert_close(p_eta.params, p_none.params, rtol=0, atol=1e-4)


def test_full_split_and_k_old():
    obs, acts = _figure1_data(n=300)
    cfg = BCNDConfig(n_members=3, n_iterations=2, epochs=2, split="full", n_old_members=1)
    policy = BCND(cfg, BOX1).fit(obs, acts)
    assert policy.n_members == 3
    # Every member walks all 300 pairs: ceil(300 / 128) = 3 steps per epoch.
    assert policy.training_stats[0].grad_steps == 2 * 3


def test_saved_policy_acts_like_trained(tmp_path):
    obs, acts = _sine_data(n=300)
    policy = BCND(BCNDConfig(n_members=2, n_iterations=2, epochs=2, hidden_sizes=(8,)), BOX1).fit(
        obs, acts
    )
    policy.save(tmp_path / "p.pt")
    again = EnsemblePolicy.load(tmp_path / "p.pt")
    np.testing.assert_array_equal(again.act(obs), policy.act(obs))
    assert again.total_grad_steps == policy.total_grad_steps


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_fit_runs():
    obs, acts = _figure1_data(n=300)
    cfg = BCNDConfig(n_members=2, n_iterations=2, epochs=2, hidden_sizes=(8,), device="cuda")
    policy = BCND(cfg, BOX1).fit(obs, acts)
    assert policy.device.type == "cuda"
    assert np.isfinite(policy.act(obs)).all()
    assert np.isfinite(policy.to("cpu").act(obs)).all()


def test_k_old_above_k_trains_k_old_members_and_returns_k():
    """Table 2's K=1, K_old=5: five members feed pi_old, the learner is one of them."""
    import gymnasium as gym

    from bcnd import BCND, BCNDConfig

    rng = np.random.default_rng(0)
    obs = rng.normal(size=(500, 2)).astype(np.float32)
    acts = np.clip(np.sin(obs[:, :1]) + 0.1 * rng.normal(size=(500, 1)), -1, 1).astype(np.float32)
    space = gym.spaces.Box(-1, 1, (1,), np.float32)
    cfg = BCNDConfig(n_members=1, n_old_members=5, n_iterations=2, epochs=2, seed=0)
    policy = BCND(cfg, action_space=space).fit(obs, acts)
    assert policy.n_members == 1
    # five members trained per iteration on disjoint splits of 100 pairs: 1 step per epoch each
    assert policy.training_stats[0].member_grad_steps == 5 * 2
    with pytest.raises(ValueError):
        BCND(cfg, action_space=space).fit(obs[:4], acts[:4])  # fewer pairs than max(K, K_old)


@pytest.mark.parametrize("changes", [
    {"n_members": 3, "n_iterations": 3},
    {"n_members": 3, "n_old_members": 1, "n_iterations": 3},
    {"n_members": 1, "n_old_members": 3, "n_iterations": 2},
    {"n_members": 3, "n_iterations": 3, "weight_norm": "none"},
    {"n_members": 2, "n_iterations": 2, "split": "full"},
    {"n_members": 3, "n_iterations": 1, "split": "bootstrap"},
    {"n_members": 3, "n_iterations": 2, "activation": "relu", "program": "eager"},
    {"n_members": 3, "n_iterations": 2, "epoch_over": "dataset"},
], ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_fast_trainer_equals_the_readable_algorithm(changes):
    """bcnd.trainer's batched program ends where bcnd.reference's plain loop ends."""
    from bcnd.reference import fit_reference

    obs, acts = _sine_data(n=400)
    cfg = BCNDConfig(epochs=3, batch_size=64, hidden_sizes=(16, 16), seed=5,
                     learning_rate=3e-3, flush_denormals=False, **changes)
    fast = BCND(cfg, BOX1).fit(obs, acts)
    ref = torch.stack([m.flat() for m in fit_reference(obs, acts, 1, True, cfg)])
    torch.testing.assert_close(fast.params, ref, rtol=1e-5, atol=1e-6)


def test_fast_trainer_equals_the_readable_algorithm_discrete():
    from bcnd.reference import fit_reference

    rng = np.random.default_rng(0)
    obs = rng.normal(size=(300, 3))
    acts = (obs[:, 0] > 0).astype(np.int64) + (rng.random(300) < 0.3)
    cfg = BCNDConfig(epochs=3, batch_size=32, hidden_sizes=(8,), seed=2, learning_rate=3e-3,
                     flush_denormals=False, n_members=3, n_iterations=3)
    fast = BCND(cfg, spaces.Discrete(3)).fit(obs, acts)
    ref = torch.stack([m.flat() for m in fit_reference(obs, acts, 3, False, cfg)])
    torch.testing.assert_close(fast.params, ref, rtol=1e-5, atol=1e-6)
