"""Per-distinct-row evaluation: exact grouping, collision fallback, vmap, and URMA outputs and
gradients that do not depend on whether a batch repeats embodiments."""

from __future__ import annotations

import pytest
import torch

from embodyrl.modules import make_urma_actor, make_urma_critic
from embodyrl.modules import unique_rows as unique_rows_module
from embodyrl.modules.unique_rows import UniqueRows, every_row, per_unique_row
from tests.modules.test_urma import DESC, SMALL, make_td


def repeated(num_distinct=5, repeats=7, width=(4, 3), seed=0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    rows = torch.randn(num_distinct, *width, generator=g)
    index = torch.randint(0, num_distinct, (num_distinct * repeats,), generator=g)
    return rows[index], index


def test_groups_equal_rows_and_rebuilds_input():
    x, index = repeated()
    unique = UniqueRows(x, row_dims=2)
    assert unique.num_unique == len(index.unique())
    assert torch.equal(unique.expand(unique.rows), x)


def test_every_row_keeps_every_row_with_the_same_result():
    x, index = repeated()
    with every_row():
        unique = UniqueRows(x, row_dims=2)
        assert unique.num_unique == len(x) and unique.inverse is None
        outside = per_unique_row(lambda r: r.sum((-1, -2)), x, row_dims=2)
    assert UniqueRows(x, row_dims=2).num_unique == len(index.unique())  # grouping is back
    assert torch.equal(outside, per_unique_row(lambda r: r.sum((-1, -2)), x, row_dims=2))


def test_leading_dims_and_row_dims():
    x, _ = repeated(num_distinct=3, repeats=8)
    x = x.reshape(4, 6, 4, 3)
    unique = UniqueRows(x, row_dims=2)
    assert unique.num_unique <= 3
    assert torch.equal(unique.expand(unique.rows), x)
    # row_dims=3: a row is a whole [6, 4, 3] block, and the four blocks differ
    assert UniqueRows(x, row_dims=3).num_unique == 4
    with pytest.raises(ValueError, match="row_dims=5"):
        UniqueRows(x, row_dims=5)


def test_per_unique_row_matches_direct_call_and_gradients():
    x, index = repeated()
    torch.manual_seed(0)
    layer = torch.nn.Linear(3, 2)
    x1 = x.clone().requires_grad_(True)
    x2 = x.clone().requires_grad_(True)
    out = per_unique_row(lambda r: torch.tanh(layer(r)), x1, row_dims=2)
    ref = torch.tanh(layer(x2))
    assert torch.equal(out, ref)
    (out * torch.arange(out.numel()).reshape(out.shape)).sum().backward()
    weight_grad = layer.weight.grad.clone()
    layer.weight.grad = None
    (ref * torch.arange(ref.numel()).reshape(ref.shape)).sum().backward()
    torch.testing.assert_close(weight_grad, layer.weight.grad)
    # the input gradient of each group arrives summed on one of its rows
    groups = torch.unique(index)
    for g in groups:
        members = index == g
        expected = x2.grad[members].sum(0)
        # sums of the same terms in another order: equal up to float32 rounding of their size
        tol = 1e-6 * x2.grad[members].abs().sum().item()
        torch.testing.assert_close(x1.grad[members].sum(0), expected, rtol=0, atol=tol)


def test_key_collision_keeps_every_row(monkeypatch):
    x, _ = repeated()
    # a zero projection gives every row the same key: the element-wise check must catch it
    zeros = torch.zeros(12, dtype=torch.int64)
    monkeypatch.setitem(unique_rows_module._PROJECTIONS, (12, torch.device("cpu")), zeros)
    unique = UniqueRows(x, row_dims=2)
    assert unique.num_unique == x.shape[0]
    assert torch.equal(unique.expand(unique.rows), x)


def test_nan_rows_are_kept_apart():
    x, _ = repeated()
    x[0, 0, 0] = float("nan")
    unique = UniqueRows(x, row_dims=2)
    assert unique.num_unique == x.shape[0]
    assert torch.equal(unique.expand(unique.rows).isnan(), x.isnan())


def test_under_vmap_every_row_is_kept():
    x, _ = repeated()
    stacked = torch.stack([x, x + 1])
    out = torch.vmap(lambda b: per_unique_row(torch.sin, b, row_dims=2))(stacked)
    assert torch.equal(out, torch.sin(stacked))


def test_urma_outputs_and_grads_do_not_depend_on_repeats():
    """A batch that repeats embodiments must give the same loc, scale, value and gradients as
    the same samples evaluated one at a time (no grouping possible)."""
    torch.manual_seed(0)
    actor, critic = make_urma_actor(SMALL), make_urma_critic(SMALL)
    td = make_td(batch=(12,))
    td[DESC] = td[DESC][torch.arange(12) % 3]  # 3 distinct embodiments, different states
    grouped = critic(actor(td.clone()))
    assert UniqueRows(td[DESC], row_dims=2).num_unique == 3
    singles = evaluate_one_by_one(actor, critic, td)
    for key in ("loc", "scale", "state_value"):
        torch.testing.assert_close(grouped[key], torch.cat([s[key] for s in singles]))

    def grads(outputs) -> list[torch.Tensor]:
        params = [*actor.parameters(), *critic.parameters()]
        for p in params:
            p.grad = None
        loss = sum((o["loc"].sum() + o["state_value"].square().sum()) for o in outputs)
        loss.backward()
        return [p.grad.clone() for p in params if p.grad is not None]

    grouped_grads = grads([critic(actor(td.clone()))])
    single_grads = grads(evaluate_one_by_one(actor, critic, td))
    for g1, g2 in zip(grouped_grads, single_grads, strict=True):
        torch.testing.assert_close(g1, g2, rtol=1e-4, atol=1e-6)


def evaluate_one_by_one(actor, critic, td):
    return [critic(actor(td[i : i + 1].clone())) for i in range(td.shape[0])]
