"""Algorithm 1 of Sasaki & Yamashina (2021) as one batched tensor program.

The K members of a fit, and the members of several independent fits (``fit_many``), train in
lockstep as one stacked ensemble of E = G*K MLPs: each minibatch step is a few ``baddbmm``/``bmm``
calls over all E members plus one fused Adam update. Members are nonetheless independent: every
gradient and every optimiser state is per member, and each fit's randomness (split,
initialisation, minibatch order) comes from its own generator, so a fit does not depend on the
other fits it is batched with.

Schedule of one epoch: each member shuffles its own split (``torch.randperm`` on the device,
from its fit's generator) and walks it in minibatches of ``batch_size``; the last minibatch may
be short. Splits of different sizes are padded to the longest one; padding carries zero weight,
and a member whose split has run out of minibatches sits out the remaining lockstep step(s) of
the epoch (its parameters and Adam moments stay unchanged), so each member makes exactly one
pass per epoch.
The inner loop makes no host synchronisation; statistics are read once per iteration. An
epoch's steps run as one TorchScript call on CPU (:mod:`bcnd.program`) when all members share
the learning rate and step count and the fused Adam is available, and a CPU fit runs with
float32 subnormals flushed to zero (:mod:`bcnd.subnormals`). Both are speed measures: the first
changes no number, the second only values below float32's normal range and what is computed
from them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from bcnd.config import BCNDConfig
from bcnd.networks import StackedMLP
from bcnd.optim import StackedAdam
from bcnd.policy import EnsemblePolicy
from bcnd.preprocessing import ObsStandardizer
from bcnd.program import (
    AdamState,
    Ensemble,
    EpochBatches,
    epoch_shared,
    scripted_epoch_shared,
    train_step,
)
from bcnd.spaces import ActionSpec
from bcnd.stats import IterationStats
from bcnd.subnormals import subnormals_flushed
from bcnd.validation import check_dataset
from bcnd.weights import log_pair_weights, member_log_terms, weight_summary

Callback = Callable[[IterationStats], None]
#: called after each iteration with its 1-based index and the fits' current ensembles
PolicyCallback = Callable[[int, list[EnsemblePolicy]], None]


class BCND:
    """Behavioral Cloning from Noisy Demonstrations.

    The action space can be given here or to :meth:`fit`/:meth:`fit_many` (which takes
    precedence); one of the two is required. Example::

        policy = BCND(BCNDConfig(epochs=100), action_space=env.action_space).fit(obs, acts)
        action = policy.act(obs[:1])

    The library does not change torch's thread count; call ``torch.set_num_threads`` yourself.
    """

    def __init__(
        self,
        config: BCNDConfig | None = None,
        action_space: spaces.Box | spaces.Discrete | None = None,
    ) -> None:
        """Store the configuration (default: the paper's settings) and the action space."""
        self.config = BCNDConfig() if config is None else config
        if not isinstance(self.config, BCNDConfig):
            raise ValueError(f"config must be a BCNDConfig, got {type(self.config).__name__}")
        self.action_space = action_space
        if action_space is not None:
            ActionSpec.from_space(action_space)

    def fit(
        self,
        obs: Any,
        acts: Any,
        *,
        action_space: spaces.Box | spaces.Discrete | None = None,
        callback: Callback | None = None,
    ) -> EnsemblePolicy:
        """Train on one demonstration set with ``config.seed``.

        Args:
            obs: observations, shape (N, obs_dim).
            acts: actions, (N, A) for Box (or (N,) if A == 1), (N,) integers for Discrete.
            action_space: overrides the constructor's action space.
            callback: called with the :class:`IterationStats` after each iteration.

        Returns:
            The trained ensemble; its ``training_stats`` hold one entry per iteration.
        """
        return self.fit_many(
            [(obs, acts)], seeds=[self.config.seed], action_space=action_space, callback=callback
        )[0]

    def fit_many(
        self,
        datasets: Sequence[tuple[Any, Any]],
        *,
        seeds: Sequence[int] | None = None,
        action_space: spaces.Box | spaces.Discrete | None = None,
        callback: Callback | None = None,
        on_policies: PolicyCallback | None = None,
    ) -> list[EnsemblePolicy]:
        """Train several independent fits as one batched program.

        Fit i uses seed ``seeds[i]`` (default ``config.seed + i``) and gives the same policy as
        ``BCND(config.replace(seed=seeds[i])).fit(*datasets[i])``: every random draw of a fit
        comes from its own generator in the same order. On CPU the results are bit-identical
        when all members of the batch take the same number of steps per epoch; when split
        sizes straddle a minibatch boundary the batch uses the per-member Adam path, whose
        different operation order changes the last bits (about 1e-10 here). Datasets must share
        the observation width and the action space; their sizes may differ.

        Args:
            datasets: (obs, acts) pairs, shaped as for :meth:`fit`.
            seeds: one seed per dataset.
            action_space: overrides the constructor's action space.
            callback: called after each iteration once per fit, with ``fit_index`` set.
            on_policies: called after each iteration with its index and one
                :class:`EnsemblePolicy` per fit (copies of the members as they stand), e.g.
                to score every iteration; it must not touch torch's global generator state
                if the caller needs bit-identical fits (the fits' own draws never use it).

        Returns:
            One :class:`EnsemblePolicy` per dataset, in order.
        """
        cfg = self.config
        space = action_space if action_space is not None else self.action_space
        if space is None:
            raise ValueError("an action_space is required: pass it to BCND(...) or to fit(...)")
        spec = ActionSpec.from_space(space)
        datasets = list(datasets)
        if not datasets:
            raise ValueError("datasets is empty")
        if seeds is None:
            seeds = [cfg.seed + i for i in range(len(datasets))]
        seeds = [int(s) for s in seeds]
        if len(seeds) != len(datasets):
            raise ValueError(f"got {len(seeds)} seeds for {len(datasets)} datasets")
        for s in seeds:
            if not 0 <= s < 2**63:
                raise ValueError(f"seeds must be integers in [0, 2**63), got {s}")
        min_pairs = cfg.n_trained if cfg.split == "disjoint" else 1
        checked = [
            check_dataset(o, a, spec, min_pairs, what=f"dataset {i}" if len(datasets) > 1 else "")
            for i, (o, a) in enumerate(datasets)
        ]
        widths = {o.shape[1] for o, _ in checked}
        if len(widths) != 1:
            raise ValueError(f"datasets have different observation widths: {sorted(widths)}")
        device = _resolve_device(cfg.device)
        program = _BatchedProgram(cfg, spec, checked, seeds, device)
        flush = cfg.flush_denormals and device.type == "cpu"
        with torch.no_grad(), subnormals_flushed(flush):
            return program.run(callback, on_policies)


def _resolve_device(name: str) -> torch.device:
    device = torch.device(name)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device {name!r} requested but CUDA is not available")
    return device


class _BatchedProgram:
    """State of G fits x K members trained in lockstep."""

    def __init__(
        self,
        cfg: BCNDConfig,
        spec: ActionSpec,
        data: list[tuple[np.ndarray, np.ndarray]],
        seeds: list[int],
        device: torch.device,
    ) -> None:
        self.cfg, self.spec, self.seeds, self.device = cfg, spec, seeds, device
        self.n_fits = g_count = len(data)
        self.k = k = cfg.n_trained  # members trained per fit; the policy keeps the first K
        self.n_models = e_count = g_count * k
        self.obs_dim = data[0][0].shape[1]
        self.n_pairs = [o.shape[0] for o, _ in data]
        self.n_pad = n_pad = max(self.n_pairs)

        # Fits are stored padded to the longest one: row (g, i) of the flat arrays is g*n_pad + i.
        self.standardizers = [ObsStandardizer.fit(o, cfg.standardize_obs) for o, _ in data]
        obs = np.zeros((g_count, n_pad, self.obs_dim), dtype=np.float32)
        if spec.is_box:
            acts = np.zeros((g_count, n_pad, spec.dim), dtype=np.float32)
        else:
            acts = np.zeros((g_count, n_pad), dtype=np.int64)
        for g, ((o, a), std) in enumerate(zip(data, self.standardizers)):
            obs[g, : o.shape[0]] = std.apply(o)
            acts[g, : o.shape[0]] = a
        self.obs = torch.as_tensor(obs, device=device)
        self.acts = torch.as_tensor(acts, device=device)
        # One packed row per pair, [obs | action | weight], so an epoch's shuffle is a single
        # gather of whole rows (Discrete indices are small integers, exact as float32).
        act_cols = self.acts.view(g_count * n_pad, -1).float()
        self.table = torch.cat(
            [
                self.obs.view(g_count * n_pad, self.obs_dim),
                act_cols,
                torch.ones(g_count * n_pad, 1, device=device),
            ],
            dim=1,
        )
        self.act_cols = act_cols.shape[1]
        self.row_valid = torch.as_tensor(
            np.arange(n_pad)[None, :] < np.asarray(self.n_pairs)[:, None], device=device
        )

        self.generators = [torch.Generator(device=device).manual_seed(s) for s in seeds]
        self._build_splits()

        self.lr_host = np.full(e_count, cfg.learning_rate)
        self.net = StackedMLP(
            e_count,
            (self.obs_dim, *cfg.hidden_sizes, spec.dim),
            cfg.activation,
            extra_dim=spec.dim if spec.is_box else 0,
            device=device,
        )
        self.net.enable_grads()
        self.opt = StackedAdam(
            self.net.flat,
            self.net.grad_flat,
            self.net.member_of_element(),
            cfg.adam_betas,
            cfg.adam_eps,
        )

    def _build_splits(self) -> None:
        """Algorithm 1 line 3: a seeded permutation of each fit's D cut into K parts."""
        cfg, k, b = self.cfg, self.k, self.cfg.batch_size
        parts: list[torch.Tensor] = []
        for g, (n, gen) in enumerate(zip(self.n_pairs, self.generators)):
            # Drawn in both modes so "disjoint" with K=1 and "full" share one random stream.
            perm = torch.randperm(n, generator=gen, device=self.device)
            if cfg.split == "disjoint":
                # Sorted within a part so the member's data order depends only on its set.
                fit_parts = [p.sort().values for p in torch.tensor_split(perm, k)]
            elif cfg.split == "bootstrap":
                fit_parts = [torch.randint(n, (n,), generator=gen, device=self.device).sort().values
                             for _ in range(k)]
            else:
                fit_parts = [torch.arange(n, device=self.device)] * k
            parts.extend(p + g * self.n_pad for p in fit_parts)
        sizes = [int(p.numel()) for p in parts]
        self.split_sizes = sizes
        self.n_steps = s_count = math.ceil(max(sizes) / b)
        length = s_count * b
        e_count = self.n_models
        self.member_index = torch.empty((e_count, length), dtype=torch.int64, device=self.device)
        for e, p in enumerate(parts):
            # Padding points at a real row of the same fit; its weight is zero.
            self.member_index[e].fill_((e // k) * self.n_pad)
            self.member_index[e, : p.numel()] = p
        sizes_np = np.asarray(sizes)
        positions = np.arange(length)
        valid = positions[None, :] < sizes_np[:, None]
        chunk_start = (positions // b) * b
        counts = np.clip(sizes_np[:, None] - chunk_start[None, :], 0, b)
        scale = np.where(valid, 1.0 / np.maximum(counts, 1), 0.0)
        self.pos_valid = torch.as_tensor(valid, device=self.device)
        self.pos_scale = torch.as_tensor(scale, dtype=torch.float32, device=self.device)
        steps = -(-sizes_np // b)
        self.member_steps = steps
        self.member_steps_t = torch.as_tensor(steps, dtype=torch.float64, device=self.device)
        active = np.arange(s_count)[:, None] < steps[None, :]
        self.active = torch.as_tensor(active, device=self.device)
        self.step_needs_mask = [not bool(row.all()) for row in active]
        self.positions = torch.arange(length, device=self.device).expand(e_count, length)

    # -- the outer loop -------------------------------------------------------------------------

    def run(
        self, callback: Callback | None, on_policies: PolicyCallback | None = None
    ) -> list[EnsemblePolicy]:
        """Algorithm 1's outer loop for all fits; returns one policy per fit."""
        cfg = self.cfg
        history: list[list[IterationStats]] = [[] for _ in range(self.n_fits)]
        for it in range(cfg.n_iterations):
            start = time.perf_counter()
            if it == 0:
                summaries = [(1.0, 1.0, 1.0)] * self.n_fits
                lr_scales = [1.0] * self.n_fits
            else:
                summaries, lr_scales = self._reweight()
            self.net.init_xavier_(self.generators, self.k, cfg.init_log_std)
            self.opt.reset()
            loss_sum = self._train_iteration()
            member_loss = (loss_sum.double().cpu().numpy()) / self.member_steps
            wall = time.perf_counter() - start
            for g in range(self.n_fits):
                rows = slice(g * self.k, (g + 1) * self.k)
                steps = self.member_steps[rows] * cfg.passes
                stats = IterationStats(
                    iteration=it + 1,
                    loss=float(member_loss[rows].mean()),
                    weight_mean=summaries[g][0],
                    weight_max=summaries[g][1],
                    ess=summaries[g][2],
                    wall_s=wall,
                    grad_steps=int(steps.max()),
                    member_grad_steps=int(steps.sum()),
                    fit_index=g,
                    lr_scale=lr_scales[g],
                )
                history[g].append(stats)
                if callback is not None:
                    callback(stats)
            if on_policies is not None:
                on_policies(it + 1, self._policies(history))
        return self._policies(history)

    def _policies(self, history: list[list[IterationStats]]) -> list[EnsemblePolicy]:
        """One policy per fit from the members' current parameters (copied)."""
        cfg = self.cfg
        member_params = self.net.member_params()
        return [
            EnsemblePolicy(
                cfg.replace(seed=self.seeds[g]),
                self.spec,
                self.standardizers[g],
                member_params[g * self.k : g * self.k + cfg.n_members].clone(),
                list(history[g]),
            )
            for g in range(self.n_fits)
        ]

    def _reweight(self) -> tuple[list[tuple[float, float, float]], list[float]]:
        """Algorithm 1 line 14: score all of D once with the frozen old members (first K_old)."""
        cfg = self.cfg
        k_old, g_count, n_pad = cfg.k_old, self.n_fits, self.n_pad
        old_index = torch.tensor(
            [g * self.k + j for g in range(g_count) for j in range(k_old)], device=self.device
        )
        old = self.net.select(old_index)
        chunk = max(1, cfg.eval_batch_size)
        log_probs, log_modes = [], []
        for c0 in range(0, n_pad, chunk):
            rows = slice(c0, min(c0 + chunk, n_pad))
            # Each old member scores its own fit's pairs: repeat fit rows K_old times.
            x = self.obs[:, rows].repeat_interleave(k_old, dim=0)
            a = self.acts[:, rows].repeat_interleave(k_old, dim=0)
            lp, lm = member_log_terms(old, self.spec.is_box, x, a, chunk)
            log_probs.append(lp)
            log_modes.append(lm)
        lp = torch.cat(log_probs, dim=1).view(g_count, k_old, n_pad)
        lm = torch.cat(log_modes, dim=1).view(g_count, k_old, n_pad)
        log_w, log_e = log_pair_weights(lp, lm, cfg.weight_norm, dim=1)
        log_w = log_w.masked_fill(~self.row_valid, -math.inf)
        log_w_host = log_w.double().cpu().numpy()
        summaries = [weight_summary(log_w_host[g, : self.n_pairs[g]]) for g in range(g_count)]
        lr_scales = [1.0] * g_count
        if cfg.weight_norm == "batch_mean":
            # The minibatch division cancels any per-fit constant: shift for float32 range.
            top = log_w.amax(dim=1, keepdim=True)
            weights = torch.exp(log_w - top)
        else:
            weights = torch.exp(log_w)
            if cfg.weight_norm in ("none", "eta_lr") and not bool(torch.isfinite(weights).all()):
                raise FloatingPointError(
                    f"raw mixture densities overflow float32 with weight_norm="
                    f"{cfg.weight_norm!r}; use weight_norm='eta' or 'batch_mean'"
                )
        if cfg.weight_norm == "eta_lr":
            eta_host = np.exp(log_e.double().cpu().numpy())
            lr_scales = [float(eta_host[g, : self.n_pairs[g]].mean()) for g in range(g_count)]
            self.lr_host = cfg.learning_rate * np.repeat(np.asarray(lr_scales), self.k)
        self.table[:, -1] = weights.reshape(-1).float()
        return summaries, lr_scales

    def _epoch_batches(
        self,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Shuffle every member's split; returns (S, E, B, ...) obs, acts, coef, coef sums."""
        e_count, s_count, b = self.n_models, self.n_steps, self.cfg.batch_size
        length = s_count * b
        # Padding positions keep their place (the identity), so they stay at the end.
        perm = self.positions.clone()
        for e, size in enumerate(self.split_sizes):
            gen = self.generators[e // self.k]
            perm[e, :size] = torch.randperm(size, generator=gen, device=self.device)
        idx = self.member_index.gather(1, perm).view(-1)

        def lockstep(t: torch.Tensor) -> torch.Tensor:
            return t.view(e_count, s_count, b, *t.shape[2:]).transpose(0, 1).contiguous()

        rows = self.table.index_select(0, idx).view(e_count, length, -1)
        w = rows[:, :, -1]
        if self.cfg.weight_norm == "batch_mean":
            w = (w * self.pos_valid).view(e_count, s_count, b)
            coef = (w / w.sum(-1, keepdim=True).clamp_min(1e-30)).view(e_count, length)
        else:
            coef = w * self.pos_scale
        rows[:, :, -1] = coef
        packed = lockstep(rows)
        d = self.obs_dim
        obs = packed[..., :d]
        acts = packed[..., d : d + self.act_cols]
        if not self.spec.is_box:
            acts = acts.long()
        coef = packed[..., -1:]
        return obs, acts, coef, coef.sum(2, keepdim=True)

    def _train_iteration(self) -> torch.Tensor:
        """``cfg.passes`` passes of each member over its split; returns last-pass loss sums (E,)."""
        cfg, net, opt = self.cfg, self.net, self.opt
        loss_sum = torch.zeros(self.n_models, device=self.device)
        steps_before = torch.zeros(self.n_models, dtype=torch.float64, device=self.device)
        lr = torch.as_tensor(self.lr_host, dtype=torch.float64, device=self.device)
        # One shared lr and step count: host floats, no per-member tensors in the inner loop.
        shared = len(set(self.member_steps.tolist())) == 1 and len(set(self.lr_host)) == 1
        tanh = cfg.activation == "tanh"
        # The whole epoch as one function when every member steps alike with the fused Adam:
        # compiled by TorchScript on CPU, where this torch build runs it without fusing ops
        # (so results stay identical); run as plain Python otherwise (CUDA is untested here).
        epoch_fn: Callable[..., None] | None = None
        adam_lists: tuple[list[torch.Tensor], ...] = ()
        if shared and opt.has_fused:
            epoch_fn = epoch_shared
            if cfg.program == "script" and self.device.type == "cpu":
                epoch_fn = scripted_epoch_shared() or epoch_shared
            adam_lists = opt.fused_lists()
        ensemble = Ensemble(net.weights, net.biases, net.grad_weights, net.grad_biases,
                            net.extra, net.grad_extra)
        for epoch in range(cfg.passes):
            batches = self._epoch_batches()
            track = epoch == cfg.passes - 1
            if epoch_fn is not None:
                epoch_fn(EpochBatches(*batches), ensemble,
                         AdamState(*adam_lists, float(self.lr_host[0]), opt.beta1, opt.beta2,
                                   opt.eps), tanh, track, loss_sum)
            else:
                step_scales = None
                if not shared:
                    step_scales = opt.member_scales(
                        lr, steps_before, self.n_steps, self.member_steps_t
                    )
                self._python_epoch(batches, epoch, step_scales, tanh, track, loss_sum)
            steps_before += self.member_steps_t
        return loss_sum

    def _python_epoch(
        self,
        batches: tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor],
        epoch: int,
        step_scales: tuple[torch.Tensor, torch.Tensor] | None,
        tanh: bool,
        track: bool,
        loss_sum: torch.Tensor,
    ) -> None:
        """One epoch's steps from Python without :func:`epoch_shared`.

        For members with different step counts or learning rates (``step_scales`` holds their
        per-member Adam factors) and for devices without the fused Adam (``step_scales`` None).
        """
        net, opt = self.net, self.opt
        obs, acts, coef, coef_sum = batches
        for s in range(self.n_steps):
            loss = train_step(
                obs[s], acts[s], coef[s], coef_sum[s],
                net.weights, net.biases, net.grad_weights, net.grad_biases,
                net.extra, net.grad_extra, tanh, track,
            )  # fmt: skip
            if step_scales is None:
                opt.shared_step(float(self.lr_host[0]), epoch * self.n_steps + s + 1)
            else:
                active = self.active[s] if self.step_needs_mask[s] else None
                opt.step(step_scales[0][s], step_scales[1][s], active)
            if loss is not None:
                loss_sum.add_(loss)
