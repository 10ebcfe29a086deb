"""Tests of trainers.networks: the hand-written Jacobian products of the stacked MLP."""

from __future__ import annotations

import pytest
import torch
from torch.func import functional_call, jvp, vjp

from trainers.networks import StackedMLP


def _reference(net: StackedMLP, x: torch.Tensor):  # type: ignore[no-untyped-def]
    names = [n for n, _ in net.named_parameters()]
    primals = tuple(p.detach() for p in net.parameters())

    def f(*params: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = functional_call(net, dict(zip(names, params, strict=True)), (x,))
        return out

    return f, primals


@pytest.mark.parametrize(("hidden", "out_dim"), [((6,), 2), ((5, 4), 2), ((4, 7, 3), 3), ((), 2)])
def test_linearization_matches_autograd_jvp_and_vjp(hidden: tuple[int, ...], out_dim: int) -> None:
    torch.manual_seed(0)
    net = StackedMLP(3, 4, out_dim, hidden=hidden).double()
    x = torch.randn(3, 11, 4, dtype=torch.float64)
    f, primals = _reference(net, x)
    lin = net.linearize(x)
    tangents = tuple(torch.randn_like(p) for p in primals)
    _, expected_jv = jvp(f, primals, tangents)
    torch.testing.assert_close(lin.jvp(tangents), expected_jv, rtol=1e-10, atol=1e-12)
    cotangent = torch.randn(3, 11, out_dim, dtype=torch.float64)
    _, pullback = vjp(f, *primals)
    for got, want in zip(lin.vjp(cotangent), pullback(cotangent), strict=True):
        torch.testing.assert_close(got, want, rtol=1e-10, atol=1e-12)


def test_linearization_is_exact_where_relus_are_off() -> None:
    """A unit that is off for a sample passes no tangent and no gradient through it."""
    torch.manual_seed(1)
    net = StackedMLP(1, 2, 2, hidden=(3,)).double()
    with torch.no_grad():
        net.hidden[0].bias.fill_(-100.0)  # every hidden unit is off
    x = torch.randn(1, 5, 2, dtype=torch.float64)
    lin = net.linearize(x)
    grads = lin.vjp(torch.ones(1, 5, 2, dtype=torch.float64))
    assert torch.count_nonzero(grads[0]) == 0 and torch.count_nonzero(grads[1]) == 0
