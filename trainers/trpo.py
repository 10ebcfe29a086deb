"""The TRPO maths as small pure functions shared by every algorithm.

Every function works on a leading *agent* axis: parameters of N independent agents are
stacked (see :mod:`trainers.networks`), so a flat parameter vector is ``[N, P]`` and every
dot product, step size and acceptance test is per agent (row). With N = 1 this is plain
single-agent TRPO. Because the agents' parameters are disjoint, the gradient of the
*sum* of the agents' losses is each agent's own gradient, and the Hessian of the summed
KL is block diagonal, so one autograd call serves all agents.

* :func:`conjugate_gradient` - solve ``F x = b`` row-wise with a matrix-free ``F``;
* :func:`diag_gaussian_kl` - analytic KL of diagonal Gaussians;
* :func:`fisher_vector_product` - ``(H_KL + damping I) v`` by double backprop;
* :func:`line_search` - backtracking on the step fraction, accepting a step only where
  the KL stays within ``max_kl`` and the surrogate improves;
* :func:`gae` - generalised advantage estimation with per-agent masks and bootstraps.

Written by hand (as in OpenAI baselines' ``trpo_mpi``, whose defaults we follow) because
torch has no TRPO; the agent axis is what the libraries lack.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch
from torch import Tensor


def flat_params(params: Sequence[Tensor]) -> Tensor:
    """``[N, P]`` concatenation of stacked parameters (each ``[N, ...]``)."""
    return torch.cat([p.detach().reshape(p.shape[0], -1) for p in params], dim=1)


def set_flat_params(params: Sequence[Tensor], flat: Tensor) -> None:
    """Write ``flat [N, P]`` back into the stacked parameters in place."""
    offset = 0
    with torch.no_grad():
        for p in params:
            size = p[0].numel()
            p.copy_(flat[:, offset : offset + size].reshape(p.shape))
            offset += size


def flat_grad(
    output: Tensor, params: Sequence[Tensor], *, create_graph: bool = False, retain_graph: bool | None = None
) -> Tensor:
    """Gradient of the scalar ``output`` with respect to stacked ``params``, as ``[N, P]``."""
    grads = torch.autograd.grad(
        output, list(params), create_graph=create_graph, retain_graph=retain_graph, allow_unused=True
    )
    parts = [
        (torch.zeros_like(p) if g is None else g).reshape(p.shape[0], -1) for g, p in zip(grads, params, strict=True)
    ]
    return torch.cat(parts, dim=1)


def _rowdot(a: Tensor, b: Tensor) -> Tensor:
    return (a * b).sum(dim=-1, keepdim=True)


def conjugate_gradient(
    matvec: Callable[[Tensor], Tensor], b: Tensor, iters: int = 10, residual_tol: float = 1e-10
) -> tuple[Tensor, Tensor]:
    """Approximately solve ``A x = b`` for each row of ``b [N, P]`` (A symmetric positive definite).

    ``matvec(v [N, P]) -> [N, P]`` applies each row's own matrix. Rows whose residual has
    dropped below ``residual_tol`` stop moving (their step is masked to zero). Returns
    ``x`` and ``A x``, the latter for free as ``b - r`` (CG starts at ``x = 0`` and updates
    the residual ``r`` along with ``x``), so the TRPO step size needs no further product.
    """
    x = torch.zeros_like(b)
    r = b.clone()
    p = b.clone()
    rr = _rowdot(r, r)
    for _ in range(iters):
        live = rr > residual_tol
        if not bool(live.any()):
            break
        ap = matvec(p)
        pap = _rowdot(p, ap)
        alpha = torch.where(live, rr / torch.where(live, pap, torch.ones_like(pap)), torch.zeros_like(rr))
        x = x + alpha * p
        r = r - alpha * ap
        rr_new = _rowdot(r, r)
        beta = torch.where(live, rr_new / torch.where(live, rr, torch.ones_like(rr)), torch.zeros_like(rr))
        p = torch.where(live, r + beta * p, p)
        rr = torch.where(live, rr_new, rr)
    return x, b - r


def diag_gaussian_kl(mean0: Tensor, log_std0: Tensor, mean1: Tensor, log_std1: Tensor) -> Tensor:
    """``KL(N(mean0, std0) || N(mean1, std1))`` summed over the last (action) axis."""
    var0 = torch.exp(2.0 * log_std0)
    var1 = torch.exp(2.0 * log_std1)
    kl = log_std1 - log_std0 + (var0 + (mean0 - mean1) ** 2) / (2.0 * var1) - 0.5
    return kl.sum(dim=-1)


def diag_gaussian_log_prob(x: Tensor, mean: Tensor, log_std: Tensor) -> Tensor:
    """Log density of ``x`` under ``N(mean, exp(log_std)^2)``, summed over the last axis."""
    z = (x - mean) * torch.exp(-log_std)
    return (-0.5 * z * z - log_std - 0.5 * torch.log(torch.tensor(2.0 * torch.pi))).sum(dim=-1)


def diag_gaussian_entropy(log_std: Tensor) -> Tensor:
    """Entropy of a diagonal Gaussian, summed over the last axis."""
    return (log_std + 0.5 * (1.0 + torch.log(torch.tensor(2.0 * torch.pi)))).sum(dim=-1)


def fisher_vector_product(
    kl_fn: Callable[[], Tensor], params: Sequence[Tensor], damping: float
) -> Callable[[Tensor], Tensor]:
    """A matvec ``v [N, P] -> (H v + damping v)`` with H the Hessian of ``kl_fn()`` at the
    current parameters (the Fisher information for a KL measured from the old policy).

    ``kl_fn`` returns the scalar sum over agents of each agent's mean KL; its graph is
    built once and reused for every product.
    """
    kl = kl_fn()
    grad = flat_grad(kl, params, create_graph=True)

    def matvec(v: Tensor) -> Tensor:
        hv = flat_grad((grad * v.detach()).sum(), params, retain_graph=True)
        return hv + damping * v

    return matvec


def gaussian_fisher_vector_product(
    jvp: Callable[[Sequence[Tensor]], Tensor],
    vjp: Callable[[Tensor], Sequence[Tensor]],
    mean_params: Sequence[Tensor],
    log_std: Tensor,
    weights: Tensor,
    damping: float,
) -> Callable[[Tensor], Tensor]:
    """The same product as :func:`fisher_vector_product` at the old policy, in closed form.

    For a diagonal Gaussian with state-independent log-std the KL Hessian at the old
    parameters is the Fisher matrix: ``J^T diag(1 / std^2) J`` (averaged over samples with
    ``weights [N, B]``, each row summing to 1 or 0; ``[N, B, A]`` weights also scale each
    output, e.g. by ``(1 - tanh^2)^2`` for a tanh-squashed mean) for the mean parameters, ``2 I`` for the
    log-std and no cross terms. ``J v`` is one forward-mode pass (``torch.func.jvp``) and
    ``J^T u`` one reverse pass (``jvp(tangents like mean_params) -> [N, B, A]`` and
    ``vjp([N, B, A]) -> grads like mean_params``, e.g. from
    :meth:`trainers.networks.StackedMLP.linearize`), cheaper than double backprop.
    Vectors are ``[N, P]`` with the log-std entries last.
    """
    inv_var = torch.exp(-2.0 * log_std.detach())
    per_output = weights if weights.dim() == 3 else weights.unsqueeze(-1)
    w = per_output * inv_var
    sample_weights = per_output.amax(-1)
    has_rows = (sample_weights.sum(-1, keepdim=True) > 0).to(weights.dtype)
    sizes = [p[0].numel() for p in mean_params]
    n = weights.shape[0]

    def matvec(v: Tensor) -> Tensor:
        parts = torch.split(v, [*sizes, v.shape[1] - sum(sizes)], dim=1)
        tangents = tuple(t.reshape(p.shape) for t, p in zip(parts[:-1], mean_params, strict=True))
        grads = vjp(jvp(tangents) * w)
        mean_part = torch.cat([g.reshape(n, -1) for g in grads], dim=1)
        return torch.cat([mean_part, 2.0 * has_rows * parts[-1]], dim=1) + damping * v

    return matvec


@dataclass(frozen=True)
class LineSearchResult:
    """Per-agent outcome of :func:`line_search` (all ``[N]``)."""

    fraction: Tensor  # accepted fraction of the full step (0 where nothing was accepted)
    improvement: Tensor  # surrogate improvement at the accepted step (0 where rejected)
    kl: Tensor  # KL at the accepted step (0 where rejected)
    accepted: Tensor  # bool


def line_search(
    evaluate: Callable[[Tensor], tuple[Tensor, Tensor]],
    expected_improvement: Tensor,
    max_kl: float,
    *,
    backtracks: int = 10,
    shrink: float = 0.5,
    accept_ratio: float = 0.0,
) -> LineSearchResult:
    """Backtracking line search on the step fraction, independently per agent.

    ``evaluate(fraction [N]) -> (improvement [N], kl [N])`` measures the surrogate gain and
    the mean KL when each agent moves ``fraction`` of its full step. A fraction is accepted
    for an agent when its KL is finite and at most ``max_kl`` and its improvement is finite,
    positive and at least ``accept_ratio`` times the expected (linearised) improvement at
    that fraction. Agents with no accepted fraction after ``backtracks`` tries get 0 (no step).
    """
    n = expected_improvement.shape[0]
    accepted = torch.zeros(n, dtype=torch.bool)
    frac = torch.zeros(n)
    best_imp = torch.zeros(n)
    best_kl = torch.zeros(n)
    trial = 1.0
    for _ in range(backtracks):
        fractions = torch.where(accepted, frac, torch.full((n,), trial))
        improvement, kl = evaluate(fractions)
        ok = (
            torch.isfinite(kl)
            & torch.isfinite(improvement)
            & (kl <= max_kl)
            & (improvement > 0)
            & (improvement >= accept_ratio * expected_improvement * fractions)
        )
        new = ok & ~accepted
        frac = torch.where(new, fractions, frac)
        best_imp = torch.where(new, improvement, best_imp)
        best_kl = torch.where(new, kl, best_kl)
        accepted = accepted | new
        if bool(accepted.all()):
            break
        trial *= shrink
    return LineSearchResult(fraction=frac, improvement=best_imp, kl=best_kl, accepted=accepted)


def gae(
    rewards: Tensor,
    values: Tensor,
    next_values: Tensor,
    terminated: Tensor,
    ended: Tensor,
    mask: Tensor,
    gamma: float,
    lam: float,
) -> tuple[Tensor, Tensor]:
    """Generalised advantage estimates and value targets, all shaped ``[T, ...]``.

    Args:
        rewards: reward of step t.
        values: V(s_t).
        next_values: V(s_{t+1}) of the *same* episode (for a truncated step the critic's
            value of the final observation).
        terminated: the agent's episode ended in a terminal state at t (no bootstrap).
        ended: the agent's episode ended at t for any reason (the recursion stops).
        mask: rows that carry a transition (the agent was active); others get 0.

    The recursion runs backwards over time: ``A_t = delta_t + gamma lam (1 - ended_t) A_{t+1}``
    with ``delta_t = r_t + gamma (1 - terminated_t) V(s_{t+1}) - V(s_t)``. The last step of a
    rollout that did not end bootstraps from ``next_values``.
    """
    maskf = mask.to(values.dtype)
    not_term = 1.0 - terminated.to(values.dtype)
    cont = (1.0 - ended.to(values.dtype)) * maskf
    deltas = (rewards + gamma * not_term * next_values - values) * maskf
    adv = torch.zeros_like(values)
    running = torch.zeros_like(values[0])
    for t in range(values.shape[0] - 1, -1, -1):
        running = deltas[t] + gamma * lam * cont[t] * running
        adv[t] = running
    returns = (adv + values) * maskf
    return adv, returns
