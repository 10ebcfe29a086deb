"""The TRPO maths: conjugate gradient, Fisher-vector product, line search, GAE."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from trainers.networks import StackedMLP
from trainers.trpo import (
    conjugate_gradient,
    diag_gaussian_kl,
    diag_gaussian_log_prob,
    fisher_vector_product,
    flat_grad,
    flat_params,
    gae,
    gaussian_fisher_vector_product,
    line_search,
    set_flat_params,
)


def test_conjugate_gradient_solves_random_spd_systems_per_row() -> None:
    gen = torch.Generator().manual_seed(0)
    n, p = 3, 12
    a = torch.randn(n, p, p, generator=gen, dtype=torch.float64)
    mats = a @ a.transpose(1, 2) + 0.5 * torch.eye(p, dtype=torch.float64)  # a different SPD matrix per row
    b = torch.randn(n, p, generator=gen, dtype=torch.float64)
    x, ax = conjugate_gradient(lambda v: torch.einsum("nij,nj->ni", mats, v), b, iters=60, residual_tol=1e-28)
    expected = torch.linalg.solve(mats, b)
    torch.testing.assert_close(x, expected, rtol=1e-7, atol=1e-8)
    torch.testing.assert_close(ax, torch.einsum("nij,nj->ni", mats, x))


def test_conjugate_gradient_product_is_a_x_after_few_steps_too() -> None:
    """The free ``A x`` (``b - r``) equals the real product even when CG stops early."""
    gen = torch.Generator().manual_seed(3)
    a = torch.randn(2, 30, 30, generator=gen, dtype=torch.float64)
    mats = a @ a.transpose(1, 2) + 0.1 * torch.eye(30, dtype=torch.float64)
    b = torch.randn(2, 30, generator=gen, dtype=torch.float64)
    x, ax = conjugate_gradient(lambda v: torch.einsum("nij,nj->ni", mats, v), b, iters=4)
    assert not torch.allclose(ax, b)  # not converged in 4 steps, so the check below is not trivial
    torch.testing.assert_close(ax, torch.einsum("nij,nj->ni", mats, x), rtol=1e-9, atol=1e-9)


def test_conjugate_gradient_exact_in_p_steps_for_small_systems() -> None:
    mats = torch.tensor([[[4.0, 1.0], [1.0, 3.0]]], dtype=torch.float64)
    b = torch.tensor([[1.0, 2.0]], dtype=torch.float64)
    x, _ = conjugate_gradient(lambda v: torch.einsum("nij,nj->ni", mats, v), b, iters=2, residual_tol=0.0)
    torch.testing.assert_close(x, torch.tensor([[1.0 / 11.0, 7.0 / 11.0]], dtype=torch.float64))


def test_diag_gaussian_kl_matches_torch_distributions() -> None:
    gen = torch.Generator().manual_seed(1)
    m0, m1 = torch.randn(5, 2, generator=gen), torch.randn(5, 2, generator=gen)
    s0, s1 = 0.3 * torch.randn(5, 2, generator=gen), 0.3 * torch.randn(5, 2, generator=gen)
    ours = diag_gaussian_kl(m0, s0, m1, s1)
    ref = torch.distributions.kl_divergence(
        torch.distributions.Normal(m0, s0.exp()), torch.distributions.Normal(m1, s1.exp())
    ).sum(-1)
    torch.testing.assert_close(ours, ref)
    x = torch.randn(5, 2, generator=gen)
    torch.testing.assert_close(
        diag_gaussian_log_prob(x, m0, s0), torch.distributions.Normal(m0, s0.exp()).log_prob(x).sum(-1)
    )


def test_fisher_vector_product_matches_explicit_kl_hessian() -> None:
    torch.manual_seed(0)
    net = StackedMLP(2, 3, 2, hidden=(4,), out_gain=1.0).double()
    log_std = torch.nn.Parameter(0.1 * torch.randn(2, 1, 2, dtype=torch.float64))
    params = [*net.parameters(), log_std]
    obs = torch.randn(2, 7, 3, dtype=torch.float64)
    with torch.no_grad():
        mean_old = net(obs) + 0.05  # KL measured from a nearby old policy: the Hessian is not the Fisher at 0
        std_old = log_std.clone() - 0.02

    def kl() -> torch.Tensor:
        return diag_gaussian_kl(mean_old, std_old, net(obs), log_std).mean(-1).sum()

    damping = 0.1
    fvp = fisher_vector_product(kl, params, damping)
    theta = flat_params(params)
    p = theta.shape[1]

    def kl_of_flat(flat: torch.Tensor) -> torch.Tensor:
        # rebuild the stacked parameters functionally from a flat [2, P] vector
        chunks, offset = [], 0
        for t in params:
            size = t[0].numel()
            chunks.append(flat[:, offset : offset + size].reshape(t.shape))
            offset += size
        w0, b0, w1, b1, ls = chunks
        h = torch.relu(torch.baddbmm(b0, obs, w0))
        mean = torch.baddbmm(b1, h, w1)
        return diag_gaussian_kl(mean_old, std_old, mean, ls).mean(-1).sum()

    hess = torch.autograd.functional.hessian(kl_of_flat, theta).reshape(2 * p, 2 * p)
    v = torch.randn(2, p, dtype=torch.float64)
    expected = (hess @ v.reshape(-1)).reshape(2, p) + damping * v
    torch.testing.assert_close(fvp(v), expected, rtol=1e-8, atol=1e-10)
    # the agents' blocks are independent: no cross-agent curvature
    assert torch.count_nonzero(hess[:p, p:]) == 0


def test_flat_param_round_trip() -> None:
    net = StackedMLP(3, 4, 2, hidden=(5,))
    params = list(net.parameters())
    flat = flat_params(params)
    set_flat_params(params, flat * 2.0)
    torch.testing.assert_close(flat_params(params), flat * 2.0)
    loss = sum((q**2).sum() for q in params)
    torch.testing.assert_close(flat_grad(loss, params), 2.0 * flat_params(params))


@pytest.mark.parametrize("seed", range(20))
def test_line_search_never_accepts_a_step_over_max_kl(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 4
    curvature = torch.tensor(rng.uniform(0.001, 0.2, size=n))  # KL = c * f^2, over max_kl at f = 1 for some
    gain = torch.tensor(rng.uniform(-1.0, 1.0, size=n))
    bump = torch.tensor(rng.uniform(0.0, 3.0, size=n))
    max_kl = 0.01

    def evaluate(f: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        improvement = gain * f - bump * f * f * gain.abs()  # may be negative for big steps
        return improvement, curvature * f * f

    result = line_search(evaluate, gain.clamp(min=0.0), max_kl, backtracks=10)
    kl_at = curvature * result.fraction**2
    assert bool((kl_at <= max_kl).all())
    assert bool((result.kl <= max_kl).all())
    improvement, _ = evaluate(result.fraction)
    assert bool((improvement[result.accepted] > 0).all())
    assert bool((result.fraction[~result.accepted] == 0).all())
    # the first (largest) admissible fraction 2^-k was taken
    for i in np.flatnonzero(result.accepted.numpy()):
        frac = float(result.fraction[i])
        bigger = torch.full((n,), 2 * frac)
        imp, kl = evaluate(bigger)
        if frac < 1.0:
            assert not (kl[i] <= max_kl and imp[i] > 0)


def test_line_search_rejects_nan() -> None:
    result = line_search(
        lambda f: (torch.full_like(f, float("nan")), torch.zeros_like(f)), torch.ones(2), 0.01, backtracks=3
    )
    assert not bool(result.accepted.any())
    assert bool((result.fraction == 0).all())


def test_gae_matches_hand_computation() -> None:
    gamma, lam = 0.9, 0.8
    # one env, one agent, 5 steps: episode A ends by termination at t=1, episode B truncated at t=3,
    # episode C runs past the rollout end (bootstrap). t=2 is an inactive row (masked).
    r = [1.0, 2.0, 9.0, 0.5, -1.0]
    v = [0.3, 0.4, 7.0, 0.2, 0.6]
    nv = [0.4, 5.0, 7.0, 0.9, 0.7]  # next-state values (t=3: the critic on final_obs)
    term = [False, True, False, False, False]
    trunc = [False, False, False, True, False]
    mask = [True, True, False, True, True]
    d = [r[0] + gamma * nv[0] - v[0], r[1] - v[1], 0.0, r[3] + gamma * nv[3] - v[3], r[4] + gamma * nv[4] - v[4]]
    a4 = d[4]
    a3 = d[3]  # truncated: recursion stops
    a1 = d[1]
    a0 = d[0] + gamma * lam * a1
    expected = torch.tensor([a0, a1, 0.0, a3, a4])

    def col(x: list, dtype: torch.dtype = torch.float32) -> torch.Tensor:
        return torch.tensor(x, dtype=dtype)[:, None, None]

    adv, ret = gae(
        col(r), col(v), col(nv), col(term, torch.bool), col(term, torch.bool) | col(trunc, torch.bool),
        col(mask, torch.bool), gamma, lam,
    )
    torch.testing.assert_close(adv[:, 0, 0], expected)
    torch.testing.assert_close(ret[:, 0, 0], (expected + torch.tensor(v)) * torch.tensor([1.0, 1, 0, 1, 1]))


@pytest.mark.parametrize("squash", [False, True])
def test_closed_form_gaussian_fvp_matches_the_kl_hessian_at_the_old_policy(squash: bool) -> None:
    torch.manual_seed(2)
    net = StackedMLP(2, 3, 2, hidden=(5, 4), out_gain=1.0).double()
    log_std = torch.nn.Parameter(0.2 * torch.randn(2, 1, 2, dtype=torch.float64))
    params = [*net.parameters(), log_std]
    obs = torch.randn(2, 9, 3, dtype=torch.float64)
    mask = torch.ones(2, 9, dtype=torch.bool)
    mask[1, 4:] = False  # agent 1 has fewer rows
    def mean_of(x: torch.Tensor) -> torch.Tensor:
        out = net(x)
        return torch.tanh(2.0 * out) / 2.0 if squash else out  # scaled so the tanh is really curved

    with torch.no_grad():
        mean_old, std_old = mean_of(obs), log_std.clone()
    m = mask.double()

    def kl() -> torch.Tensor:
        per = diag_gaussian_kl(mean_old, std_old, mean_of(obs), log_std)
        return ((per * m).sum(-1) / m.sum(-1)).sum()

    exact = fisher_vector_product(kl, params, 0.1)
    lin = net.linearize(obs)
    weights = m / m.sum(-1, keepdim=True)
    if squash:  # d/df tanh(2f)/2 = 1 - tanh(2f)^2 = 1 - (2 mean)^2
        weights = weights.unsqueeze(-1) * (1.0 - (2.0 * mean_old) ** 2) ** 2
    closed = gaussian_fisher_vector_product(lin.jvp, lin.vjp, list(net.parameters()), log_std, weights, 0.1)
    v = torch.randn(2, flat_params(params).shape[1], dtype=torch.float64)
    torch.testing.assert_close(closed(v), exact(v), rtol=1e-9, atol=1e-11)
