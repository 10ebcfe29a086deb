"""Set-based (permutation-invariant) networks over the observed others, stacked over agents.

The paper's multi-agent module is an MLP over a fixed number of others slots, so it is
sized for one number of agents. A set module reads the others as a set instead:

* :class:`SetNetwork` - per set (the observed others slots; for MATRPO's centralised
  critic also the other agents with their actions) a per-element encoder
  ``phi(context, element_k)`` (two ReLU layers of ``set_hidden``), a masked pooling over
  the present elements, and ``rho(context, pooled...)`` (a :class:`~trainers.networks.StackedMLP`
  with the model's hidden sizes, its output layer with the model's gain: zero for the
  IATRPO stage-2 residual). Two poolings:

  - ``"deepsets"``: ``max`` (default), ``mean`` or ``sum`` of ``phi`` over the present
    elements. Max is the default because it is exactly permutation invariant (no
    summation order), its range does not grow with the number of others (a module
    trained with up to 3 others sees values of the same range with 4; a sum does not),
    a single close car is not diluted among far ones (a mean is), and since ``phi >= 0``
    the empty set pools to exactly 0 without a special case.
  - ``"attention"``: ``set_heads`` heads of scaled dot-product attention, the query from
    the context (the agent's own state), keys and values from ``phi``; absent elements get
    weight exactly 0 (their scores are set to the lowest float, whose exponential
    underflows to 0) and the empty set gives exactly 0. Invariant to float tolerance
    (the weighted sum's order).

  An absent element (present flag 0) is replaced by zeros before it is encoded, so its
  values have no effect whatever they are.
* :class:`SetNorm` - the running normaliser of a set input: the context columns per
  column (as :class:`~trainers.networks.RunningNorm`), each set's element columns per
  column with statistics pooled over all elements (a set has no slot identity) and taken
  only where the element is present (``RunningNorm(presence=...)`` on the elements viewed
  as rows).
* :class:`AutogradLinearization` - the Jacobian-vector products TRPO's Fisher-vector
  product needs (``jvp`` by ``torch.func.jvp``, ``vjp`` by reverse mode on one retained
  graph), for any network; the hand-made :class:`~trainers.networks.Linearization` is
  specific to plain MLPs.

Every weight has a leading agent axis (``[N, in, out]``, or ``[1, in, out]`` shared by
every agent) as in :mod:`trainers.networks`, so all agents of all envs and all elements
go through one batched matrix product per layer: no Python loop over agents or elements
(the loop over sets has at most two entries). torch's ``nn.MultiheadAttention`` has no
per-agent stacked weights, hence the few lines of attention here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import Tensor, nn
from torch.func import functional_call

from trainers.model_spec import SetLayout
from trainers.networks import RunningNorm, StackedLinear, StackedMLP

DEEPSETS, ATTENTION = "deepsets", "attention"


def _elements(x: Tensor, start: int, count: int, dim: int) -> tuple[Tensor, Tensor]:
    """The elements ``[N, B, count, dim]`` of flat ``x [N, B, F]`` (absent ones zeroed) and their mask."""
    elems = x[..., start : start + count * dim].reshape(*x.shape[:-1], count, dim)
    mask = elems[..., dim - 1] > 0.5
    return torch.where(mask.unsqueeze(-1), elems, torch.zeros((), dtype=elems.dtype)), mask


class SetNetwork(nn.Module):
    """``rho(context, pool_k phi(context, element_k), ...)`` per agent (see the module docstring)."""

    def __init__(
        self,
        groups: int,
        layout: SetLayout,
        out_dim: int,
        hidden: Sequence[int],
        *,
        kind: str = DEEPSETS,
        set_hidden: int = 64,
        heads: int = 4,
        pool: str = "max",
        out_gain: float = 1.0,
    ) -> None:
        super().__init__()
        if kind not in (DEEPSETS, ATTENTION):
            raise ValueError(f"SetNetwork kind = {kind!r}; choose {DEEPSETS!r} or {ATTENTION!r}")
        if kind == ATTENTION and set_hidden % heads:
            raise ValueError(f"set_hidden = {set_hidden} must be a multiple of set_heads = {heads}")
        if pool not in ("max", "mean", "sum"):
            raise ValueError(f"set_pool = {pool!r}; choose 'max', 'mean' or 'sum'")
        self.layout, self.kind, self.pool, self.heads = layout, kind, pool, heads
        c = layout.context
        self.phi_in = nn.ModuleList(StackedLinear(groups, c + dim, set_hidden) for _, _, dim in layout.sets)
        self.phi_out = nn.ModuleList(StackedLinear(groups, set_hidden, set_hidden) for _ in layout.sets)
        if kind == ATTENTION:
            self.query = nn.ModuleList(StackedLinear(groups, c, set_hidden, gain=1.0) for _ in layout.sets)
            self.key = nn.ModuleList(StackedLinear(groups, set_hidden, set_hidden, gain=1.0) for _ in layout.sets)
            self.value = nn.ModuleList(StackedLinear(groups, set_hidden, set_hidden, gain=1.0) for _ in layout.sets)
        self.rho = StackedMLP(groups, c + set_hidden * len(layout.sets), out_dim, hidden, out_gain=out_gain)

    def forward(self, x: Tensor) -> Tensor:
        n, b = x.shape[0], x.shape[1]
        ctx = x[..., : self.layout.context]
        parts = [ctx]
        for i, (start, count, dim) in enumerate(self.layout.sets):
            elems, mask = _elements(x, start, count, dim)
            inputs = torch.cat([ctx.unsqueeze(2).expand(n, b, count, ctx.shape[-1]), elems], dim=-1)
            h = torch.relu(self.phi_in[i](inputs.reshape(n, b * count, -1)))
            h = torch.relu(self.phi_out[i](h))
            parts.append(self._attend(i, ctx, h, mask) if self.kind == ATTENTION else self._pool(h, mask))
        out: Tensor = self.rho(torch.cat(parts, dim=-1))
        return out

    def _pool(self, h: Tensor, mask: Tensor) -> Tensor:
        """Masked pooling of encodings ``h [N, B * M, H]`` over the M elements -> ``[N, B, H]``."""
        n, b, m = mask.shape
        # phi's elements are finite (absent ones were zeroed before encoding): a product masks them
        h = (h * mask.reshape(n, b * m, 1).to(h.dtype)).reshape(n, b, m, -1)
        if self.pool == "max":  # phi >= 0, so the zeroed absent elements never win; empty set -> 0
            return h.amax(dim=2)
        total = h.sum(dim=2)
        if self.pool == "sum":
            return total
        return total / mask.sum(dim=-1, keepdim=True).clamp(min=1).to(h.dtype)

    def _attend(self, i: int, ctx: Tensor, h: Tensor, mask: Tensor) -> Tensor:
        """Multi-head attention of the context's query over the elements' keys and values -> ``[N, B, H]``."""
        n, b, m = mask.shape
        heads = self.heads
        q = self.query[i](ctx).reshape(n, b, heads, 1, -1)  # [N, B, heads, 1, d]
        k = self.key[i](h).reshape(n, b, m, heads, -1).transpose(2, 3)  # [N, B, heads, M, d]
        v = self.value[i](h).reshape(n, b, m, heads, -1).transpose(2, 3)
        scores = (q * k).sum(-1) / math.sqrt(k.shape[-1])  # [N, B, heads, M]
        present = mask.unsqueeze(2)
        scores = scores.masked_fill(~present, torch.finfo(scores.dtype).min)
        weights = torch.softmax(scores, dim=-1) * present.to(scores.dtype)  # empty set: all 0
        return (weights.unsqueeze(-1) * v).sum(3).reshape(n, b, -1)

    def linearize(self, x: Tensor) -> AutogradLinearization:
        """The network's Jacobian-vector products with respect to its parameters at ``x``."""
        return AutogradLinearization(self, x)


class SetNorm(nn.Module):
    """Running normalisation of a set input (see the module docstring); inputs ``[N, B, layout.size]``."""

    def __init__(self, groups: int, layout: SetLayout, clip: float = 10.0) -> None:
        super().__init__()
        self.layout = layout
        self.context = RunningNorm(groups, layout.context, clip)
        self.sets: list[RunningNorm] = [
            RunningNorm(groups, dim, clip, presence=[dim - 1] * (dim - 1) + [-1]) for _, _, dim in layout.sets
        ]
        self.set_norms = nn.ModuleList(self.sets)  # registered (state dict, freezing); ``sets`` keeps the type

    def _rows(self, x: Tensor, start: int, count: int, dim: int) -> Tensor:
        """The set's elements of ``x [N, B, F]`` as rows ``[N, B * count, dim]``."""
        return x[..., start : start + count * dim].reshape(x.shape[0], -1, dim)

    def update(self, x: Tensor, mask: Tensor | None = None) -> None:
        self.context.update(x[..., : self.layout.context], mask)
        for norm, (start, count, dim) in zip(self.sets, self.layout.sets, strict=True):
            rows_mask = None if mask is None else mask.repeat_interleave(count, dim=1)
            norm.update(self._rows(x, start, count, dim), rows_mask)

    def forward(self, x: Tensor) -> Tensor:
        parts = [self.context(x[..., : self.layout.context])]
        for norm, (start, count, dim) in zip(self.sets, self.layout.sets, strict=True):
            parts.append(norm(self._rows(x, start, count, dim)).reshape(*x.shape[:-1], count * dim))
        return torch.cat(parts, dim=-1)


class AutogradLinearization:
    """``jvp`` (``J v``) and ``vjp`` (``J^T u``) of ``module`` at fixed inputs ``x``, by autograd.

    The interface of :class:`trainers.networks.Linearization` (tangents and gradients follow
    ``module.parameters()`` order): ``jvp`` is one forward-mode pass (``torch.func.jvp`` of
    the module called with the tangent parameters), ``vjp`` one reverse pass through a
    graph built once here and kept for every product of the conjugate gradient."""

    def __init__(self, module: nn.Module, x: Tensor) -> None:
        self.module = module
        self.x = x.detach()
        named = list(module.named_parameters())
        self.names = [name for name, _ in named]
        self.params = [p for _, p in named]
        with torch.enable_grad():
            self.out = module(self.x)

    def _call(self, *params: Tensor) -> Tensor:
        out: Tensor = functional_call(self.module, dict(zip(self.names, params, strict=True)), (self.x,))
        return out

    def jvp(self, tangents: Sequence[Tensor]) -> Tensor:
        primals = tuple(p.detach() for p in self.params)
        out = torch.func.jvp(self._call, primals, tuple(t.detach() for t in tangents))[1]
        result: Tensor = out.detach()
        return result

    def vjp(self, cotangent: Tensor) -> list[Tensor]:
        with torch.enable_grad():
            grads = torch.autograd.grad(self.out, self.params, cotangent, retain_graph=True)
        return [g.detach() for g in grads]
