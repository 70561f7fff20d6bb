"""The settings of a BCND fit, with the paper's defaults (Sasaki & Yamashina, ICLR 2021, App. A.5).

Names map to the paper as follows: ``n_members`` is K, ``n_iterations`` is M, ``n_old_members``
is K_old (Table 2), ``epochs`` is the number of passes over a member's own split per iteration.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import torch

SPLITS = ("disjoint", "full", "bootstrap")
WEIGHT_NORMS = ("eta", "none", "batch_mean", "eta_lr")
ACTIVATIONS = ("tanh", "relu")
PROGRAMS = ("script", "eager")
ACTINGS = ("ensemble", "first_member")
EPOCH_OVERS = ("split", "dataset")


@dataclass(frozen=True)
class BCNDConfig:
    """Hyper-parameters of Behavioral Cloning from Noisy Demonstrations (Algorithm 1).

    Attributes:
        n_members: K, the number of policies in the ensemble.
        n_iterations: M, the number of outer iterations of Algorithm 1. Iteration 1 is plain
            BC (R(s,a) = 1); every later one re-initialises the members and weights each pair by
            the previous ensemble's mixture density.
        n_old_members: K_old, how many of the previous iteration's members (the first K_old)
            form the old policy pi_old used as R(s,a). ``None`` means K (the paper's default).
            K_old may exceed K (Table 2); see :attr:`n_trained` for how that is read.
        hidden_sizes: widths of the hidden layers (paper: two layers of 100 units).
        activation: hidden non-linearity, ``"tanh"`` (paper) or ``"relu"``.
        init_log_std: initial value of each Box member's trainable, state-independent log
            standard deviation vector (0.0: unit std, a broad start for actions in [-1, 1]).
        learning_rate: Adam's base learning rate (paper: 1e-4; see ``weight_norm="eta_lr"``).
        adam_betas: Adam's (beta1, beta2); the paper uses Adam's defaults.
        adam_eps: Adam's epsilon.
        batch_size: minibatch size (paper: 128).
        epochs: passes over each member's own split per iteration (paper: 500). An epoch is
            one shuffled pass in minibatches of ``batch_size``; the last minibatch may be short.
            See ``epoch_over`` for the other reading of the paper's "500 epochs".
        epoch_over: what one epoch covers for members on disjoint splits (Algorithm 1 samples
            each member's minibatches from its split D^k and leaves their number L open):

            * ``"split"`` (default): one pass over D^k, so with K splits a member takes 1/K of
              BC-Single's steps and a fit costs M x BC.
            * ``"dataset"``: as many pairs as D holds, i.e. K_split shuffled passes over D^k
              per epoch (K_split = :attr:`n_trained`), so every member takes BC-Single's steps
              (up to the short last minibatches) and the fit costs K x M x BC, the cost that
              section 5.4 states. Identical to ``epochs`` x K_split with ``"split"``.

            Members on ``"full"`` or ``"bootstrap"`` data already see |D| pairs per pass, so
            the two readings coincide for them.
        split: ``"disjoint"`` splits D into K disjoint sets, one per member (Algorithm 1, line
            3); ``"full"`` trains every member on all of D (BC-Ensemble, BC-Single);
            ``"bootstrap"`` gives each member its own resample of D with replacement, |D|
            pairs (a reading of what makes the paper's BC-Ensemble differ from BC-Single).
        weight_norm: how the per-pair weight R(s,a) = pi_old(a|s) is scaled (App. A.5's eta):

            * ``"eta"`` (default): per-state normalisation w(s,a) = pi_old(a|s) * eta(s) with
              eta(s) = K_old / sum_k pi_old^k(mu_old^k(s)|s), i.e. the mixture density relative
              to the old members' densities at their own modes (Discrete: the probability of
              each member's argmax action). Since no member's density exceeds its density at
              its own mode, these weights lie in [0, 1], 1 meaning every old member's mode.
            * ``"none"``: w = pi_old(a|s), the raw mixture density.
            * ``"batch_mean"``: w = pi_old(a|s) divided by its minibatch mean.
            * ``"eta_lr"``: the literal reading of A.5: w = pi_old(a|s) and Adam's learning rate
              is eta_bar * learning_rate, eta_bar = eta(s) averaged over the dataset's states.

            Under Adam a constant rescale of the loss is nearly a no-op (Adam's update is
            invariant to the gradient's scale, up to ``adam_eps``), which is why these readings
            differ: ``"eta"`` and ``"none"`` differ only across states, ``"eta_lr"`` changes the
            step size itself. With a state-independent std, eta is the same for every state of
            a Gaussian ensemble, so ``"eta"`` and ``"none"`` train alike for Box actions unless
            raw densities are small enough for ``adam_eps`` to matter.
        standardize_obs: standardise observations by the fit's dataset mean and std (features
            with std below 1e-6 are only centred). The paper is silent on input preprocessing;
            this is an interpretation, on by default.
        eval_batch_size: rows per forward pass when the old ensemble scores all of D.
        seed: base seed. Split, initialisation and minibatch order all derive from it.
        device: torch device string, e.g. ``"cpu"`` or ``"cuda"``/``"cuda:0"``.
        program: how the minibatch steps run, which changes speed and never results:
            ``"script"`` (default) runs each epoch's steps as one TorchScript call on CPU when
            every member shares the learning rate and step count and the fused Adam is
            available (see :mod:`bcnd.program`); ``"eager"`` runs the same function as plain
            Python. The tests check that both give identical parameters.
        flush_denormals: treat float32 subnormals (below 1.2e-38) as zero while a CPU fit runs,
            callbacks included (see :mod:`bcnd.subnormals`). Reweighted iterations give some
            pairs weights in that range, and x86 computes with them several times slower (149 s
            against 35-50 s for one paper-scale iteration). Only values below float32's normal
            range, and what is computed from them, change; ``False`` keeps IEEE subnormals.
            The mode is set on the calling thread: with several torch threads, the workers keep
            theirs and the speed-up is partial.
        acting: which policy :meth:`EnsemblePolicy.act` acts with (the paper is silent):
            ``"ensemble"`` (default) the mixture pi_theta = (1/K) sum_k pi_theta^k, i.e. the
            mean of the members' means (argmax of their averaged probabilities) when acting
            deterministically and a sample of the mixture otherwise; ``"first_member"`` member
            1 alone (its mean, or a sample of it). Training, ``log_prob`` and ``pair_weights``
            always use every member.
    """

    n_members: int = 5
    n_iterations: int = 5
    n_old_members: int | None = None
    hidden_sizes: tuple[int, ...] = (100, 100)
    activation: str = "tanh"
    init_log_std: float = 0.0
    learning_rate: float = 1e-4
    adam_betas: tuple[float, float] = (0.9, 0.999)
    adam_eps: float = 1e-8
    batch_size: int = 128
    epochs: int = 500
    split: str = "disjoint"
    weight_norm: str = "eta"
    standardize_obs: bool = True
    eval_batch_size: int = 16384
    seed: int = 0
    device: str = field(default="cpu")
    program: str = "script"
    flush_denormals: bool = True
    acting: str = "ensemble"
    epoch_over: str = "split"

    def __post_init__(self) -> None:
        # Lists arrive from JSON and from users; store tuples so the config stays hashable.
        object.__setattr__(self, "hidden_sizes", tuple(self.hidden_sizes))
        object.__setattr__(self, "adam_betas", tuple(self.adam_betas))
        _check_int("n_members", self.n_members, 1)
        _check_int("n_iterations", self.n_iterations, 1)
        if self.n_old_members is not None:
            _check_int("n_old_members", self.n_old_members, 1)
        for width in self.hidden_sizes:
            _check_int("hidden_sizes entries", width, 1)
        _check_choice("activation", self.activation, ACTIVATIONS)
        _check_float("init_log_std", self.init_log_std)
        _check_float("learning_rate", self.learning_rate, positive=True)
        if len(self.adam_betas) != 2 or not all(
            isinstance(b, (int, float)) and 0.0 <= b < 1.0 for b in self.adam_betas
        ):
            raise ValueError(f"adam_betas must be two numbers in [0, 1), got {self.adam_betas!r}")
        _check_float("adam_eps", self.adam_eps, positive=True)
        _check_int("batch_size", self.batch_size, 1)
        _check_int("epochs", self.epochs, 1)
        _check_choice("split", self.split, SPLITS)
        _check_choice("weight_norm", self.weight_norm, WEIGHT_NORMS)
        if not isinstance(self.standardize_obs, bool):
            raise ValueError(f"standardize_obs must be a bool, got {self.standardize_obs!r}")
        _check_int("eval_batch_size", self.eval_batch_size, 1)
        _check_int("seed", self.seed, 0)
        if self.seed >= 2**63:
            raise ValueError(f"seed must be below 2**63, got {self.seed}")
        if not isinstance(self.device, str) or not self.device:
            raise ValueError(f"device must be a non-empty string, got {self.device!r}")
        _check_choice("program", self.program, PROGRAMS)
        if not isinstance(self.flush_denormals, bool):
            raise ValueError(f"flush_denormals must be a bool, got {self.flush_denormals!r}")
        _check_choice("acting", self.acting, ACTINGS)
        _check_choice("epoch_over", self.epoch_over, EPOCH_OVERS)
        try:
            torch.device(self.device)
        except (RuntimeError, ValueError) as exc:
            raise ValueError(f"device {self.device!r} is not a torch device: {exc}") from None

    @property
    def k_old(self) -> int:
        """K_old resolved: ``n_old_members``, or K when it is ``None``."""
        return self.n_members if self.n_old_members is None else self.n_old_members

    @property
    def n_trained(self) -> int:
        """Members trained per iteration: max(K, K_old).

        Table 2 has K_old > K (K=1, K_old=5), so an iteration must produce K_old members for
        the next iteration's pi_old while the learner is K of them. Our reading: every
        iteration trains max(K, K_old) members on that many disjoint splits; pi_old mixes the
        first K_old and the returned policy is the first K of the last iteration.
        """
        return max(self.n_members, self.k_old)

    @property
    def passes(self) -> int:
        """Shuffled passes of each member over its own data per iteration (see ``epoch_over``)."""
        if self.epoch_over == "dataset" and self.split == "disjoint":
            return self.epochs * self.n_trained
        return self.epochs

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (tuples become lists); inverse of :meth:`from_dict`."""
        out = dataclasses.asdict(self)
        out["hidden_sizes"] = list(self.hidden_sizes)
        out["adam_betas"] = list(self.adam_betas)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> BCNDConfig:
        """Build a config from :meth:`to_dict` output; unknown keys are an error."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown BCNDConfig keys: {', '.join(unknown)}")
        return cls(**data)

    def replace(self, **changes: Any) -> BCNDConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def bc_single(cls, **overrides: Any) -> BCNDConfig:
        """BC-Single: one member, one iteration, trained on all of D (plain BC)."""
        return cls(**{"n_members": 1, "n_iterations": 1, "split": "full", **overrides})

    @classmethod
    def bc_ensemble(cls, **overrides: Any) -> BCNDConfig:
        """BC-Ensemble: K=5 members, one iteration, each on all of D from its own init.

        BCND's first iteration is not BC-Ensemble: it trains each member on its own disjoint
        split (Algorithm 1, line 3), so each member sees N/K pairs instead of N.
        """
        return cls(**{"n_members": 5, "n_iterations": 1, "split": "full", **overrides})


def _check_int(name: str, value: Any, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


def _check_float(name: str, value: Any, positive: bool = False) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (positive and value <= 0):
        kind = "a finite number > 0" if positive else "a finite number"
        raise ValueError(f"{name} must be {kind}, got {value!r}")


def _check_choice(name: str, value: Any, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(choices)}; got {value!r}")
