"""Ensembles of MLPs held as stacked weights, with a hand-written backward pass.

All E members' parameters live in one flat buffer; each layer's weight is a contiguous view of
shape (E, in, out), so a layer of the whole ensemble is one ``torch.baddbmm``. The backward
pass is written out by hand (it is short for an MLP) because autograd's per-op bookkeeping costs
more than the matrix products themselves at batch 128 on one CPU core, and because the flat
layout lets a fused Adam update all parameters of all members with a handful of tensor ops.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

ACTIVATION_FORWARD = {"tanh": torch.tanh_, "relu": torch.relu_}


def param_count(layer_sizes: Sequence[int], extra_dim: int = 0) -> int:
    """Number of parameters of one member: all weights and biases plus ``extra_dim``."""
    sizes = tuple(layer_sizes)
    return sum(i * o + o for i, o in zip(sizes[:-1], sizes[1:])) + extra_dim


def train_flops_per_sample(layer_sizes: Sequence[int]) -> int:
    """Matrix-product FLOPs of one member-sample of training: the forward pass, every layer's
    weight gradient and the input gradient of every layer but the first."""
    sizes = tuple(layer_sizes)
    macs = [i * o for i, o in zip(sizes[:-1], sizes[1:])]
    return 2 * sum(macs) + 2 * sum(macs) + 2 * sum(macs[1:])


class StackedMLP:
    """E independent MLPs ``layer_sizes[0] -> ... -> layer_sizes[-1]`` as one tensor program.

    Storage is "block-major": one flat buffer holding, in order, every layer's (E, in, out)
    weight block and (E, 1, out) bias block, then the optional (E, 1, extra_dim) block. Each
    block is contiguous, so gradients can be written straight into the gradient buffer, and the
    optimiser updates the whole buffer at once. :meth:`member_params` converts to and from the
    member-major (E, P) form used for saving.

    Attributes:
        flat: the parameter buffer (1-D, length E * P).
        weights: per layer, the (E, in, out) view of ``flat``.
        biases: per layer, the (E, 1, out) view.
        extra: the (E, 1, extra_dim) view (the Gaussian heads' log-std), or ``None``.
        grad_flat: gradient buffer with the same layout (after :meth:`enable_grads`), or ``None``.
    """

    def __init__(
        self,
        n_models: int,
        layer_sizes: Sequence[int],
        activation: str = "tanh",
        extra_dim: int = 0,
        device: torch.device | str = "cpu",
        params: torch.Tensor | None = None,
    ) -> None:
        """Allocate zeroed parameters, or copy member-major ``params`` of shape (n_models, P)."""
        if activation not in ACTIVATION_FORWARD:
            raise ValueError(f"activation must be tanh or relu, got {activation!r}")
        self.layer_sizes = tuple(int(s) for s in layer_sizes)
        self.activation = activation
        self.extra_dim = int(extra_dim)
        self.n_models = int(n_models)
        self.n_params = param_count(self.layer_sizes, self.extra_dim)
        if params is not None:
            device = params.device
        self.flat = torch.zeros(self.n_models * self.n_params, device=device)
        self.weights, self.biases, self.extra = self._views(self.flat)
        self.grad_flat: torch.Tensor | None = None
        self._member_of_element: torch.Tensor | None = None
        self._act = ACTIVATION_FORWARD[activation]
        if params is not None:
            self.load_member_params_(params)

    @property
    def device(self) -> torch.device:
        """The device the parameters live on."""
        return self.flat.device

    def _block_shapes(self) -> list[tuple[int, ...]]:
        n = self.n_models
        shapes: list[tuple[int, ...]] = []
        for fan_in, fan_out in zip(self.layer_sizes[:-1], self.layer_sizes[1:]):
            shapes += [(n, fan_in, fan_out), (n, 1, fan_out)]
        if self.extra_dim:
            shapes.append((n, 1, self.extra_dim))
        return shapes

    def _blocks(self, flat: torch.Tensor) -> list[torch.Tensor]:
        blocks, offset = [], 0
        for shape in self._block_shapes():
            size = math.prod(shape)
            blocks.append(flat[offset : offset + size].view(shape))
            offset += size
        return blocks

    def _views(
        self, flat: torch.Tensor
    ) -> tuple[list[torch.Tensor], list[torch.Tensor], torch.Tensor | None]:
        blocks = self._blocks(flat)
        n_layers = len(self.layer_sizes) - 1
        weights = blocks[0 : 2 * n_layers : 2]
        biases = blocks[1 : 2 * n_layers : 2]
        return weights, biases, (blocks[-1] if self.extra_dim else None)

    def member_params(self) -> torch.Tensor:
        """A member-major (E, P) copy: row e is member e's parameters, block by block."""
        return torch.cat([b.reshape(self.n_models, -1) for b in self._blocks(self.flat)], dim=1)

    def load_member_params_(self, params: torch.Tensor) -> None:
        """Overwrite all parameters from a member-major (E, P) tensor."""
        if tuple(params.shape) != (self.n_models, self.n_params):
            raise ValueError(
                f"params must have shape ({self.n_models}, {self.n_params}), "
                f"got {tuple(params.shape)}"
            )
        offset = 0
        for block in self._blocks(self.flat):
            width = math.prod(block.shape[1:])
            block.copy_(params[:, offset : offset + width].reshape(block.shape))
            offset += width

    def member_of_element(self) -> torch.Tensor:
        """For each entry of :attr:`flat`, the index of the member it belongs to (int64)."""
        if self._member_of_element is None:
            ids = torch.arange(self.n_models, device=self.device)
            self._member_of_element = torch.cat(
                [ids.repeat_interleave(math.prod(s[1:])) for s in self._block_shapes()]
            )
        return self._member_of_element

    def enable_grads(self) -> None:
        """Allocate the gradient buffer that :meth:`backward` writes into."""
        if self.grad_flat is None:
            self.grad_flat = torch.zeros_like(self.flat)
            self._grad_weights, self._grad_biases, self.grad_extra = self._views(self.grad_flat)

    def init_xavier_(
        self, generators: Sequence[torch.Generator], members_per_generator: int, extra_value: float
    ) -> None:
        """Re-initialise in place: Glorot-uniform weights (gain 1), zero biases.

        Members ``[g*K, (g+1)*K)`` draw from ``generators[g]`` (K = members_per_generator), layer
        by layer, so a fit's initialisation does not depend on which other fits share the batch.
        """
        if len(generators) * members_per_generator != self.n_models:
            raise ValueError("generators x members_per_generator must equal n_models")
        k = members_per_generator
        for g, gen in enumerate(generators):
            rows = slice(g * k, (g + 1) * k)
            for weight in self.weights:
                fan_in, fan_out = weight.shape[1], weight.shape[2]
                bound = math.sqrt(6.0 / (fan_in + fan_out))
                draw = torch.rand(
                    (k, fan_in, fan_out), generator=gen, device=self.device, dtype=weight.dtype
                )
                weight[rows] = draw.mul_(2.0 * bound).sub_(bound)
            for bias in self.biases:
                bias[rows] = 0.0
            if self.extra is not None:
                self.extra[rows] = extra_value

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Outputs (E, n, out) for inputs (E, n, in), or for shared inputs (n, in)."""
        h = x
        last = len(self.weights) - 1
        for i, (weight, bias) in enumerate(zip(self.weights, self.biases)):
            h = torch.baddbmm(bias, h, weight) if h.dim() == 3 else torch.matmul(h, weight) + bias
            if i < last:
                h = self._act(h)
        return h

    def forward_train(self, x: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor]:
        """Like :meth:`forward` for (E, B, in) inputs; also returns the hidden activations."""
        return mlp_forward_train(self.weights, self.biases, x, self.activation == "tanh")

    def backward(self, x: torch.Tensor, hidden: list[torch.Tensor], grad_out: torch.Tensor) -> None:
        """Write d loss / d (weights, biases) into :attr:`grad_flat` given d loss / d output.

        The ``extra`` block of the buffer is left to the caller (the head computes it).
        """
        mlp_backward(
            self.weights,
            self._grad_weights,
            self._grad_biases,
            x,
            hidden,
            grad_out,
            self.activation == "tanh",
        )

    @property
    def grad_weights(self) -> list[torch.Tensor]:
        """Per layer, the (E, in, out) view of :attr:`grad_flat` (after :meth:`enable_grads`)."""
        return self._grad_weights

    @property
    def grad_biases(self) -> list[torch.Tensor]:
        """Per layer, the (E, 1, out) view of :attr:`grad_flat` (after :meth:`enable_grads`)."""
        return self._grad_biases

    def select(self, index: torch.Tensor) -> StackedMLP:
        """A new ensemble holding copies of the members at ``index`` (1-D long tensor)."""
        return StackedMLP(
            int(index.numel()),
            self.layer_sizes,
            self.activation,
            self.extra_dim,
            params=self.member_params().index_select(0, index),
        )


# The two functions below are TorchScript-compatible (``bcnd.program`` compiles them into the
# scripted epoch), so they take plain tensors and lists and a bool for the activation.


def mlp_forward_train(
    weights: list[torch.Tensor], biases: list[torch.Tensor], x: torch.Tensor, tanh: bool
) -> tuple[list[torch.Tensor], torch.Tensor]:
    """Forward pass of stacked MLPs on (E, B, in) inputs: (hidden activations, outputs)."""
    hidden: list[torch.Tensor] = []
    h = x
    last = len(weights) - 1
    for i in range(len(weights)):
        h = torch.baddbmm(biases[i], h, weights[i])
        if i < last:
            h = torch.tanh_(h) if tanh else torch.relu_(h)
            hidden.append(h)
    return hidden, h


def mlp_backward(
    weights: list[torch.Tensor],
    grad_weights: list[torch.Tensor],
    grad_biases: list[torch.Tensor],
    x: torch.Tensor,
    hidden: list[torch.Tensor],
    grad_out: torch.Tensor,
    tanh: bool,
) -> None:
    """Write the weight and bias gradients of every layer given d loss / d output."""
    grad = grad_out
    inputs = [x] + hidden
    for i in range(len(weights) - 1, -1, -1):
        torch.bmm(inputs[i].transpose(1, 2), grad, out=grad_weights[i])
        torch.sum(grad, dim=1, keepdim=True, out=grad_biases[i])
        if i > 0:
            grad = torch.bmm(grad, weights[i].transpose(1, 2))
            # The fused ATen kernels take the activation's output, which the forward kept.
            if tanh:
                grad = torch.ops.aten.tanh_backward(grad, inputs[i])
            else:
                grad = torch.ops.aten.threshold_backward(grad, inputs[i], 0.0)
