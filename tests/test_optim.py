"""moirl_lite.optim.Adam against torch.optim.Adam(fused=True): the same updates bit for bit, and state that moves
between the two."""

import pytest
import torch
from torch import nn

from moirl_lite.optim import Adam


def _net(seed: int) -> nn.Module:
    torch.manual_seed(seed)
    return nn.Sequential(nn.Linear(5, 8), nn.ReLU(), nn.Linear(8, 3), nn.Linear(3, 2))


def _steps(net: nn.Module, opt, n: int, skip_last: bool = False, seed: int = 1) -> None:
    """``n`` steps on random batches; with ``skip_last`` the last layer gets no gradient on odd steps."""
    g = torch.Generator().manual_seed(seed)
    for k in range(n):
        x = torch.randn(16, 5, generator=g)
        h = net[2](net[1](net[0](x)))
        out = net[3](h) if not (skip_last and k % 2) else h[:, :2]
        opt.zero_grad()
        (out**2).mean().backward()
        opt.step()


def _same(a: nn.Module, b: nn.Module) -> bool:
    return all(torch.equal(p, q) for p, q in zip(a.parameters(), b.parameters()))


@pytest.mark.parametrize("skip_last", [False, True])
def test_updates_are_torchs_fused_adam_bit_for_bit(skip_last):
    ours, theirs = _net(0), _net(0)
    _steps(ours, Adam(ours.parameters(), lr=3e-3), 25, skip_last)
    _steps(theirs, torch.optim.Adam(theirs.parameters(), lr=3e-3, fused=True), 25, skip_last)
    assert _same(ours, theirs)
    moved = _net(0)
    assert not _same(ours, moved)  # the comparison can fail: 25 steps moved every weight


@pytest.mark.parametrize("first", ["ours", "torch"])
def test_state_moves_between_the_two_optimizers_and_training_continues_identically(first):
    make = {"ours": lambda ps: Adam(ps, lr=1e-2), "torch": lambda ps: torch.optim.Adam(ps, lr=1e-2, fused=True)}
    second = "torch" if first == "ours" else "ours"
    straight, switched = _net(3), _net(3)
    opt = make[first](straight.parameters())
    _steps(straight, opt, 10, skip_last=True)
    _steps(straight, opt, 10, seed=2)
    opt = make[first](switched.parameters())
    _steps(switched, opt, 10, skip_last=True)
    other = make[second](switched.parameters())
    other.load_state_dict(opt.state_dict())
    _steps(switched, other, 10, seed=2)
    assert _same(straight, switched)


def test_a_state_of_other_parameters_is_refused():
    opt = Adam(_net(0).parameters())
    state = torch.optim.Adam(nn.Linear(2, 2).parameters(), fused=True).state_dict()
    with pytest.raises(ValueError, match="not Adam's over these parameters"):
        opt.load_state_dict(state)
