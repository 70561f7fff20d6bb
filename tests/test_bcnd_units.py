"""Unit tests of the bcnd building blocks: config, validation, gradients, Adam, weights, I/O."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from gymnasium import spaces

from bcnd import BCND, BCNDConfig, EnsemblePolicy, IterationStats
from bcnd.distributions import categorical_loss_grad, gaussian_loss_grad
from bcnd.networks import StackedMLP
from bcnd.optim import StackedAdam
from bcnd.preprocessing import ObsStandardizer
from bcnd.spaces import ActionSpec
from bcnd.weights import weight_summary

torch.set_num_threads(1)

BOX1 = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
BOX2 = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)


# -- config -----------------------------------------------------------------------------------


def test_config_defaults_are_the_papers():
    cfg = BCNDConfig()
    assert (cfg.n_members, cfg.n_iterations, cfg.k_old) == (5, 5, 5)
    assert cfg.hidden_sizes == (100, 100) and cfg.activation == "tanh"
    assert (cfg.learning_rate, cfg.batch_size, cfg.epochs) == (1e-4, 128, 500)
    assert (cfg.split, cfg.weight_norm, cfg.device) == ("disjoint", "eta", "cpu")
    assert cfg.init_log_std == 0.0 and cfg.standardize_obs is True
    assert cfg.program == "script" and cfg.flush_denormals is True


def test_config_round_trip_and_frozen():
    cfg = BCNDConfig(n_members=3, n_old_members=1, hidden_sizes=[32], weight_norm="eta_lr")
    assert cfg.hidden_sizes == (32,)
    assert BCNDConfig.from_dict(cfg.to_dict()) == cfg
    assert cfg.k_old == 1
    with pytest.raises(AttributeError):
        cfg.n_members = 2  # type: ignore[misc]
    with pytest.raises(ValueError, match="unknown BCNDConfig keys"):
        BCNDConfig.from_dict({**cfg.to_dict(), "bogus": 1})


def test_config_presets():
    single = BCNDConfig.bc_single(epochs=3)
    assert (single.n_members, single.n_iterations, single.split, single.epochs) == (1, 1, "full", 3)
    ens = BCNDConfig.bc_ensemble()
    assert (ens.n_members, ens.n_iterations, ens.split) == (5, 1, "full")


@pytest.mark.parametrize(
    "kwargs",
    [
        {"n_members": 0},
        {"n_iterations": 0},
        {"n_members": 2, "n_old_members": 0},
        {"hidden_sizes": (10, 0)},
        {"activation": "gelu"},
        {"learning_rate": 0.0},
        {"learning_rate": float("nan")},
        {"batch_size": 0},
        {"epochs": 1.5},
        {"split": "random"},
        {"weight_norm": "softmax"},
        {"adam_betas": (0.9, 1.0)},
        {"seed": -1},
        {"standardize_obs": 1},
        {"device": "not-a-device"},
        {"program": "jit"},
        {"flush_denormals": 1},
        {"n_members": True},
        {"acting": "median"},
        {"epoch_over": "member"},
    ],
)
def test_config_rejects_bad_values(kwargs):
    with pytest.raises(ValueError):
        BCNDConfig(**kwargs)


# -- gradients and optimiser --------------------------------------------------------------------


def _autograd_reference(net: StackedMLP, x, target, coef, is_box: bool) -> torch.Tensor:
    leaf = net.flat.detach().clone().requires_grad_(True)
    weights, biases, extra = net._views(leaf)
    h = x
    for i, (w, b) in enumerate(zip(weights, biases)):
        h = torch.baddbmm(b, h, w)
        if i < len(weights) - 1:
            h = torch.tanh(h) if net.activation == "tanh" else torch.relu(h)
    if is_box:
        dist = torch.distributions.Normal(h, torch.exp(extra))
        logp = dist.log_prob(target).sum(-1)
    else:
        logp = torch.log_softmax(h, -1).gather(-1, target).squeeze(-1)
    loss = -(coef.squeeze(-1) * logp).sum()
    loss.backward()
    return leaf.grad


@pytest.mark.parametrize("activation", ["tanh", "relu"])
@pytest.mark.parametrize("is_box", [True, False])
def test_manual_backward_matches_autograd(activation, is_box):
    gen = torch.Generator().manual_seed(0)
    e, b, sizes = 3, 7, (4, 6, 5, 3)
    net = StackedMLP(e, sizes, activation, extra_dim=3 if is_box else 0)
    net.init_xavier_([gen], e, 0.0)
    net.biases[0].normal_(generator=gen)
    if is_box:
        net.extra.uniform_(-1, 1, generator=gen)
    net.enable_grads()
    x = torch.randn(e, b, 4, generator=gen)
    coef = torch.rand(e, b, 1, generator=gen)
    if is_box:
        target = torch.randn(e, b, 3, generator=gen)
        hidden, out = net.forward_train(x)
        grad_out, loss = gaussian_loss_grad(
            out, net.extra, target, coef, coef.sum(1, keepdim=True), net.grad_extra, True
        )
        ref_logp = torch.distributions.Normal(out, torch.exp(net.extra)).log_prob(target).sum(-1)
    else:
        target = torch.randint(0, 3, (e, b, 1), generator=gen)
        hidden, out = net.forward_train(x)
        grad_out, loss = categorical_loss_grad(out, target, coef, True)
        ref_logp = torch.log_softmax(out, -1).gather(-1, target).squeeze(-1)
    ref_loss = -(coef.squeeze(-1) * ref_logp).sum(1)
    torch.testing.assert_close(loss, ref_loss, rtol=1e-5, atol=1e-5)
    net.backward(x, hidden, grad_out)
    expected = _autograd_reference(net, x, target, coef, is_box)
    torch.testing.assert_close(net.grad_flat, expected, rtol=1e-4, atol=1e-5)


def test_member_params_round_trip():
    gen = torch.Generator().manual_seed(1)
    net = StackedMLP(4, (3, 5, 2), "tanh", extra_dim=2)
    net.init_xavier_([gen, gen], 2, -0.5)
    rows = net.member_params()
    again = StackedMLP(4, (3, 5, 2), "tanh", extra_dim=2, params=rows)
    assert torch.equal(again.flat, net.flat)
    sub = net.select(torch.tensor([2, 0]))
    assert torch.equal(sub.member_params(), rows[[2, 0]])


def test_fused_and_tensor_adam_match_torch_adam():
    gen = torch.Generator().manual_seed(2)
    net = StackedMLP(3, (2, 4, 1), "tanh")
    net.init_xavier_([gen], 3, 0.0)
    net.enable_grads()
    start = net.flat.clone()
    ref = start.clone().requires_grad_(True)
    torch_adam = torch.optim.Adam([ref], lr=1e-2)
    fused = StackedAdam(net.flat, net.grad_flat, net.member_of_element(), (0.9, 0.999), 1e-8)
    p2 = start.clone()
    g2 = torch.zeros_like(p2)
    manual = StackedAdam(p2, g2, net.member_of_element(), (0.9, 0.999), 1e-8)
    p3 = start.clone()
    g3 = torch.zeros_like(p3)
    unfused = StackedAdam(p3, g3, net.member_of_element(), (0.9, 0.999), 1e-8)
    lr = torch.full((3,), 1e-2, dtype=torch.float64)
    for t in range(1, 6):
        grad = torch.randn(start.shape, generator=gen)
        ref.grad = grad.clone()
        torch_adam.step()
        net.grad_flat.copy_(grad)
        fused.shared_step(1e-2, t)
        g2.copy_(grad)
        sizes, bc2 = manual.member_scales(
            lr,
            torch.full((3,), t - 1.0, dtype=torch.float64),
            1,
            torch.ones(3, dtype=torch.float64),
        )
        manual.step(sizes[0], bc2[0])
        g3.copy_(grad)
        unfused.step(*unfused.scales(1e-2, t))  # the fallback when the fused op is missing
    torch.testing.assert_close(net.flat, ref.detach(), rtol=1e-6, atol=1e-7)
    torch.testing.assert_close(p2, ref.detach(), rtol=1e-6, atol=1e-7)
    assert torch.equal(p3, ref.detach())  # same operation order as torch's CPU Adam


def test_inactive_member_is_untouched_by_adam():
    net = StackedMLP(2, (2, 3, 1), "tanh")
    net.flat.normal_()
    net.enable_grads()
    opt = StackedAdam(net.flat, net.grad_flat, net.member_of_element(), (0.9, 0.999), 1e-8)
    before = net.member_params()
    net.grad_flat.normal_()
    opt.step(torch.full((2,), 0.1), torch.full((2,), 0.03), active=torch.tensor([True, False]))
    after = net.member_params()
    assert not torch.equal(after[0], before[0])
    assert torch.equal(after[1], before[1])
    assert torch.all(opt.exp_avg[net.member_of_element() == 1] == 0)


# -- weights --------------------------------------------------------------------------------


def _constant_gaussian_policy(means: np.ndarray, log_stds: np.ndarray,
                              acting: str = "ensemble") -> EnsemblePolicy:
    """Members with zero weights: member k outputs means[k] whatever the state."""
    k, a = means.shape
    cfg = BCNDConfig(n_members=k, hidden_sizes=(3,), acting=acting)
    net = StackedMLP(k, (2, 3, a), "tanh", extra_dim=a)
    net.biases[-1].copy_(torch.as_tensor(means, dtype=torch.float32)[:, None, :])
    net.extra.copy_(torch.as_tensor(log_stds, dtype=torch.float32)[:, None, :])
    spec = ActionSpec.from_space(spaces.Box(-5.0, 5.0, (a,)))
    std = ObsStandardizer(np.zeros(2), np.ones(2))
    return EnsemblePolicy(cfg, spec, std, net.member_params())


def test_gaussian_weights_match_numpy():
    means = np.array([[0.5, -0.2], [0.4, 0.0], [-0.9, 0.8]])
    log_stds = np.array([[-2.0, -1.5], [-1.0, -2.5], [0.0, -0.3]])
    policy = _constant_gaussian_policy(means, log_stds)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(50, 2))
    acts = rng.uniform(-1, 1, size=(50, 2))
    sig = np.exp(log_stds)
    dens = np.prod(
        np.exp(-0.5 * ((acts[None] - means[:, None]) / sig[:, None]) ** 2)
        / (math.sqrt(2 * math.pi) * sig[:, None]),
        axis=-1,
    )  # (K, n)
    modes = np.prod(1.0 / (math.sqrt(2 * math.pi) * sig), axis=-1)  # (K,)
    for k_old in (3, 2, 1):
        r = dens[:k_old].mean(0)
        eta = k_old / modes[:k_old].sum()
        np.testing.assert_allclose(policy.pair_weights(obs, acts, k_old, "none"), r, rtol=1e-4)
        np.testing.assert_allclose(policy.pair_weights(obs, acts, k_old, "eta"), r * eta, rtol=1e-4)
    np.testing.assert_allclose(policy.log_prob(obs, acts), np.log(dens.mean(0)), rtol=1e-5)
    # Narrow members: densities far above 1 stay finite and exact in log space.
    narrow = _constant_gaussian_policy(means, np.full_like(log_stds, -12.0))
    lp = narrow.log_prob(means[:1], means[:1].astype(np.float64))
    assert lp[0] == pytest.approx(24.0 - math.log(2 * math.pi) - math.log(3), abs=1e-3)


def test_discrete_weights_match_numpy():
    rng = np.random.default_rng(1)
    k, d, n_act = 3, 2, 4
    w = rng.normal(size=(k, d, n_act)) * 2
    b = rng.normal(size=(k, n_act))
    cfg = BCNDConfig(n_members=k, hidden_sizes=())
    net = StackedMLP(k, (d, n_act), "tanh")
    net.weights[0].copy_(torch.as_tensor(w, dtype=torch.float32))
    net.biases[0].copy_(torch.as_tensor(b, dtype=torch.float32)[:, None, :])
    spec = ActionSpec.from_space(spaces.Discrete(n_act, start=1))
    policy = EnsemblePolicy(
        cfg, spec, ObsStandardizer(np.zeros(d), np.ones(d)), net.member_params()
    )
    obs = rng.normal(size=(40, d))
    acts = rng.integers(1, n_act + 1, size=40)
    logits = np.einsum("nd,kda->kna", obs, w) + b[:, None, :]
    probs = np.exp(logits) / np.exp(logits).sum(-1, keepdims=True)
    p_a = probs[:, np.arange(40), acts - 1]
    r = p_a.mean(0)
    eta = k / probs.max(-1).sum(0)  # state-dependent for softmax members
    np.testing.assert_allclose(policy.pair_weights(obs, acts, None, "eta"), r * eta, rtol=1e-4)
    np.testing.assert_allclose(policy.log_prob(obs, acts), np.log(r), rtol=1e-4, atol=1e-6)
    avg = probs.mean(0).argmax(-1) + 1
    np.testing.assert_array_equal(policy.act(obs), avg)


def test_weight_summary():
    w = np.array([1.0, 2.0, 0.5, 0.0])
    mean, top, ess = weight_summary(np.log(np.where(w > 0, w, 1e-300)))
    assert mean == pytest.approx(w.mean()) and top == pytest.approx(2.0)
    assert ess == pytest.approx(w.sum() ** 2 / (4 * (w**2).sum()))
    assert weight_summary(np.full(5, 800.0))[2] == pytest.approx(1.0)  # no overflow


# -- validation -------------------------------------------------------------------------------


def _data(n=40, dim=2):
    rng = np.random.default_rng(0)
    return rng.normal(size=(n, 3)), rng.uniform(-1, 1, size=(n, dim))


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda o, a: (o[:-1], a), "rows"),
        (lambda o, a: (np.where(np.arange(o.size).reshape(o.shape) == 4, np.nan, o), a), "NaN"),
        (lambda o, a: (o, np.where(np.arange(a.size).reshape(a.shape) == 3, np.inf, a)), "NaN"),
        (lambda o, a: (o[:0], a[:0]), "empty"),
        (lambda o, a: (o[:3], a[:3]), "fewer than"),
        (lambda o, a: (o, a * 1.5), "outside"),
        (lambda o, a: (o[:, 0], a), "2-D"),
        (lambda o, a: (o[:, :, None], a), "2-D"),
        (lambda o, a: (o, a[:, :1]), "shape"),
        (lambda o, a: (o.astype(str), a), "numeric"),
    ],
)
def test_bad_box_inputs_raise(mutate, match):
    obs, acts = _data()
    obs, acts = mutate(obs, acts)
    with pytest.raises(ValueError, match=match):
        BCND(BCNDConfig(epochs=1, n_iterations=1), BOX2).fit(obs, acts)


@pytest.mark.parametrize(
    "acts, match",
    [
        (np.full(20, 1.5), "integers"),
        (np.full(20, 3), r"\[0, 2\]"),
        (np.full(20, -1), r"\[0, 2\]"),
        (np.zeros((20, 2)), "shape"),
    ],
)
def test_bad_discrete_inputs_raise(acts, match):
    obs = np.zeros((20, 2))
    with pytest.raises(ValueError, match=match):
        BCND(BCNDConfig(epochs=1, n_iterations=1), spaces.Discrete(3)).fit(obs, acts)


def test_bad_setup_raises():
    obs, acts = _data()
    with pytest.raises(ValueError, match="action_space is required"):
        BCND(BCNDConfig(epochs=1)).fit(obs, acts)
    with pytest.raises(ValueError, match="Box or Discrete"):
        BCND(BCNDConfig(epochs=1), spaces.MultiDiscrete([2, 2]))
    with pytest.raises(ValueError, match="observation widths"):
        BCND(BCNDConfig(epochs=1, n_iterations=1), BOX2).fit_many([(obs, acts), (obs[:, :2], acts)])
    with pytest.raises(ValueError, match="seeds"):
        BCND(BCNDConfig(epochs=1), BOX2).fit_many([(obs, acts)], seeds=[1, 2])
    with pytest.raises(ValueError, match="dataset 1"):
        BCND(BCNDConfig(epochs=1), BOX2).fit_many([(obs, acts), (obs, acts * 9)])


def test_box_bounds_tolerance_and_inf_bounds():
    obs, acts = _data(n=20, dim=1)
    acts = np.clip(acts, -1, 1)
    acts[0] = 1.0 + 1e-7  # float32 round-off of a bound must pass
    cfg = BCNDConfig(n_members=2, n_iterations=1, epochs=1, hidden_sizes=(4,))
    BCND(cfg, BOX1).fit(obs, acts)
    unbounded = spaces.Box(-np.inf, np.inf, (1,))
    policy = BCND(cfg, unbounded).fit(obs, acts * 50)
    assert np.isfinite(policy.act(obs)).all()


# -- policy I/O -------------------------------------------------------------------------------


def test_save_load_round_trip(tmp_path):
    obs, acts = _data(n=64)
    cfg = BCNDConfig(n_members=3, n_iterations=2, epochs=2, hidden_sizes=(8,), batch_size=16)
    policy = BCND(cfg, BOX2).fit(obs, acts)
    path = tmp_path / "policy.pt"
    policy.save(path)
    assert [p.name for p in tmp_path.iterdir()] == ["policy.pt"]
    loaded = EnsemblePolicy.load(path)
    np.testing.assert_array_equal(loaded.act(obs), policy.act(obs))
    np.testing.assert_array_equal(
        loaded.act(obs, deterministic=False, rng=np.random.default_rng(3)),
        policy.act(obs, deterministic=False, rng=np.random.default_rng(3)),
    )
    np.testing.assert_array_equal(loaded.log_prob(obs, acts), policy.log_prob(obs, acts))
    assert loaded.config == policy.config
    assert loaded.training_stats == policy.training_stats
    assert isinstance(loaded.training_stats[0], IterationStats)
    assert loaded.action_space == policy.action_space
    np.testing.assert_array_equal(loaded.standardizer.mean, policy.standardizer.mean)
    assert loaded.act(obs[0]).shape == (2,)
    with pytest.raises(ValueError, match="features"):
        loaded.act(np.zeros((2, 5)))
    with pytest.raises(ValueError, match="NaN"):
        loaded.act(np.full((1, 3), np.nan))


def test_stochastic_act_samples_the_mixture():
    policy = _constant_gaussian_policy(np.array([[-0.5], [0.5]]), np.array([[-4.0], [-4.0]]))
    obs = np.zeros((4000, 2))
    a = policy.act(obs, deterministic=False, rng=np.random.default_rng(0))[:, 0]
    assert abs((a > 0).mean() - 0.5) < 0.05  # half from each member
    assert np.all(np.abs(np.abs(a) - 0.5) < 0.2)
    assert policy.act(obs[:1])[0, 0] == pytest.approx(0.0, abs=1e-6)  # mean of the means
    clipped = _constant_gaussian_policy(np.array([[9.0]]), np.array([[0.0]]))
    assert clipped.act(obs[:3]).max() == pytest.approx(5.0)  # clipped to the Box bound


def test_first_member_acting_uses_member_one_alone_and_weights_still_use_all():
    means, log_stds = np.array([[-0.5], [0.5]]), np.array([[-4.0], [-4.0]])
    first = _constant_gaussian_policy(means, log_stds, acting="first_member")
    both = _constant_gaussian_policy(means, log_stds)
    obs = np.zeros((4000, 2))
    assert first.act(obs[:1])[0, 0] == pytest.approx(-0.5, abs=1e-6)  # its mean, not 0
    a = first.act(obs, deterministic=False, rng=np.random.default_rng(0))[:, 0]
    assert np.all(np.abs(a + 0.5) < 0.2)  # every sample from member 1
    assert first.to("cpu").act(obs[:1])[0, 0] == pytest.approx(-0.5, abs=1e-6)
    acts = np.array([[0.5], [-0.5]])
    np.testing.assert_allclose(first.log_prob(obs[:2], acts), both.log_prob(obs[:2], acts))
    with pytest.raises(ValueError, match="acting"):
        BCNDConfig(acting="member_0")


# -- subnormals ---------------------------------------------------------------------------------


def test_subnormals_flushed_sets_and_restores_the_mode():
    from bcnd.subnormals import flushing_subnormals, subnormals_flushed

    tiny = torch.tensor([2.0**-130])  # subnormal in float32
    assert not flushing_subnormals() and float(tiny * 1.0) > 0.0
    with subnormals_flushed(True):
        assert flushing_subnormals() and float(tiny * 1.0) == 0.0
    assert not flushing_subnormals()
    with subnormals_flushed(False):
        assert not flushing_subnormals()
    torch.set_flush_denormal(True)
    try:
        with subnormals_flushed(True):
            pass
        assert flushing_subnormals()  # a mode the caller set is left as it was
    finally:
        torch.set_flush_denormal(False)
