"""Agent-stacked networks: N independent MLPs evaluated in one batched matrix product.

No parameter sharing: every weight has a leading agent axis (``[N, in, out]``) and a
layer is one ``torch.baddbmm`` over inputs ``[N, B, in]``, so the rollout evaluates every
agent of every env in a single forward pass. Slicing the agent axis of every parameter
and buffer (:func:`slice_agents`) yields an ordinary single-agent copy.

* :class:`StackedLinear`, :class:`StackedMLP` - the layers (ReLU hidden layers, orthogonal
  init per agent as in OpenAI baselines' ``ortho_init``; the output gain is a parameter so
  the IATRPO multi-agent heads can start at exactly zero);
* :class:`RunningNorm` - per-agent running mean / variance of the inputs (Chan's parallel
  update, masked so inactive-agent rows do not count), clipped normalisation.

With weights shared by every agent (``share_agents``) the leading axis of the parameters and
statistics is 1: a layer then applies them to every agent's rows (a broadcast ``matmul``)
and a normaliser pools every agent's rows into its statistics.

torch has no stacked-weights module (``torch.func.stack_module_state`` + ``vmap`` works
but makes second-order autograd for the Fisher-vector product slower and harder to read).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch
from torch import Tensor, nn


class StackedLinear(nn.Module):
    """``N`` independent affine maps: ``[N, B, in] -> [N, B, out]``."""

    def __init__(self, num_agents: int, in_dim: int, out_dim: int, gain: float = math.sqrt(2.0)) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.empty(num_agents, in_dim, out_dim))
        self.bias = nn.Parameter(torch.zeros(num_agents, 1, out_dim))
        with torch.no_grad():
            for i in range(num_agents):  # init only, never in a hot path
                if gain == 0.0:
                    self.weight[i].zero_()
                else:
                    nn.init.orthogonal_(self.weight[i], gain=gain)

    def forward(self, x: Tensor) -> Tensor:
        if self.weight.shape[0] != x.shape[0]:  # one set of weights shared by every agent of x
            return torch.matmul(x, self.weight) + self.bias
        return torch.baddbmm(self.bias, x, self.weight)


class StackedMLP(nn.Module):
    """ReLU MLP per agent with hidden sizes ``hidden``; the last layer has ``out_gain``."""

    def __init__(
        self, num_agents: int, in_dim: int, out_dim: int, hidden: Sequence[int] = (128, 128), out_gain: float = 1.0
    ) -> None:
        super().__init__()
        sizes = [in_dim, *hidden]
        self.hidden = nn.ModuleList(StackedLinear(num_agents, a, b) for a, b in itertools.pairwise(sizes))
        self.out = StackedLinear(num_agents, sizes[-1], out_dim, gain=out_gain)

    def forward(self, x: Tensor) -> Tensor:
        for layer in self.hidden:
            x = torch.relu(layer(x))
        out: Tensor = self.out(x)
        return out

    def linearize(self, x: Tensor) -> Linearization:
        """The network's Jacobian with respect to its parameters at the inputs ``x`` (no grad)."""
        with torch.no_grad():
            inputs, masks = [], []
            for layer in self.hidden:
                inputs.append(x)
                h = layer(x)
                masks.append((h > 0).to(h.dtype))
                x = torch.relu(h)
            inputs.append(x)
        return Linearization([*self.hidden, self.out], inputs, masks)


class Linearization:
    """Jacobian-vector products of a :class:`StackedMLP` at fixed inputs, by hand.

    The parameters' Jacobian is built from two cached pieces per layer ``l``: its input
    ``a_l [N, B, in]`` and its sensitivity ``S_l [N, K, B, out] = d output / d z_l`` (``z_l``
    the layer's pre-activation, ``K`` the output size), computed once by back-propagating
    each output unit (``S_l = (S_{l+1} W_{l+1}^T) * relu'(z_l)``; the last layer's is the
    identity). A weight tangent ``dW_l`` then moves the output by ``S_l . (a_l dW_l + db_l)``
    and a cotangent ``u [N, B, K]`` gives ``dW_l = a_l^T (sum_k u_k S_l[:, k])``. So
    ``jvp(tangents)`` (``J v``) and ``vjp(u)`` (``J^T u``) cost one big matrix product per
    layer each, half of plain forward- and reverse-mode (which also push the tangent or
    the cotangent through every weight matrix), and a quarter of double backprop. That is
    worth it when ``K`` is small (the policy mean: 2 actions) and the products are many
    (every conjugate-gradient step). Tangents and gradients follow ``parameters()`` order.
    """

    def __init__(self, layers: list[StackedLinear], inputs: list[Tensor], masks: list[Tensor]) -> None:
        self.layers = layers
        self.inputs = inputs
        sens: list[Tensor] = []  # [N, K, B, out] per hidden layer, output unit outermost (contiguous per unit)
        with torch.no_grad():
            if masks:
                n, k, b = inputs[0].shape[0], layers[-1].weight.shape[2], inputs[0].shape[1]
                s = layers[-1].weight.detach().transpose(1, 2).unsqueeze(2) * masks[-1].unsqueeze(1)
                for i in range(len(masks) - 1, -1, -1):
                    sens.append(s)
                    if i > 0:
                        w = layers[i].weight.detach()  # [N, out_{i-1}, out_i]
                        s = torch.bmm(s.reshape(n, k * b, -1), w.transpose(1, 2)).reshape(n, k, b, -1)
                        s = s * masks[i - 1].unsqueeze(1)
        self.sensitivities = sens[::-1]  # one per hidden layer, in layer order

    @torch.no_grad()
    def jvp(self, tangents: Sequence[Tensor]) -> Tensor:
        last = len(self.layers) - 1
        out = torch.baddbmm(tangents[2 * last + 1], self.inputs[last], tangents[2 * last])
        for i, sens in enumerate(self.sensitivities):
            moved = torch.baddbmm(tangents[2 * i + 1], self.inputs[i], tangents[2 * i])  # [N, B, out_i]
            # per output unit (2 actions; not a loop over agents or samples): rowwise dot products
            out = out + torch.stack([(unit * moved).sum(-1) for unit in sens.unbind(1)], dim=-1)
        return out

    @torch.no_grad()
    def vjp(self, cotangent: Tensor) -> list[Tensor]:
        last = len(self.layers) - 1
        grads: list[Tensor] = []
        for i, sens in enumerate(self.sensitivities):
            g = sens[:, 0] * cotangent[:, :, :1]  # [N, B, out_i] = sum_k u_k S_k
            for k in range(1, sens.shape[1]):  # over output units (2 actions), not agents or samples
                g.addcmul_(sens[:, k], cotangent[:, :, k : k + 1])
            grads += [torch.bmm(self.inputs[i].transpose(1, 2), g), g.sum(dim=1, keepdim=True)]
        grads += [torch.bmm(self.inputs[last].transpose(1, 2), cotangent), cotangent.sum(dim=1, keepdim=True)]
        return grads


class RunningNorm(nn.Module):
    """Per-agent running mean and variance of ``dim`` inputs; ``forward`` normalises and clips.

    With ``presence`` (one entry per input column: the input column of the present flag of
    the others slot the column belongs to, -1 for a column of no slot) the slots are
    normalised over the rows where they hold a road user: a slot column's statistics take
    only those rows (``count`` is kept per column), its normalised value is 0 where the slot
    is empty (as the raw observation's), and the flags themselves pass unchanged (0 or 1).
    Without it, every column uses every (masked) row.
    """

    mean: Tensor
    var: Tensor
    count: Tensor
    slot_flag: Tensor
    is_flag: Tensor

    def __init__(
        self, num_agents: int, dim: int, clip: float = 10.0, eps: float = 1e-8, *, presence: list[int] | None = None
    ) -> None:
        super().__init__()
        self.clip = clip
        self.eps = eps
        self.register_buffer("mean", torch.zeros(num_agents, 1, dim))
        self.register_buffer("var", torch.ones(num_agents, 1, dim))
        self.register_buffer("count", torch.full((num_agents, 1, dim if presence is not None else 1), 1e-4))
        self.by_presence = presence is not None
        if presence is not None and len(presence) != dim:
            raise ValueError(f"presence must have one entry per input column ({dim}), got {len(presence)}")
        flags = torch.tensor(presence if presence is not None else [-1] * dim, dtype=torch.long)
        self.register_buffer("slot_flag", flags, persistent=False)
        is_flag = torch.zeros(dim, dtype=torch.bool)
        is_flag[flags[flags >= 0]] = True
        self.register_buffer("is_flag", is_flag, persistent=False)
        self.frozen = False

    def _present(self, x: Tensor) -> Tensor:
        """``[N, B, dim]`` True where a slot column's slot is present (and for other columns)."""
        present = x[..., self.slot_flag.clamp(min=0)] > 0.5
        return present | (self.slot_flag < 0)

    def update(self, x: Tensor, mask: Tensor | None = None) -> None:
        """Fold the rows of ``x [N, B, dim]`` where ``mask [N, B]`` is True into the statistics
        (with ``presence``, a slot's columns only where the slot is present)."""
        if self.frozen:
            return
        if self.mean.shape[0] == 1 and x.shape[0] > 1:  # shared by every agent: pool their rows
            x = x.reshape(1, -1, x.shape[-1])
            mask = None if mask is None else mask.reshape(1, -1)
        w = torch.ones(x.shape[:2], dtype=x.dtype) if mask is None else mask.to(x.dtype)
        w = w.unsqueeze(-1)
        if self.by_presence:
            w = w * self._present(x).to(x.dtype)
        n = w.sum(dim=1, keepdim=True)  # [N, 1, 1]
        safe = n.clamp(min=1.0)
        batch_mean = (x * w).sum(dim=1, keepdim=True) / safe
        batch_var = (((x - batch_mean) ** 2) * w).sum(dim=1, keepdim=True) / safe
        total = self.count + n
        delta = batch_mean - self.mean
        new_mean = self.mean + delta * n / total
        m2 = self.var * self.count + batch_var * n + delta**2 * self.count * n / total
        has = n > 0
        self.mean.copy_(torch.where(has, new_mean, self.mean))
        self.var.copy_(torch.where(has, m2 / total, self.var))
        self.count.copy_(total)

    def forward(self, x: Tensor) -> Tensor:
        z = (x - self.mean) / torch.sqrt(self.var + self.eps)
        z = z.clamp(-self.clip, self.clip)
        if self.by_presence:
            z = torch.where(self._present(x), z, torch.zeros((), dtype=z.dtype))
            z = torch.where(self.is_flag, x, z)
        return z


def slice_agents(state: dict[str, Tensor], index: int) -> dict[str, Tensor]:
    """The state dict of agent ``index`` alone (every tensor keeps a leading axis of 1; a
    tensor whose leading axis is already 1 is shared by every agent and taken whole)."""
    return {k: (v if v.shape[0] == 1 else v[index : index + 1]).clone() for k, v in state.items()}
